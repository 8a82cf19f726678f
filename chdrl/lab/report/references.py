"""The report's fixed references, measured and written: ``python -m chdrl.lab.report.references ENV...``.

For each env, a uniformly random policy's and a still policy's return on the held-out start states
(:func:`chdrl.coop.heldout.random_reference`, :func:`~chdrl.coop.heldout.still_reference`), beside the paper's SAC
figure, into ``references.json`` beside this module (the report's package data), with the command that made it.
"""

from __future__ import annotations

from chdrl.coop.heldout import HELDOUT_SEED, random_reference, still_reference
from chdrl.lab.report.paper import TABLE1

PAPER_SAC = {env: float(column["SAC"][0]) for env, column in TABLE1.items()}
"""The paper's SAC column (max average return; -v2 tasks, 1e6 steps; its Table 1): the 1 of the report's
fixed-reference normalisation."""


def write_references(path: str, envs: list[str], episodes: int = 20) -> dict:
    """Measure each env's random and still references and write the fixed references (with the command) to
    ``path``."""
    import json
    import sys

    from chdrl.core.atomic import atomic_write

    out = {
        "command": "python -m chdrl.lab.report.references " + " ".join(envs) + f" --out {path}",
        "heldout_seed": HELDOUT_SEED,
        "episodes": episodes,
        "paper_sac_note": "the paper's SAC max average return, a -v2 figure at 1e6 steps (the paper's Table 1)",
        "still_note": "the middle of the action box at every step (no torque): standing still, not a normaliser",
        "envs": {
            env: {
                "random": round(random_reference(env, episodes), 3),
                "still": round(still_reference(env, episodes), 3),
                "paper_sac": PAPER_SAC[env],
            }
            for env in envs
        },
    }
    atomic_write(path, lambda fh: fh.write(json.dumps(out, indent=2) + "\n"))
    print(json.dumps(out["envs"]), file=sys.stdout)
    return out


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m chdrl.lab.report.references",
        description="Measure a random and a still policy's return on the held-out start states.",
    )
    parser.add_argument("envs", nargs="+", choices=sorted(PAPER_SAC))
    parser.add_argument("--out", default="chdrl/lab/report/references.json")
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    write_references(args.out, args.envs, args.episodes)
