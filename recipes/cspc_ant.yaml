# CSPC on Ant-v5: the paper's settings, as recipes/cspc_hopper.yaml.
extends: cspc_hopper.yaml
name: cspc_ant
env: Ant-v5
