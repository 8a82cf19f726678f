# CSPC on Walker2d-v5: the paper's settings, as recipes/cspc_hopper.yaml.
extends: cspc_hopper.yaml
name: cspc_walker2d
env: Walker2d-v5
