#!/usr/bin/env bash
# Regenerates BENCHMARKS.md: builds the FMU, then measures on one core (taskset -c 0).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --quiet -p fmu-packaging
cargo bench --bench performance --no-run
pin=()
command -v taskset >/dev/null && pin=(taskset -c 0)
"${pin[@]}" cargo bench --bench performance -- --write BENCHMARKS.md
