#!/usr/bin/env bash
# The Python package's tests, run the way a user installs it: a FRESH virtual environment under
# target/py-venv, `pip install ".[test]"` from the repository root (maturin builds crates/py),
# then pytest on tests/python, the notebooks through nbmake, and mypy.stubtest on the native
# module's hand-written stub. Exits non-zero on any failure.
#
#   scripts/test-python.sh            # everything
#   PYTHON=python3.12 scripts/test-python.sh
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3}
venv=target/py-venv

echo "== Python: fresh venv $venv ($($python --version))"
rm -rf "$venv"
"$python" -m venv "$venv"
# shellcheck disable=SC1091
. "$venv/bin/activate"
# maturin must never try to download a Rust toolchain; the machine's cargo builds the extension.
export MATURIN_NO_INSTALL_RUST=1

# ray and urdf are optional extras for users; the test run installs them so that the Ray sweep and
# the example-robot-data comparison with Pinocchio run here (about 1.5 min of the install).
# The wheel is built by pip through maturin exactly as a user's `pip install .`, from the same
# pyproject.toml, but in cargo's dev profile (dependencies at opt-level 3, as the Rust tests):
# it then reuses what `cargo test` just compiled and builds only pyo3 and the bindings (about 1
# min) instead of a cold release build of the whole graph (about 13 min on 2 cores). The code
# is the same; only the optimisation differs. TG_WHEEL_PROFILE=release tests the shipped build.
profile=${TG_WHEEL_PROFILE:-dev}
echo "== pip install \".[test,ray,urdf]\" (wheel profile: $profile)"
start=$(date +%s)
MATURIN_PEP517_ARGS="--profile $profile" \
  python -m pip install --quiet --disable-pip-version-check ".[test,ray,urdf]"
echo "   installed in $(( $(date +%s) - start )) s"

# Import from the installed package only: run from a directory that has no tactile_grasp/.
python -c "import tactile_grasp, sys; print('   tactile_grasp', tactile_grasp.__version__, 'from', tactile_grasp.__file__)"

echo "== pytest tests/python"
python -m pytest -q tests/python

echo "== pytest --nbmake notebooks (small data)"
TACTILE_GRASP_SMALL=1 python -m pytest -q --nbmake --nbmake-timeout=300 notebooks

echo "== mypy.stubtest tactile_grasp._native"
python -m mypy.stubtest tactile_grasp._native --allowlist crates/py/stubtest-allowlist.txt

echo "== Python: all passed"
