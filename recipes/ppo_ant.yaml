# PPO alone on Ant-v5: recipes/ppo_hopper.yaml's settings (the CSPC recipes' PPO).
extends: ppo_hopper.yaml
name: ppo_ant
env: Ant-v5
