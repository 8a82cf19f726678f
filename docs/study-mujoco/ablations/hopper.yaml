# Issue 16's ablations on Hopper-v5, if the MuJoCo study finds CSPC behind there: CSPC-LM (no local memory),
# CSPC-CE (no transfers), 3SAC and C3SAC, at the study's budget and seeds, beside the study's CSPC and SAC runs.
#   chdrl study docs/study-mujoco/ablations/hopper.yaml --jobs 2 --checkpoint-dir /work/study-checkpoints
#   chdrl report docs/study-mujoco/ablations/hopper docs/study-mujoco/hopper/cspc_hopper_seed* \
#       docs/study-mujoco/hopper/sac_hopper_seed* --out docs/study-mujoco/ablations/hopper/report
recipes:
  - ../../../recipes/ablations/hopper/cspc_lm.yaml
  - ../../../recipes/ablations/hopper/cspc_ce.yaml
  - ../../../recipes/ablations/hopper/3sac.yaml
  - ../../../recipes/ablations/hopper/c3sac.yaml
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: hopper
