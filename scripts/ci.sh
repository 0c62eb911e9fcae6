#!/usr/bin/env bash
# The whole test suite, as CI runs it. Installs what it needs (Rust targets,
# qemu-system-arm) when missing; safe to run again.
#
#   scripts/ci.sh            everything
#   scripts/ci.sh --quick    skip the QEMU board build and HIL tests
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
[ "${1:-}" = "--quick" ] && quick=1

step() { printf '\n==> %s\n' "$*"; }

step "toolchain: targets and components"
for t in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  rustup target list --installed | grep -qx "$t" || rustup target add "$t"
done
for c in rustfmt clippy; do
  rustup component list --installed | grep -q "^$c" || rustup component add "$c"
done
if [ "$quick" = 0 ]; then
  scripts/ensure-qemu.sh
  # Headless Chromium for the browser test of the pick page and view.html.
  scripts/ensure-chromium.sh
  # llvm-size measures the boards' flash and RAM against their budgets.
  if ! command -v llvm-size >/dev/null && ! command -v rust-size >/dev/null; then
    if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq llvm; \
    else sudo apt-get update -qq && sudo apt-get install -y -qq llvm; fi
  fi
fi

step "format"
cargo fmt --all --check

step "clippy (warnings denied)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "rustdoc (warnings denied)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

step "cross-compile the no_std crates"
for t in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  cargo build --locked -p firmware -p hil-protocol -p robot-drivers --target "$t"
  cargo build --locked -p firmware --target "$t" --features defmt,micromath,hil
done

if [ "$quick" = 0 ]; then
  step "board firmware: qemu-mps2-an386 (release, warnings denied)"
  (cd firmware/boards/qemu-mps2-an386 && cargo fmt --check && \
    cargo clippy --release --locked -- -D warnings && cargo build --release --locked)

  step "board firmware: qemu-microbit (Cortex-M0; release, warnings denied)"
  (cd firmware/boards/qemu-microbit && cargo fmt --check && \
    cargo clippy --release --locked -- -D warnings && cargo build --release --locked)

  step "board firmware: nucleo-f401re (release, warnings denied, size budget)"
  (cd firmware/boards/nucleo-f401re && cargo fmt --check && \
    cargo clippy --release --locked -- -D warnings && \
    cargo clippy --release --locked --features hil-link -- -D warnings && \
    cargo clippy --release --locked --features camera-i2c -- -D warnings)
  scripts/board-size-check.sh nucleo-f401re

  step "fuzz targets build (the campaign: scripts/fuzz-campaign.sh)"
  (cd fuzz && cargo build --locked)
  if cargo +nightly --version >/dev/null 2>&1 && cargo +nightly fuzz --version >/dev/null 2>&1; then
    step "fuzz: 20 s per target from the committed corpus (a scratch copy)"
    scratch=$(mktemp -d)
    cp -r fuzz/corpus/. "$scratch/"
    CORPUS="$scratch" LOG=/dev/null NO_CMIN=1 RUNS=100000000 MAX_TIME=20 scripts/fuzz-campaign.sh
    rm -rf "$scratch"
  else
    step "fuzz: skipped (needs nightly and cargo-fuzz: cargo +nightly install cargo-fuzz --locked)"
  fi
fi

step "tests"
if [ "$quick" = 1 ]; then
  HOST_SIM_SKIP_QEMU=1 HOST_SIM_SKIP_BROWSER=1 cargo test --workspace --locked
else
  cargo test --workspace --locked
fi
