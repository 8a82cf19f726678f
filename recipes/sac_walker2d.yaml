# SAC alone on Walker2d-v5: recipes/sac_hopper.yaml's settings (the CSPC recipes' SAC).
extends: sac_hopper.yaml
name: sac_walker2d
env: Walker2d-v5
