# recipes/ablations/cspc_lm.yaml (set on Walker2d-v5, the paper's ablation env) on Hopper-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../cspc_lm.yaml
name: cspc_lm_hopper
env: Hopper-v5
