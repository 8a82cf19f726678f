# The ablations on Hopper-v5, if the MuJoCo study finds CSPC behind there: CSPC-LM (no local memory),
# CSPC-CE (no transfers), 3SAC and C3SAC, at the study's budget and seeds, beside the study's CSPC and SAC runs.
#   chdrl study results/study-mujoco/ablations/hopper.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
# Its report (<out>/report) shows them beside every run of the study's own hopper folder (report_with).
recipes:
  - ../../../recipes/ablations/hopper/cspc_lm.yaml
  - ../../../recipes/ablations/hopper/cspc_ce.yaml
  - ../../../recipes/ablations/hopper/3sac.yaml
  - ../../../recipes/ablations/hopper/c3sac.yaml
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: hopper
report_with: ['../hopper/*_seed*']  # the MuJoCo study's hopper runs (CSPC, SAC, ...), for Table 1 and the comparisons
