#!/usr/bin/env bash
# The benchmark runs behind bench/RESULTS.md, one after the other on a quiet machine (`make bench`).
# Each prints its machine/date header; the output goes to bench/results/<name>.txt. (The sac_vs_sb3 configs
# name threads and flush_denormal: the defaults are threads auto and flush_denormal true.)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
out=bench/results
mkdir -p "$out"
run() { name=$1; shift; echo "\$ python $*" | tee "$out/$name.txt"; "$PY" "$@" 2>&1 | grep -v -E "\[torchrl\]\[INFO\]|Warning|warn" | tee -a "$out/$name.txt"; }

run update_t1 bench/bench_update.py --threads 1 --rounds 3 \
    --modes torchrl,torchrl+fused,lean+foreach,lean,lean+compile-nofix,lean+compile,lean+compile+bf16-nofix,lean+compile+bf16
run update_t2 bench/bench_update.py --threads 2 --rounds 3 \
    --modes torchrl+fused,lean,lean+compile-nofix,lean+compile,lean+compile+bf16-nofix,lean+compile+bf16
run sac_vs_sb3 bench/bench_sac.py --steps 2000 --rounds 3 --sb3-ftz \
    --config "unoptimised:threads=1,flush_denormal=false,impl=torchrl,fused_adam=false" \
    --config "lean:threads=1,flush_denormal=false" \
    --config "lean-t2:threads=2,flush_denormal=false" \
    --config "c-t2:threads=2,flush_denormal=false,compile=default" \
    --config "c-t2-ftz:threads=2,flush_denormal=true,compile=default" \
    --config "bf16c-t2-ftz:threads=2,flush_denormal=true,precision=bfloat16,compile=default" \
    --config "c-t2-ftz-fpb10:threads=2,flush_denormal=true,compile=default,frames_per_batch=10" \
    --config "bf16c-t2-ftz-fpb10:threads=2,flush_denormal=true,precision=bfloat16,compile=default,frames_per_batch=10"
run sac_vs_sb3_shipped bench/bench_sac.py --steps 2000 --rounds 3 \
    --config "shipped-paper:recipe=recipes/sac_hopper.yaml" --config "shipped-sb3-sizes:compile=default"
run cspc_vs_sac bench/bench_cspc.py --steps 8000 --rounds 2
run memory_torchrl_buffer bench/bench_memory.py
