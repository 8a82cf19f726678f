# Separable CEM alone on Ant-v5: recipes/cem_swimmer.yaml's settings (the CSPC recipes' CEM), 1e6 steps.
extends: cem_swimmer.yaml
name: cem_ant
env: Ant-v5
total_steps: 1000000
