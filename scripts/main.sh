#!/usr/bin/env bash
# The main job: build both FMUs and the coupling partners, run the paper's studies
# and the spall study through fmpy on Dask and the flexible rotor on two bearings in libcosim, and write the
# report to report/index.html. Installs what it needs first.
# Extra arguments go to the report command (e.g. --scheduler tcp://host:8786).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --quiet -p fmu-packaging
.venv/bin/python examples/partners/build.py target/partners
PYTHONPATH="$PWD/python" .venv/bin/python -m sabb_studies report --out report \
    --defects python/sabb_studies/defects/spalls.toml --system examples/flexible_rotor/report.toml "$@"
echo "open report/index.html"
