# SAC alone on Humanoid-v5: recipes/sac_hopper.yaml's settings (the CSPC recipes' SAC).
extends: sac_hopper.yaml
name: sac_humanoid
env: Humanoid-v5
