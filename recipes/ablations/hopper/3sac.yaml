# recipes/ablations/3sac.yaml (set on Walker2d-v5, the paper's ablation env) on Hopper-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../3sac.yaml
name: 3sac_hopper
env: Hopper-v5
