# 3SAC: three SAC agents that only share the global memory - no transfer, no local memory;
# each updates once per its own env step.
extends: c3sac.yaml
name: 3sac_walker2d
method: 3SAC
memory: {use_local: false}
coop: {cooperative_exploration: false, transfers: [], global_updates: own_steps}
