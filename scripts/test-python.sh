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
echo "== pip install \".[test,ray,urdf]\""
start=$(date +%s)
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
