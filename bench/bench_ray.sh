#!/usr/bin/env bash
# Ray vs local processes, one machine, side by side in one run:
#  1. a 2-run study (recipes/pendulum/sac.yaml, seeds 0 and 1, 3000 steps): --jobs 2 vs --backend ray (local Ray);
#  2. CSPC on Pendulum-v1 (recipes/pendulum/cspc.yaml, 10000 summed steps) with its agent worker as a process
#     (coop.backend: process) vs a Ray actor (coop.backend: ray); the two must give the same curves.
# Usage: bash bench/bench_ray.sh [OUT_FILE]   (CHDRL=path/to/chdrl to pick the executable)
set -euo pipefail
CHDRL=${CHDRL:-chdrl}
OUT=${1:-bench/results/ray_overhead.txt}
WORK=$(mktemp -d)
PY=$(dirname "$(command -v "$CHDRL")")/python
{
echo "# command: bash bench/bench_ray.sh $OUT"
echo "# $(date -u +%F) $(uname -m), $("$PY" -c 'import torch, torchrl, ray; print(f"torch {torch.__version__}, torchrl {torchrl.__version__}, ray {ray.__version__}")'), $(nproc) cores"
mkdir -p "$WORK/recipes"
cp recipes/pendulum/sac.yaml "$WORK/recipes/sac.yaml"
for backend in processes ray; do
  cat > "$WORK/study_$backend.yaml" <<YAML
recipes: [recipes/sac.yaml]
seeds: [0, 1]
total_steps: 3000
overrides: [eval.every=1000]
out: results_$backend
YAML
  args=(--jobs 2); [ "$backend" = ray ] && args=(--backend ray)
  start=$(date +%s.%N)
  "$CHDRL" study "$WORK/study_$backend.yaml" "${args[@]}" --no-progress > "$WORK/study_$backend.log" 2>&1
  end=$(date +%s.%N)
  declare "study_$backend=$(echo "$end - $start" | bc)"
  echo "study (2 runs x 3000 steps), $backend: wall $(echo "$end - $start" | bc) s"
done
for backend in process ray; do
  start=$(date +%s.%N)
  "$CHDRL" train recipes/pendulum/cspc.yaml coop.worker=true coop.backend=$backend --run-dir "$WORK" \
      --run-name cspc_$backend --no-progress > "$WORK/cspc_$backend.log" 2>&1
  end=$(date +%s.%N)
  declare "cspc_$backend=$(echo "$end - $start" | bc)"
  echo "CSPC Pendulum 10000 summed steps, coop.backend: $backend: wall $(echo "$end - $start" | bc) s; $(tail -1 "$WORK/cspc_$backend.log")"
done
echo "RATIO study wall, ray / processes: $(echo "scale=3; $study_ray / $study_processes" | bc)"
echo "RATIO CSPC wall, coop.backend ray / process: $(echo "scale=3; $cspc_ray / $cspc_process" | bc)"
"$PY" bench/compare_runs.py "$WORK/cspc_process" "$WORK/cspc_ray" | head -1
} 2>&1 | tee "$OUT"
rm -rf "$WORK"
