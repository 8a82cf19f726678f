# The paper's budget on the paper's Ant (chdrl/AntPaper-v5: Ant-v5 without contact forces in its observation or
# contact cost in its reward, as the paper's Ant-v2 ran): CSPC-ref (the behaviour of the authors' code) and SAC
# alone, 5 seeds, 1e6 summed steps, scored every 1e4. Planned for a cluster (README.md in this folder), not run on two cores.
#   chdrl study results/study-mujoco/paper-budget/ant_1e6.yaml --backend ray --address HEAD:6379 --checkpoint-dir <shared folder>
recipes: [../../../recipes/cspc_reference_ant_paperobs.yaml, ../../../recipes/sac_ant_paperobs.yaml]
seeds: [0, 1, 2, 3, 4]
total_steps: 1000000
overrides: [eval.every=10000]
out: ant_1e6
