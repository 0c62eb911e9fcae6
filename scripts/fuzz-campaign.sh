#!/usr/bin/env bash
# The fuzz campaign: every cargo-fuzz target in fuzz/, from its committed
# corpus, for RUNS executions or MAX_TIME seconds (whichever comes first),
# one process each (the machine is shared), then `cargo fuzz cmin` to
# minimise the corpus. Prints executions, coverage and crashes per target
# and appends them to fuzz/campaign.log.
#
#   scripts/fuzz-campaign.sh                 # every target, 10^7 runs, at most 1 h each
#   RUNS=100000 MAX_TIME=20 scripts/fuzz-campaign.sh host_frames
#   NO_CMIN=1 scripts/fuzz-campaign.sh       # skip the minimisation
#   CORPUS=/tmp/c LOG=/dev/null ...          # another corpus root (scripts/ci.sh)
#
# Needs nightly (`rustup toolchain install nightly`); installs cargo-fuzz
# from crates.io when it is missing. Crashes land in fuzz/artifacts/<target>/;
# rerun one with `cargo +nightly fuzz run --sanitizer none <target> <file>`.
# The targets are safe Rust, so they run without AddressSanitizer
# (`--sanitizer none`, about 3x the executions per second).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"

RUNS=${RUNS:-10000000}
MAX_TIME=${MAX_TIME:-3600}
CORPUS=${CORPUS:-corpus}
LOG=${LOG:-campaign.log}
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  TARGETS=(hil_node host_frames config sensor_frames)
fi

if ! cargo +nightly --version >/dev/null 2>&1; then
  echo "fuzz-campaign: needs the nightly toolchain (rustup toolchain install nightly)" >&2
  exit 1
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  cargo +nightly install cargo-fuzz --locked
fi

# The hand-made seeds, so a fresh corpus starts where the code is.
if [ "$CORPUS" = corpus ]; then
  (cd .. && FUZZ_WRITE_SEEDS=1 cargo test -q --locked -p tests --test fuzz_corpus >/dev/null)
fi

status=0
for t in "${TARGETS[@]}"; do
  mkdir -p "$CORPUS/$t"
  log=$(mktemp)
  set +e
  cargo +nightly fuzz run --sanitizer none "$t" "$CORPUS/$t" -- \
    -runs="$RUNS" -max_total_time="$MAX_TIME" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  # An interrupted run (Ctrl-C) prints no "Done" line: each lookup may
  # find nothing, which must not end the script before cmin and the log.
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  secs=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' | tail -1 || true)
  cov=$(grep -o 'cov: [0-9]* ft: [0-9]*' "$log" | tail -1 || true)
  crashes=$(ls "artifacts/$t" 2>/dev/null | grep -c '^crash-' || true)
  if [ "$rc" -ne 0 ]; then
    status=1
    grep -E "panicked|SUMMARY|Test unit written" "$log" | head -5 >&2 || true
  fi
  if [ -z "${NO_CMIN:-}" ]; then
    cargo +nightly fuzz cmin --sanitizer none "$t" "$CORPUS/$t" >/dev/null 2>&1 || status=1
  fi
  files=$(ls "$CORPUS/$t" | wc -l)
  line="$(date -u +%FT%TZ) $t: ${execs:-0} executions in ${secs:-?} s, ${cov:-cov: ?}, exit $rc, crash files ${crashes}, corpus ${files} files"
  echo "$line"
  echo "$line" >>"$LOG"
  rm -f "$log"
done
exit $status
