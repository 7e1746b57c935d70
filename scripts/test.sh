#!/usr/bin/env bash
# The whole test suite: the docs check's own test, the Rust workspace, the teaching examples, then
# the Python package installed into a fresh virtual environment exactly as a user installs it
# (`pip install .`), with its examples.
set -euo pipefail
cd "$(dirname "$0")/.."

# The Python bindings' crate is built here too (its Rust side links libpython), so that the wheel
# built next shares this build's dependency graph and reuses its artifacts.
echo "== docs check and its test (scripts/check-docs.py, tests/docs)"
python3 scripts/check-docs.py
python3 tests/docs/test_check_docs.py

echo "== Rust: cargo test (workspace)"
cargo test --workspace --locked

# The examples that teach the main uses, each run once (a few seconds each; they write only
# under the system's temporary directory). The diagnostics (crates/*/diagnostics, `diag_*`)
# are measurements for the docs: built by CI with every target, not run here.
echo "== Rust: the teaching examples"
# `cargo test --workspace` has just built every example with the workspace's features (the build
# below finds nothing to do), so the binaries run as they are. Users run them with
# `cargo run -p CRATE --example NAME`; here that resolved each crate's features on its own and
# rebuilt shared dependencies four times, 5 minutes of the test command.
cargo build --workspace --examples --locked --quiet
examples="${CARGO_TARGET_DIR:-target}/debug/examples"
for example in tg-calibration:train_from_csv tg-app:grasp_in_sim tg-app:estimate_from_log tg-plant:own_loop; do
  echo "-- ${example#*:} (cargo run -p ${example%%:*} --example ${example#*:})"
  start=$(date +%s)
  "$examples/${example#*:}"
  echo "   ran in $(( $(date +%s) - start )) s"
done

echo "== Python: the package in a fresh virtual environment"
bash scripts/test-python.sh
