#!/usr/bin/env bash
# The whole dev set at once (issue 18): every ground-truth rig of ../shared/data/gt, rigged from
# its original mesh and scored, in one table.
#
#   benches/devset/run.sh              # table to stdout and bench-out/devset/table.md (+ .json)
#   benches/devset/run.sh --gallery    # also docs/gallery/<model>.png (800×450) and its README
#                                      (and <model>-weights.png for multi-part characters)
#   MODELS="CesiumMan q_robot" benches/devset/run.sh    # a subset
#   AUTORIG_BIN=path/to/autorig benches/devset/run.sh   # that binary, no cargo build
#
# Per model:
#   1. `autorig --backend cpu rig MESH -o rig.glb --report report.json --preview rig.png`
#      (no --force): rigged, or refused with the one-line reason from stderr;
#   2. rigged: `autorig eval rig.glb GT.json --json`; refused: the same on a `--force` rig,
#      marked "forced", so every model has figures;
#   3. skinning with the artist skeleton: `autorig --backend cpu rig MESH --skeleton GT.json
#      -o skel.glb`, then `autorig eval skel.glb GT.json --json` (skin L1, precision, recall,
#      and the deformation error in the gt's poses where it has some), or the reason it was
#      refused.
# Outputs under bench-out/devset/ (<model>/ holds each run's files, stderr and exit status).
# The data folder is ../shared/data from the repository root; DEVSET_DATA overrides it (a git
# worktree sits one level deeper than the main checkout).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
data=${DEVSET_DATA:-../shared/data}
if [ ! -d "$data/gt" ]; then
  echo "devset: $data/gt is not here (the dev set lives in ../shared/data; DEVSET_DATA=DIR overrides)" >&2
  exit 1
fi
gallery=
[ "${1:-}" = --gallery ] && gallery=docs/gallery
bin=${AUTORIG_BIN:-target/release/autorig}
if [ -z "${AUTORIG_BIN:-}" ]; then
  cargo build --release -q || { echo "devset: cargo build --release failed" >&2; exit 1; }
fi
out=bench-out/devset
mkdir -p "$out"

# The mesh of each gt file (../shared/data/gt/README.md: the `source` field in the JSON is the
# upstream file, not the local one).
mesh_of() {
  case "$1" in
    CesiumMan) echo "$data/cesium-man/CesiumMan.glb" ;;
    makehuman_cmu) echo "$data/makehuman/base.obj" ;;   # the body group is the main body
    anime_boy) echo "$data/humanoids/anime_boy/scene.gltf" ;;
    *) echo "$data/humanoids/$1.glb" ;;
  esac
}

# run NAME CMD...: runs CMD with stdout/stderr/rc into $dir/NAME.{out,err,rc}
run() {
  local name=$1; shift
  "$@" >"$dir/$name.out" 2>"$dir/$name.err"
  echo $? >"$dir/$name.rc"
}

models=${MODELS:-$(cd "$data/gt" && ls *.json | sed 's/\.json$//' | LC_ALL=C sort)}
for m in $models; do
  gt="$data/gt/$m.json"
  mesh=$(mesh_of "$m")
  dir="$out/$m"
  rm -rf "$dir"; mkdir -p "$dir"
  if [ ! -f "$mesh" ]; then
    echo "missing mesh: $mesh" >"$dir/rig.err"; echo 1 >"$dir/rig.rc"
    continue
  fi
  echo "devset: $m" >&2
  run rig "$bin" --backend cpu --quiet rig "$mesh" -o "$dir/rig.glb" --report "$dir/report.json" \
    --preview "$dir/rig.png"
  scored=rig
  if [ "$(cat "$dir/rig.rc")" != 0 ]; then
    run forced "$bin" --backend cpu --quiet rig "$mesh" -o "$dir/forced.glb" \
      --report "$dir/forced-report.json" --preview "$dir/forced.png" --force
    scored=forced
  fi
  if [ -f "$dir/$scored.glb" ]; then
    run eval "$bin" eval "$dir/$scored.glb" "$gt" --json
    if [ -n "$gallery" ]; then
      mkdir -p "$gallery"
      run small "$bin" --backend cpu --quiet preview "$dir/$scored.glb" -o "$gallery/$m.png" \
        --width 800 --height 450
      # A character written with a skin per part: one joint's weights read back from the file,
      # across all its parts (issue 19).
      if python3 -c 'import json,struct,sys; b=open(sys.argv[1],"rb").read(); n=struct.unpack_from("<I",b,12)[0]; sys.exit(len(json.loads(b[20:20+n]).get("skins",[]))<2)' "$dir/$scored.glb"; then
        run weights "$bin" --backend cpu --quiet preview "$dir/$scored.glb" \
          -o "$gallery/$m-weights.png" --weights left_upper_leg --width 800 --height 450 --no-skeleton
      fi
    fi
  fi
  run skel "$bin" --backend cpu --quiet rig "$mesh" --skeleton "$gt" -o "$dir/skel.glb" \
    --report "$dir/skel-report.json"
  if [ "$(cat "$dir/skel.rc")" = 0 ]; then
    run skel-eval "$bin" eval "$dir/skel.glb" "$gt" --json
    # The weights alone (issue 19, done-when 4): a character of several parts (the skinned
    # mesh's connected components, from the rig's report), with its artist skeleton, one arm's
    # and one leg's weights (the artist's joints with those canonical names), so a wrong
    # extracted skeleton does not hide how its parts are weighted.
    if [ -n "$gallery" ] && python3 -c 'import json,sys; sys.exit(json.load(open(sys.argv[1]))["skin"]["components"] < 2)' "$dir/skel-report.json"; then
      for part in left_upper_leg left_upper_arm; do
        joint=$(python3 -c 'import json,sys; print(next((j["name"] for j in json.load(open(sys.argv[1]))["joints"] if j.get("canonical")==sys.argv[2]),""))' "$gt" "$part")
        [ -n "$joint" ] && run "skin-$part" "$bin" --backend cpu --quiet preview "$dir/skel.glb" \
          -o "$gallery/$m-skin-$part.png" --weights "$joint" --width 800 --height 450 --no-skeleton
      done
    fi
  fi
done
python3 "$here/table.py" "$out" "$data" $models ${gallery:+--gallery "$gallery"}
