#!/usr/bin/env bash
# Run every fuzz target for SECONDS (default 600) one after the other, on one core, stable
# toolchain, no sanitizer. New inputs go to work/<target> (not committed); the committed seeds in
# corpus/<target> are read. Logs: logs/<target>.log; the last "#N DONE/..." line of each log has
# the executions. Crashes are written to artifacts/<target>/. FUZZ_FLAGS adds libFuzzer flags,
# e.g. FUZZ_FLAGS="-fork=1 -ignore_crashes=1" to go on past a known crash.
set -uo pipefail
cd "$(dirname "$0")"
secs=${1:-600}
shift || true
targets=${*:-observations observations_sim result dataset_text scan detect}
mkdir -p logs
for t in $targets; do
  mkdir -p "work/$t" "corpus/$t"
  echo "== $t: ${secs}s" >&2
  cargo fuzz run "$t" -s none "work/$t" "corpus/$t" -- \
    -max_total_time="$secs" -max_len=65536 -timeout=20 -rss_limit_mb=2048 -print_final_stats=1 ${FUZZ_FLAGS:-} \
    > "logs/$t.log" 2>&1
  echo "   exit $? ; $(grep -E '^#[0-9]+' "logs/$t.log" | tail -1)" >&2
done
