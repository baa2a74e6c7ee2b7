#!/usr/bin/env bash
# Fuzz one loader for a total wall time, restarting after each crash so one bug does not end the
# session. Usage: fuzz/run.sh TARGET SECONDS   (TARGET: obj | gltf | ply | stl | off | fbx)
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). The working corpus
# grows in fuzz/corpus-work/TARGET (ignored); crashing inputs land in fuzz/artifacts/TARGET.
# Afterwards, `cargo +nightly fuzz cmin TARGET fuzz/corpus-work/TARGET` and copy what is worth
# keeping into fuzz/corpus/TARGET, crashes (once fixed) into fuzz/regressions/TARGET: the
# integration test `fuzz_corpus` runs both on every `cargo test`.
set -euo pipefail
cd "$(dirname "$0")"
target=$1
total=$2
mkdir -p "corpus-work/$target" "artifacts/$target" logs
cp -n seeds/"$target"/* corpus/"$target"/* "corpus-work/$target/" 2>/dev/null || true
cargo +nightly fuzz build --sanitizer none -O "$target" >/dev/null 2>&1
bin=target/x86_64-unknown-linux-gnu/release/$target
start=$(date +%s)
runs=0
while :; do
    left=$((total - ($(date +%s) - start)))
    [ "$left" -le 0 ] && break
    runs=$((runs + 1))
    "$bin" "corpus-work/$target" -max_total_time="$left" -max_len=8192 -rss_limit_mb=1024 \
        -timeout=10 -artifact_prefix="artifacts/$target/" -print_final_stats=1 \
        >>"logs/$target.log" 2>&1 || echo "run $runs of $target stopped (exit $?) after $(( $(date +%s) - start )) s" >>"logs/$target.summary"
done
echo "$target: $total s in $runs runs, $(ls "artifacts/$target" | wc -l) artifacts, corpus $(ls "corpus-work/$target" | wc -l) files" >>"logs/$target.summary"
