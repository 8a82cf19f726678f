# The paper's budget on the paper's Humanoid (chdrl/HumanoidPaper-v5: Humanoid-v5 without contact forces in its
# observation or contact cost in its reward, as the paper's Humanoid-v2 ran): CSPC-ref (the behaviour of the
# authors' code) and SAC alone, 5 seeds, 1e6 summed steps, scored every 1e4. Planned for a cluster (README.md in this folder), not run on two cores.
#   chdrl study results/study-mujoco/paper-budget/humanoid_1e6.yaml --backend ray --address HEAD:6379 --checkpoint-dir <shared folder>
recipes: [../../../recipes/cspc_reference_humanoid_paperobs.yaml, ../../../recipes/sac_humanoid_paperobs.yaml]
seeds: [0, 1, 2, 3, 4]
total_steps: 1000000
overrides: [eval.every=10000]
out: humanoid_1e6
