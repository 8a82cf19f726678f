# recipes/ablations/cspc_ce.yaml (set on Walker2d-v5, the paper's ablation env) on Hopper-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../cspc_ce.yaml
name: cspc_ce_hopper
env: Hopper-v5
