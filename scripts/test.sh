#!/usr/bin/env bash
# Runs every test: packaging of dist/*.fmu first (the master's tests of the packaged FMUs
# skip without it), then the Rust workspace tests, then the
# FMPy-driven pytest suite against those FMUs (and the Python package, built from python/).
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
echo "== packaging dist/*.fmu"
cargo run --release --quiet -p packaging
echo "== cargo test --workspace"
cargo test --workspace --quiet
echo "== release build of the master and learn (yawguard, yawguard-learn)"
cargo build --release --quiet -p master -p learn
echo "== the Python package yawguard (python/, maturin) into .venv"
python -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps ./python
echo "== pytest tests/"
python -m pytest -q tests
