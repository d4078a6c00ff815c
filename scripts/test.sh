#!/usr/bin/env bash
# Runs every test: packaging of dist/*.fmu first (the master's tests of the packaged FMUs
# skip without it), then the Rust workspace tests, then the
# FMPy-driven pytest suite against those FMUs (and the Python package, built from python/).
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
# each phase prints the seconds since the start (the set-up in env.sh included), so a CI
# log says where the time goes
phase() { echo "== [${SECONDS} s] $*"; }
phase "packaging dist/*.fmu"
cargo run --release --quiet -p packaging
phase "cargo test --workspace"
cargo test --workspace --quiet
phase "release build of the master and learn (yawguard, yawguard-learn)"
cargo build --release --quiet -p master -p learn
phase "the Python package yawguard (python/, maturin) into .venv"
python -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps ./python
phase "pytest tests/"
python -m pytest -q tests
phase "done"
