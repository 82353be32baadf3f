#!/usr/bin/env bash
# Regenerates BENCHMARKS.md: builds the FMU, then measures on one core (taskset -c 0),
# then appends the comparison with diffsol (compare/diffsol) and docs/tuning.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --quiet -p fmu-packaging
cargo bench --bench performance --no-run
pin=()
command -v taskset >/dev/null && pin=(taskset -c 0)
"${pin[@]}" cargo bench --bench performance -- --write BENCHMARKS.md
# The force element's exchange and Jacobian (sabb_element.fmu), appended.
cargo bench --bench element --no-run
"${pin[@]}" cargo bench --quiet --bench element >> BENCHMARKS.md
# Real-time factor against the communication step, both FMUs, appended.
cargo bench --bench small_steps --no-run
"${pin[@]}" cargo bench --quiet --bench small_steps >> BENCHMARKS.md
# Inputs that change at every communication point (a coupled master's), appended.
cargo bench --bench coupled --no-run
"${pin[@]}" cargo bench --quiet --bench coupled >> BENCHMARKS.md
# diffsol against this crate's integrators (STYLE.md): its own workspace, so the test
# suite never builds diffsol; appended to the same file.
cargo build --release --quiet --manifest-path compare/diffsol/Cargo.toml
"${pin[@]}" cargo run --release --quiet --manifest-path compare/diffsol/Cargo.toml >> BENCHMARKS.md
# The measurements behind the integrators' tuning constants (kept in docs/tuning.md).
{ echo; sed 's/^## /### /; t; s/^# /## /' docs/tuning.md; } >> BENCHMARKS.md
