# Separable CEM alone on Walker2d-v5: recipes/cem_swimmer.yaml's settings (the CSPC recipes' CEM), 1e6 steps.
extends: cem_swimmer.yaml
name: cem_walker2d
env: Walker2d-v5
total_steps: 1000000
