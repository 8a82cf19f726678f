# recipes/ablations/cspc_no_sac.yaml (CSPC-SAC: PPO and CEM, no SAC) on Swimmer-v5: the paper's own account of
# its Swimmer ablations (its ablation study) is that CSPC-SAC ends above CSPC because "the CEM agent has more
# iterations": here CEM gets half of the summed steps instead of CSPC's 90000 of 3e5.
extends: ../cspc_no_sac.yaml
name: cspc_no_sac_swimmer
env: Swimmer-v5
