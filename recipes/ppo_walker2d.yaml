# PPO alone on Walker2d-v5: recipes/ppo_hopper.yaml's settings (the CSPC recipes' PPO).
extends: ppo_hopper.yaml
name: ppo_walker2d
env: Walker2d-v5
