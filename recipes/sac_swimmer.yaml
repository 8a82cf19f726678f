# SAC alone on Swimmer-v5: recipes/sac_hopper.yaml's settings, with the paper's 4e6 Swimmer budget.
extends: sac_hopper.yaml
name: sac_swimmer
env: Swimmer-v5
total_steps: 4000000
