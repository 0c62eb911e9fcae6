#!/usr/bin/env bash
# Builds a board binary in release (each build listed in its size budget)
# and fails if flash or static RAM exceed the budget recorded in
# firmware/boards/<board>/size-budget.toml.
#
#   scripts/board-size-check.sh                 # nucleo-f401re
#   scripts/board-size-check.sh <board>         # another board with a budget
#
# Flash is what the chip stores: .vector_table + .text + .rodata + .data
# (the initial values of .data live in flash). Static RAM is .data + .bss +
# .uninit (defmt-rtt's buffer): everything but the stack. The app (particle
# filter, map, plan) is a static in .bss, so it is counted; the stack gets
# the rest of RAM. Needs llvm-size (Debian: llvm) or rust-size
# (cargo-binutils); set LLVM_SIZE to use another.
set -euo pipefail
cd "$(dirname "$0")/.."

board="${1:-nucleo-f401re}"
dir="firmware/boards/$board"
budget="$dir/size-budget.toml"
target="thumbv7em-none-eabihf"
[ -f "$budget" ] || { echo "error: no $budget" >&2; exit 2; }

size_tool="${LLVM_SIZE:-}"
if [ -z "$size_tool" ]; then
  for t in llvm-size rust-size; do
    if command -v "$t" >/dev/null; then size_tool="$t"; break; fi
  done
fi
[ -n "$size_tool" ] || { echo "error: need llvm-size (apt-get install llvm) or rust-size (cargo install cargo-binutils)" >&2; exit 2; }

rustup target list --installed 2>/dev/null | grep -qx "$target" || rustup target add "$target"

# `budget_get SECTION KEY`: a value from the TOML (flat `key = value` lines
# under `[section]`; numbers may use `_`, strings are unquoted). Keys per
# build: flash_bytes, ram_bytes, and optionally features (a cargo feature
# list) and default_features (false for --no-default-features).
budget_get() {
  awk -v sec="[$1]" -v key="$2" '
    /^[[:space:]]*\[/ { insec = ($1 == sec) ; next }
    insec && $1 == key { v = $0; sub(/^[^=]*=[[:space:]]*/, "", v); sub(/[[:space:]]*#.*$/, "", v);
                         gsub(/["_]/, "", v); print v; exit }' "$budget"
}
builds=$(awk '/^[[:space:]]*\[[a-z0-9-]+\][[:space:]]*$/ { gsub(/[][[:space:]]/, ""); print }' "$budget")
[ -n "$builds" ] || { echo "error: no [build] sections in $budget" >&2; exit 2; }

status=0
printf '%-16s %10s %10s %8s   %10s %10s %8s\n' build flash budget use ram budget use
for b in $builds; do
  features=$(budget_get "$b" features)
  default_features=$(budget_get "$b" default_features)
  flash_budget=$(budget_get "$b" flash_bytes)
  ram_budget=$(budget_get "$b" ram_bytes)
  args=(--release --locked)
  [ "$default_features" = false ] && args+=(--no-default-features)
  [ -n "$features" ] && args+=(--features "$features")
  (cd "$dir" && cargo build "${args[@]}" --quiet)
  elf="$dir/target/$target/release/$board"
  read -r flash ram < <("$size_tool" -A "$elf" | awk '
    $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { f += $2 }
    $1 == ".data" { f += $2; r += $2 }
    $1 == ".bss" || $1 == ".uninit" { r += $2 }
    END { print f + 0, r + 0 }')
  printf '%-16s %10d %10d %7d%%   %10d %10d %7d%%\n' "$b" "$flash" "$flash_budget" \
    $((100 * flash / flash_budget)) "$ram" "$ram_budget" $((100 * ram / ram_budget))
  if [ "$flash" -gt "$flash_budget" ]; then
    echo "FAIL: $board ($b): flash $flash B exceeds the budget of $flash_budget B" >&2; status=1
  fi
  if [ "$ram" -gt "$ram_budget" ]; then
    echo "FAIL: $board ($b): static RAM $ram B exceeds the budget of $ram_budget B" >&2; status=1
  fi
done
[ "$status" = 0 ] && echo "$board: within its size budget ($budget)"
exit "$status"
