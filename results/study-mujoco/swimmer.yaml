# The MuJoCo study, swimmer: CSPC against its own agents alone, the paper's settings and the
# shipped fast keys, one summed-step budget for all, seeds 0-2. Single agents are scored every 1e4 summed
# steps (CSPC: after the warm-up's turns and each iteration of 3 x 1e4).
#   chdrl study results/study-mujoco/swimmer.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
recipes: [../../recipes/cspc_swimmer.yaml, ../../recipes/sac_swimmer.yaml, ../../recipes/cem_swimmer.yaml]
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: swimmer
