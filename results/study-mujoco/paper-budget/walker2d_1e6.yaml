# The paper's budget on Walker2d-v5: CSPC-ref (the behaviour of the authors' code) and SAC alone, 5 seeds, 1e6
# summed steps, scored every 1e4. Run on two cores, one run per core (all ten in: walker2d_1e6/, README.md in
# this folder), with the command in README.md:
#   chdrl study results/study-mujoco/paper-budget/walker2d_1e6.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
# or on a cluster:
#   chdrl study results/study-mujoco/paper-budget/walker2d_1e6.yaml --backend ray --address HEAD:6379 --checkpoint-dir <shared folder>
recipes: [../../../recipes/cspc_reference_walker2d.yaml, ../../../recipes/sac_walker2d.yaml]
seeds: [0, 1, 2, 3, 4]
total_steps: 1000000
overrides: [eval.every=10000]
out: walker2d_1e6
