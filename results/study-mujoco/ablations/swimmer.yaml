# The ablations on Swimmer-v5, if the MuJoCo study finds CSPC behind there: CSPC-LM (no local memory),
# CSPC-CE (no transfers), 3SAC and C3SAC, at the study's budget and seeds, beside the study's CSPC and SAC runs;
# and CSPC-SAC (PPO + CEM), the variant the paper's Swimmer ablation says ends above CSPC (more steps for CEM).
#   chdrl study results/study-mujoco/ablations/swimmer.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
# Its report (<out>/report) shows them beside every run of the study's own swimmer folder (report_with).
recipes:
  - ../../../recipes/ablations/swimmer/cspc_lm.yaml
  - ../../../recipes/ablations/swimmer/cspc_ce.yaml
  - ../../../recipes/ablations/swimmer/3sac.yaml
  - ../../../recipes/ablations/swimmer/c3sac.yaml
  - ../../../recipes/ablations/swimmer/cspc_no_sac.yaml
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: swimmer
report_with: ['../swimmer/*_seed*']  # the MuJoCo study's swimmer runs (CSPC, SAC, ...), for Table 1 and the comparisons
