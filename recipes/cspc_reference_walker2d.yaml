# CSPC-ref on the task of cspc_own_walker2d.yaml: the behaviour of the authors' code (zhan0903/CSPS) on every key
# where it differs from CSPC (README, Decisions): re-injection into CEM, SAC and PPO scored with sampled
# actions, the reference's turn lengths (CEM's whole generations set each iteration's turns; first target
# 5000, then min(1e4, steps CEM made)), and SAC's updates for a local turn as one block after it.
# The warm-up is CSPC's (turns of 1e4, scored after each): a seed's CSPC and CSPC-ref agree through it.
extends: cspc_own_walker2d.yaml
name: cspc_reference_walker2d
method: CSPC-ref
eval:
  sampled_agents: [sac, ppo]   # the reference's test_policy samples; CEM's members act deterministically
coop:
  reinject: true               # every later CEM turn starts by writing the last transferred policies again
  turns: reference
  iteration_steps: 5000        # the first CEM turn's target (the reference's iteration_steps)
  turn_cap: 10000
  warmup_turn_steps: 10000     # CSPC's warm-up turns
  update_timing: after_local_turn   # sac.update(cem_timesteps) after each local turn
