# CSPC on Walker2d-v5 with CSPC's own values of the reference keys (docs/decisions.md: fixed turns of T = 1e4,
# no re-injection, deterministic scoring, SAC's updates one per step): the CSPC of the MuJoCo study
# (results/study-mujoco/walker2d.yaml) and the base of the ablations. The shipped recipes/cspc_walker2d.yaml
# is this recipe: the study found no evidence for CSPC-ref's keys over these (docs/decisions.md).
extends: cspc_hopper.yaml
name: cspc_walker2d   # the study's run folders (results/study-mujoco/walker2d/cspc_walker2d_seed<k>)
env: Walker2d-v5
