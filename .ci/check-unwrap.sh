#!/usr/bin/env bash
# No unwrap()/expect() outside tests in the library and CLI sources: data from a user must give an
# error that names it, never a panic. The library also denies clippy::unwrap_used/expect_used
# (crates/lrfcal/src/lib.rs); this check covers the CLI too and needs no clippy.
# Everything from the first `#[cfg(test)]` of a file on is test code and not checked, and so are
# the `*_tests.rs` files (test modules moved out of their parent with `#[cfg(test)] #[path]`).
set -euo pipefail
cd "$(dirname "$0")/.."
bad=0
while IFS= read -r f; do
  hits=$(awk '/#\[cfg\(test\)\]/ { exit } { sub(/\/\/.*/, "") } /\.unwrap\(\)|\.expect\(/ { printf "%s:%d: %s\n", FILENAME, NR, $0 }' "$f")
  if [ -n "$hits" ]; then
    echo "$hits"
    bad=1
  fi
done < <(find crates/lrfcal/src crates/lrfcal-cli/src crates/lrfcal-bag/src -name '*.rs' ! -name '*_tests.rs' | sort)
if [ "$bad" -ne 0 ]; then
  echo "check-unwrap: unwrap()/expect() in non-test code above: return an error instead" >&2
  exit 1
fi
echo "check-unwrap: ok"
