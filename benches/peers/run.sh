#!/usr/bin/env bash
# Peer comparison: autorig's CPU path against libigl (Python bindings) on the same meshes.
#
#   benches/peers/run.sh            # 10k, 100k and 1M-vertex meshes
#   SIZES="100k 1m" benches/peers/run.sh
#
# Meshes are the Armadillo scan from ../shared/data refined by longest-edge bisection
# (`autorig refine`), or CesiumMan from tests/data when the scan is absent. The Python packages go
# into a virtualenv beside this script, never into the system Python.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv="$here/.venv"
out="$root/bench-out"
mkdir -p "$out"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q libigl numpy scipy
fi
(cd "$root" && cargo build --release -q)
bin="$root/target/release/autorig"
scan="$root/../shared/data/scans/armadillo.obj"   # 43 243 vertices
small="$root/tests/data/CesiumMan.glb"             # 2 338 vertices once welded
meshes=()
for s in ${SIZES:-10k 100k 1m}; do
  n=$(python3 -c "s='$s'.lower(); print(int(float(s.rstrip('km')) * {'k':1e3,'m':1e6}.get(s[-1], 1)))")
  if [ -f "$scan" ] && [ "$n" -gt 43243 ]; then base=$scan; name=armadillo; else base=$small; name=cesium; fi
  m="$out/$name-$s.ply"
  [ -f "$m" ] || "$bin" refine "$base" --vertices "$s" -o "$m"
  meshes+=("$m")
done
"$venv/bin/python" "$here/laplacian.py" "$bin" "${meshes[@]}"
