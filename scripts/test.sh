#!/usr/bin/env bash
# The whole test suite: the Rust workspace, then the Python package installed into a fresh virtual
# environment exactly as a user installs it (`pip install .`).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Rust: cargo test (workspace)"
cargo test --workspace --exclude tg-py --locked

echo "== Python: the package in a fresh virtual environment"
bash scripts/test-python.sh
