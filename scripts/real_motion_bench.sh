#!/usr/bin/env bash
# Every bias kind on the real arms' logs (issue 32): Franka first 80 % / last 20 %, KUKA run 1 /
# run 2. Reads ../shared/data/real (or $TG_REAL_DATA), writes only into OUT (default a tempdir).
#   scripts/real_motion_bench.sh [OUT] [--kinds a,b]
# Needs a Python with numpy (PYTHON, default python3) for the KUKA .npz, and the Panda URDF of
# example-robot-data (PANDA_URDF, default: searched in that Python's site-packages).
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
# The real logs' folder: $TG_REAL_DATA, else the first shared/data/real above the repository.
data="${TG_REAL_DATA:-}"
if [ -z "$data" ]; then
  dir="$repo"
  while [ -z "$data" ]; do
    [ -d "$dir/shared/data/real" ] && data="$dir/shared/data/real"
    [ "$dir" = / ] && break
    dir="$(dirname "$dir")"
  done
  data="${data:-$repo/../shared/data/real}"
fi
out="${1:-$(mktemp -d)}"; shift || true
py="${PYTHON:-python3}"
mkdir -p "$out"
if [ -z "${PANDA_URDF:-}" ]; then
  PANDA_URDF="$("$py" -c 'import glob,site,sys; p=[g for s in site.getsitepackages() for g in glob.glob(s+"/cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf")]; print(p[0] if p else "")')"
fi
[ -n "$PANDA_URDF" ] || { echo "PANDA_URDF not set and example-robot-data not found (pip install example-robot-data)" >&2; exit 2; }
"$py" - "$data/kuka-lwr4-flobaroid" "$out" <<'PY'
import sys, numpy as np
src, out = sys.argv[1], sys.argv[2]
for r in (1, 2):
    d = np.load(f"{src}/measurements_{r}.npz")
    n = d["positions"].shape[1]
    cols = np.column_stack([d["times"] - d["times"][0], d["positions"], d["velocities"], d["torques"], d["accelerations"]])
    head = ",".join(["t"] + [f"{c}{j+1}" for c in ("q", "qd", "tau", "qdd") for j in range(n)])
    np.savetxt(f"{out}/kuka_run{r}.csv", cols, delimiter=",", header=head, comments="", fmt="%.17g")
PY
cd "$repo"
cargo run --release -q -p tg-calibration --example diag_real_motion -- \
  --franka "$data/franka-panda-gaz2019" --panda-urdf "$PANDA_URDF" \
  --kuka1 "$out/kuka_run1.csv" --kuka2 "$out/kuka_run2.csv" \
  --kuka-urdf "$data/kuka-lwr4-flobaroid/kuka_lwr4_identified.urdf" \
  --out "$out/real_motion.json" "$@"
