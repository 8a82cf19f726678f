# recipes/ablations/c3sac.yaml (set on Walker2d-v5, the paper's ablation env) on Hopper-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../c3sac.yaml
name: c3sac_hopper
env: Hopper-v5
