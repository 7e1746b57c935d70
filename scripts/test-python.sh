#!/usr/bin/env bash
# The Python package's tests, run the way a user installs it: a FRESH virtual environment under
# target/py-venv, the test extras installed by uv, then `pip install .` from the repository root
# (maturin builds crates/py), then pytest on tests/python, the notebooks through nbmake, the
# examples of examples/python, and mypy.stubtest on the native module's hand-written stub. Exits
# non-zero on any failure.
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

# The third-party requirements (the `test`, `ray`, `urdf` and `ros2` extras of pyproject.toml) are
# installed by uv, from PyPI like pip but with parallel downloads and a cache that works here
# (this machine's index sends no cacheable responses, so pip downloaded about 400 MB on every
# run: 3.5 min of the test command, against 35 s for uv from a cold cache and 15 s warm).
# ray, urdf and ros2 are optional extras for users; the test run installs them so that the Ray
# sweep, the example-robot-data comparison with Pinocchio and the ROS 2 nodes' tests run here.
echo "== uv pip install -r pyproject.toml --extra test --extra ray --extra urdf --extra ros2"
start=$(date +%s)
python -m pip install --quiet --disable-pip-version-check uv
uv pip install --quiet -r pyproject.toml --extra test --extra ray --extra urdf --extra ros2
echo "   installed in $(( $(date +%s) - start )) s"

# The package itself is installed by pip exactly as a user's `pip install .`: a PEP 517 build
# through maturin from the same pyproject.toml, in an isolated build environment. The only
# difference is cargo's dev profile (dependencies at opt-level 3, as the Rust tests): the build
# then reuses what `cargo test` just compiled and builds only pyo3 and the bindings instead of a
# cold release build of the whole graph (about 13 min on 2 cores). The code is the same; only
# the optimisation differs. TG_WHEEL_PROFILE=release tests the shipped build.
profile=${TG_WHEEL_PROFILE:-dev}
maturin_args="--profile $profile"
if [ "$profile" = dev ]; then
  # The features the workspace's dev-dependencies switch on, so the graph equals the one cargo
  # test built (crates/py/Cargo.toml, scripts/wheel-features.py).
  maturin_args="$maturin_args --features test-build-reuse"
fi
if [ "$profile" = dev ] && ! "$python" scripts/wheel-features.py > /dev/null; then
  # Only a cost, never a wrong result: the wheel then rebuilds what differs.
  echo "   note: the test wheel's features differ from cargo test's (scripts/wheel-features.py);"
  echo "   the build below recompiles those crates"
fi
echo "== pip install --no-deps . (maturin $maturin_args)"
start=$(date +%s)
MATURIN_PEP517_ARGS="$maturin_args" \
  python -m pip install --quiet --disable-pip-version-check --no-deps .
echo "   built and installed in $(( $(date +%s) - start )) s"

# Import from the installed package only: run from a directory that has no tactile_grasp/.
python -c "import tactile_grasp, sys; print('   tactile_grasp', tactile_grasp.__version__, 'from', tactile_grasp.__file__)"

# The ROS 1 tests (tests/python/test_ros1_*.py) run a real rosmaster, the simulated driver and
# the live node: Debian's ROS 1 packages, installed here by the project's own script on a fresh
# machine (as root; idempotent, a second of checking when they are there). Without root and
# without ROS they skip, naming the script; under CI=true they fail instead.
echo "== ROS 1 (bash scripts/install-ros1.sh)"
if [ "$(id -u)" = 0 ]; then
  bash scripts/install-ros1.sh
elif ! bash scripts/install-ros1.sh; then
  echo "   not root and ROS 1 missing: the ROS 1 tests will skip (under CI=true they fail)"
fi

echo "== pytest tests/python"
python -m pytest -q -rs tests/python

echo "== pytest --nbmake notebooks (small data)"
# The notebooks write into target/ (emptied first), not a new folder of the system's /tmp per run.
notebook_out=target/notebook-out
rm -rf "$notebook_out" && mkdir -p "$notebook_out"
TACTILE_GRASP_OUT="$PWD/$notebook_out" TACTILE_GRASP_SMALL=1 \
  python -m pytest -q --nbmake --nbmake-timeout=300 notebooks

echo "== the Python examples (examples/python, small data)"
example_out=target/examples-out
rm -rf "$example_out" && mkdir -p "$example_out"
for example in examples/python/[a-z]*.py; do
  echo "-- python $example"
  start=$(date +%s)
  TACTILE_GRASP_OUT="$PWD/$example_out" python "$example"
  echo "   ran in $(( $(date +%s) - start )) s"
done

echo "== mypy.stubtest tactile_grasp._native"
python -m mypy.stubtest tactile_grasp._native --allowlist crates/py/stubtest-allowlist.txt

echo "== Python: all passed"
