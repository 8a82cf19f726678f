# CSPC-CE: no cooperative exploration - no policy transfer; each agent explores and learns by itself.
extends: ../cspc_own_walker2d.yaml
name: cspc_ce_walker2d
method: CSPC-CE
coop: {cooperative_exploration: false}
