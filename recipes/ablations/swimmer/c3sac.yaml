# recipes/ablations/c3sac.yaml (set on Walker2d-v5, the paper's ablation env) on Swimmer-v5, for the
# ablations where the MuJoCo study finds CSPC behind.
extends: ../c3sac.yaml
name: c3sac_swimmer
env: Swimmer-v5
