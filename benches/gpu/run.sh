#!/usr/bin/env bash
# The real-GPU check (issue 20): builds in release, runs the GPU parity tests on the device, then
# `autorig bench --backend both` with the proxy and with --proxy 0, and writes one Markdown file
# naming the adapter: $OUT_DIR/RESULTS.md (default bench-out/gpu).
#
#   benches/gpu/run.sh [SIZES]            SIZES default 100k,1m,2m
#
# Environment:
#   AUTORIG_BIN       a prebuilt release `autorig` (skips the build: a machine with no registry)
#   AUTORIG_TEST_BIN  a prebuilt integration-test binary (`cargo test --release --test
#                     integration --no-run` prints its path); without either, cargo builds it
#   AUTORIG_MESH      the mesh the sizes are refined from (default: autorig bench's choice,
#                     ../shared/data/scans/armadillo.obj when present, else CesiumMan)
#   OUT_DIR           where the table, logs and bench work go
#   WGPU_ADAPTER_NAME the adapter, as for every autorig command
# Sized for 8 minutes on a 16-core machine with one GPU at the default sizes.
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes=${1:-100k,1m,2m}
out=${OUT_DIR:-bench-out/gpu}
mkdir -p "$out"
log() { printf '%s  %s\n' "$(date -u +%H:%M:%S)" "$*" >&2; }

if [[ -n ${AUTORIG_BIN:-} ]]; then
  bin=$AUTORIG_BIN
else
  log "cargo build --release"
  cargo build --release -q
  bin=target/release/autorig
fi

# The adapter, as the binary sees it (`info` names the one normals and NCV ran on).
adapter=$("$bin" --backend gpu info tests/data/CesiumMan.glb 2>/dev/null \
  | sed -n 's/.*\[normals\/NCV: \(.*\)\]$/\1/p' | head -1)
log "adapter: ${adapter:-none}"

# GPU parity tests: every kernel against its CPU twin, on this device, failing without one.
log "GPU parity tests"
parity=failed
if [[ -n ${AUTORIG_TEST_BIN:-} ]]; then
  AUTORIG_REQUIRE_GPU=1 "$AUTORIG_TEST_BIN" gpu --test-threads 1 >"$out/parity.log" 2>&1 && parity=passed
else
  AUTORIG_REQUIRE_GPU=1 cargo test --release -q --test integration gpu -- --test-threads 1 \
    >"$out/parity.log" 2>&1 && parity=passed
fi
summary=$(grep -E '^test result:' "$out/parity.log" | tail -1 || true)
log "parity: $parity ($summary)"

mesh=()
[[ -n ${AUTORIG_MESH:-} ]] && mesh=(--mesh "$AUTORIG_MESH")
log "bench, proxy on: $sizes"
"$bin" -q --backend both bench --sizes "$sizes" "${mesh[@]}" --work "$out/proxy" >"$out/proxy.md"
log "bench, --proxy 0: $sizes"
"$bin" -q --backend both bench --sizes "$sizes" "${mesh[@]}" --proxy 0 --work "$out/full" >"$out/full.md"

{
  echo "## $(date -u +%Y-%m-%d): ${adapter:-no adapter}"
  echo
  echo "Host: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1);" \
    "GPU parity tests $parity ($summary)."
  echo
  echo "### With the proxy (default)"
  echo
  cat "$out/proxy.md"
  echo
  echo "### Every vertex (--proxy 0)"
  echo
  cat "$out/full.md"
} >"$out/RESULTS.md"
cat "$out/RESULTS.md"
[[ $parity == passed ]]
