#!/usr/bin/env bash
# The long fuzz run: random call sequences through the packaged FMU's C ABI for
# SECONDS (default 600), printing the count of sequences and calls.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f target/fmu/sabb.fmu ] || { bash scripts/setup.sh; cargo run --release --quiet -p fmu-packaging; }
SABB_FUZZ_SECONDS="${1:-600}" cargo test --release --test fuzz random_call_sequences -- --nocapture
