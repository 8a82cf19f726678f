# C3SAC: three SAC agents with CE and LGM - one global SAC transfers to two local SACs;
# the local SACs learn from the shared global memory, the global one from local-global memory.
extends: ../cspc_own_walker2d.yaml
name: c3sac_walker2d
method: C3SAC
coop:
  global_agent: sac
  order: [sac_2, sac_3, sac]
  transfers: [{src: sac, dst: sac_2}, {src: sac, dst: sac_3}]
agents:  # an agents section replaces the parent's whole list
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 10000,
        compile: default}
  sac_2: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 0,
          compile: default}
  sac_3: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 0,
          compile: default}
