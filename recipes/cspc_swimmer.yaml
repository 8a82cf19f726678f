# CSPC on Swimmer-v5: the paper's settings, with its 4e6 summed-step budget for Swimmer.
extends: cspc_hopper.yaml
name: cspc_swimmer
env: Swimmer-v5
total_steps: 4000000
