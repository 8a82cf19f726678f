# SAC alone on Ant-v5: recipes/sac_hopper.yaml's settings (the CSPC recipes' SAC).
extends: sac_hopper.yaml
name: sac_ant
env: Ant-v5
