#!/usr/bin/env bash
# A fuzz campaign of the glTF loader and the command line (tests/fuzz.rs; see
# docs/fuzzing.md). Usage: scripts/fuzz.sh [CASES] [SECONDS] [SEED]
#   CASES   how many cases (default 1000; 0 = no limit, then SECONDS bounds it)
#   SECONDS wall-clock budget (default: none)
#   SEED    campaign seed (default: $ASHRAY_FUZZ_SEED, else the current time)
# Failing inputs are kept in target/fuzz/<kind>/<n>/ (replay.sh replays one); the
# summary is target/fuzz/summary.txt, every case is listed in target/fuzz/cases.tsv.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cases=${1:-1000}
if [ "$cases" != 0 ]; then export ASHRAY_FUZZ_CASES=$cases; fi
if [ -n "${2:-}" ]; then export ASHRAY_FUZZ_SECONDS=$2; fi
if [ "$cases" = 0 ] && [ -z "${2:-}" ]; then
    echo "scripts/fuzz.sh: CASES 0 needs a SECONDS budget" >&2
    exit 2
fi
export ASHRAY_FUZZ_SEED=${3:-${ASHRAY_FUZZ_SEED:-$(date +%s)}}
echo "fuzz seed $ASHRAY_FUZZ_SEED" >&2
exec cargo test --release --test fuzz -- --nocapture
