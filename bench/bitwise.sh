#!/usr/bin/env bash
# Same seed, same numbers across a refactor: runs the bitwise set with the chdrl source tree SRC into OUT, one
# core, so that `bench/bitwise.sh BEFORE_TREE out/before` and `bench/bitwise.sh AFTER_TREE out/after` are then
# compared run by run with `bench/bitwise.sh --compare out/before out/after` (bench/compare_runs.py on each).
#
#   git worktree add --detach ../before <rev>   # the tree before the change
#   bench/bitwise.sh ../before /tmp/bitwise/before && bench/bitwise.sh . /tmp/bitwise/after
#   bench/bitwise.sh --compare /tmp/bitwise/before /tmp/bitwise/after
#
# The set: recipes/pendulum/cspc.yaml with and without the worker, each agent's Pendulum recipe, and a Hopper-v5
# CSPC run of 2e4 summed steps (recipes/cspc_hopper.yaml with T_g = T = 5000, so that it has iterations and
# transfers), and the other instances at 1e4 (below). The recipes are always this tree's, so both sides run the
# same files.
set -euo pipefail
HERE="$(cd "$(dirname "$0")/.." && pwd)"
PY="${PYTHON:-$HERE/.venv/bin/python}"
if [[ "${1:-}" == "--compare" ]]; then
  status=0
  for run in "$2"/*/; do
    name="$(basename "$run")"
    echo "== $name"
    "$PY" "$HERE/bench/compare_runs.py" "$2/$name" "$3/$name" || status=1
  done
  exit $status
fi
SRC="$(cd "$1" && pwd)"; mkdir -p "$2"; OUT="$(cd "$2" && pwd)"
train() {  # NAME RECIPE [OVERRIDES...]
  local name="$1" recipe="$2"; shift 2
  echo "$(date +%T) $name" >&2
  rm -rf "$OUT/$name"
  # from SRC: `python -m` puts the working directory first on sys.path, ahead of PYTHONPATH, so a run started
  # elsewhere (in another checkout) would import that checkout's chdrl
  (cd "$SRC" && PYTHONPATH="$SRC" CHDRL_CORES=1 "$PY" -m chdrl.cli train "$HERE/$recipe" "$@" --run-dir "$OUT" \
    --run-name "$name" --no-progress > "$OUT/$name.log" 2>&1) || { echo "$name failed ($OUT/$name.log):" >&2; tail -3 "$OUT/$name.log" >&2; }
}
train pendulum_cspc recipes/pendulum/cspc.yaml
train pendulum_cspc_worker recipes/pendulum/cspc.yaml coop.worker=true
for agent in sac ppo cem td3 a2c cmaes; do
  train "pendulum_$agent" "recipes/pendulum/$agent.yaml"
done
train hopper_cspc_2e4 recipes/cspc_hopper.yaml total_steps=20000 coop.warmup_steps=5000 coop.iteration_steps=5000 \
  agents.sac.random_steps=2000
# the other instances at 1e4 summed steps (T_g = T = 2500, so that each has iterations and transfers): CSPC-ref
# as the 3e5 study ran it and with every key of the authors' code, TPC, SAC-A2C-CMAES
SMALL=(total_steps=10000 coop.warmup_steps=2500 coop.iteration_steps=2500 coop.gap=0 eval.heldout_episodes=2)
train hopper_cspc_reference_v1_1e4 recipes/reference_v1/cspc_reference_hopper.yaml "${SMALL[@]}" \
  coop.warmup_turn_steps=2500 agents.sac.random_steps=1000
# CSPC-ref with every key of the authors' code (whole SAC episodes, PPO rollouts reset, ...)
train hopper_cspc_reference_1e4 recipes/cspc_reference_hopper.yaml "${SMALL[@]}" coop.warmup_turn_steps=2500 \
  agents.sac.random_steps=1000
train hopper_tpc_1e4 recipes/chdrl_tpc_hopper.yaml "${SMALL[@]}"
train hopper_sac_a2c_cmaes_1e4 recipes/chdrl_sac_a2c_cmaes_hopper.yaml "${SMALL[@]}" agents.sac.random_steps=1000
