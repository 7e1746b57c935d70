#!/usr/bin/env bash
# The whole test suite: the Rust workspace, then the Python package installed into a fresh virtual
# environment exactly as a user installs it (`pip install .`).
set -euo pipefail
cd "$(dirname "$0")/.."

# The Python bindings' crate is built here too (its Rust side links libpython), so that the wheel
# built next shares this build's dependency graph and reuses its artifacts.
echo "== Rust: cargo test (workspace)"
cargo test --workspace --locked

echo "== Python: the package in a fresh virtual environment"
bash scripts/test-python.sh
