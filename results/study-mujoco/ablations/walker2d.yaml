# The ablations on Walker2d-v5 (the paper's ablation env): CSPC-LM (no local memory), CSPC-CE (no
# transfers), 3SAC and C3SAC, at the MuJoCo study's budget and seeds, beside the study's own CSPC and SAC runs.
#   chdrl study results/study-mujoco/ablations/walker2d.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
# Its report (<out>/report) shows them beside every run of the study's own walker2d folder (report_with).
recipes:
  - ../../../recipes/ablations/cspc_lm.yaml
  - ../../../recipes/ablations/cspc_ce.yaml
  - ../../../recipes/ablations/3sac.yaml
  - ../../../recipes/ablations/c3sac.yaml
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: walker2d
report_with: ['../walker2d/*_seed*']  # the MuJoCo study's walker2d runs (CSPC, SAC, ...), for Table 1 and the comparisons
