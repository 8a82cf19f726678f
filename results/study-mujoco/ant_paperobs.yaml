# The paper's Ant: Ant-v5 without contact forces in its observation or contact cost in its reward
# (chdrl/AntPaper-v5, as the paper's -v2 task was under MuJoCo >= 2.0), SAC alone and CSPC-ref (every key of the
# authors' code), 3 seeds each at 3e5 summed steps, beside ant.yaml's v5-default SAC.
#   chdrl study results/study-mujoco/ant_paperobs.yaml --jobs 2 --checkpoint-dir <a folder outside the work tree>
recipes: [../../recipes/sac_ant_paperobs.yaml, ../../recipes/cspc_reference_ant_paperobs.yaml]
seeds: [0, 1, 2]
total_steps: 300000
overrides: [eval.every=10000]
out: ant_paperobs
