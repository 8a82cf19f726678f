# CSPC on Walker2d-v5, as shipped: the paper's settings with the reference code's cooperation keys (CSPC-ref:
# re-injection into CEM, SAC and PPO scored with sampled actions, the reference's turn lengths, SAC's updates for
# a local turn as one block after it). The MuJoCo study (results/study-mujoco/README.md, Walker2d-v5, 5 seeds at
# 3e5 summed steps) chose these keys on held-out scores that counted scorings past the budget; capped at the
# budget, with both intervals, neither key set is ahead (docs/decisions.md says so, and what decides it again).
# CSPC's own keys: recipes/cspc_own_walker2d.yaml.
# The cooperation keys are CSPC-ref's as that study ran them (recipes/reference_v1/), not the later ones.
extends: reference_v1/cspc_reference_walker2d.yaml
name: cspc_walker2d
