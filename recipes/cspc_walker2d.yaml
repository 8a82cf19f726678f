# CSPC on Walker2d-v5, as shipped: the paper's settings with CSPC's own cooperation keys (fixed turns of T = 1e4,
# no re-injection, deterministic scoring, SAC's updates one per step), as on every other env. The MuJoCo study
# (results/study-mujoco/README.md, Walker2d-v5, 5 seeds against 5 at 3e5 summed steps, capped at the budget, both
# intervals) finds CSPC and CSPC-ref v1 level on every figure: no evidence either way, so the paper's keys stay
# (docs/decisions.md). The same recipe is recipes/cspc_own_walker2d.yaml, the name the study and the ablations use.
extends: cspc_own_walker2d.yaml
