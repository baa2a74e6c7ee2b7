#!/usr/bin/env bash
# Peer comparisons on the same meshes, in one run:
#   laplacian  autorig's L + M assembly against libigl's cotmatrix + massmatrix
#   spectrum   autorig's CPU eigen-solve against SciPy eigsh (default SuperLU, and CHOLMOD)
#   skin       autorig's bone heat against Blender's Automatic Weights on the artist skeletons
#              of ../shared/data/gt, scored against the artist weights (Debian `blender`)
#   skin-solve the bone-heat linear solve against SciPy (CHOLMOD, and the default SuperLU) on the
#              same system, on the 100k and 1M meshes
#   pipeline   the whole `autorig rig` against the equivalent Python pipeline (igl operators,
#              SciPy eigsh shift-invert, scikit-learn KMeans, CHOLMOD bone heat on autorig's
#              skeleton) and Blender's Automatic Weights on the same bones, on the 100k and 1M
#              meshes (BLENDER_TIMEOUT, default 1800 s)
#
#   benches/peers/run.sh                       # both, on 10k, 100k and 1M-vertex meshes
#   SIZES="100k 1m" KS=10,30 benches/peers/run.sh spectrum
#
# CHOLMOD needs Debian's libsuitesparse-dev (scikit-sparse 0.4.16 builds against its
# SuiteSparse 5; 0.5 needs SuiteSparse 7); without it the CHOLMOD column reads nan.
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
  "$venv/bin/pip" install -q libigl numpy scipy scikit-learn
  "$venv/bin/pip" install -q "scikit-sparse==0.4.16" ||
    echo "scikit-sparse did not build (apt-get install libsuitesparse-dev): CHOLMOD skipped" >&2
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
what=${1:-all}
if [ "$what" = all ] || [ "$what" = laplacian ]; then
  "$venv/bin/python" "$here/laplacian.py" "$bin" "${meshes[@]}"
fi
if [ "$what" = all ] || [ "$what" = spectrum ]; then
  "$venv/bin/python" "$here/spectrum.py" "$bin" "${KS:-10,30}" "${meshes[@]}"
fi
if [ "$what" = all ] || [ "$what" = skin ]; then
  gt="$root/../shared/data/gt"
  if [ -d "$gt" ]; then
    # Every rig of the dev set (issue 19: below Blender on every model), or SKIN_RIGS="A B".
    rigs=()
    for m in ${SKIN_RIGS:-$(cd "$gt" && ls *.json | sed 's/\.json$//' | LC_ALL=C sort)}; do
      rigs+=("$gt/$m.json")
    done
    python3 "$here/skin.py" "$bin" "$out/peers-skin" "${rigs[@]}"
  else
    echo "skin: ../shared/data/gt is not here; skipped" >&2
  fi
fi
if [ "$what" = all ] || [ "$what" = skin-solve ]; then
  big=()
  for m in "${meshes[@]}"; do case "$m" in *-10k.ply) ;; *) big+=("$m") ;; esac; done
  "$venv/bin/python" "$here/skin_solve.py" "$bin" "${big[@]}"
fi
if [ "$what" = all ] || [ "$what" = pipeline ]; then
  "$venv/bin/python" -c "import sklearn" 2>/dev/null || "$venv/bin/pip" install -q scikit-learn
  big=()
  for m in "${meshes[@]}"; do case "$m" in *-10k.ply) ;; *) big+=("$m") ;; esac; done
  "$venv/bin/python" "$here/pipeline.py" "$bin" "${big[@]}"
fi
