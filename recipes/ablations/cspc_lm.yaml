# CSPC-LM: no local memory - SAC replays all experience uniformly from the global memory.
extends: ../cspc_own_walker2d.yaml
name: cspc_lm_walker2d
method: CSPC-LM
memory: {use_local: false}
