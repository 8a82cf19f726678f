# CSPC-GM: no global sharing - SAC learns only from its own experience.
extends: ../cspc_own_walker2d.yaml
name: cspc_gm_walker2d
method: CSPC-GM
memory: {share_global: false}
