#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests against the packaged FMU,
# then the Python tests through fmpy. Installs what it needs first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --quiet -p fmu-packaging
cargo test --release --workspace
PYTHONPATH="$PWD/python" .venv/bin/python -m pytest -q tests/python python/tests
