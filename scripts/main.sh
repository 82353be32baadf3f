#!/usr/bin/env bash
# The main job: build the FMU, run the paper's studies through fmpy on Dask,
# and write the report to report/index.html. Installs what it needs first.
# Extra arguments go to the report command (e.g. --scheduler tcp://host:8786).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --quiet -p fmu-packaging
PYTHONPATH="$PWD/python" .venv/bin/python -m sabb_studies report --out report "$@"
echo "open report/index.html"
