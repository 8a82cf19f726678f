# recipes/ablations/cspc_ce.yaml (set on Walker2d-v5, the paper's ablation env) on Swimmer-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../cspc_ce.yaml
name: cspc_ce_swimmer
env: Swimmer-v5
