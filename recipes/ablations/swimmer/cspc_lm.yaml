# recipes/ablations/cspc_lm.yaml (set on Walker2d-v5, the paper's ablation env) on Swimmer-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../cspc_lm.yaml
name: cspc_lm_swimmer
env: Swimmer-v5
