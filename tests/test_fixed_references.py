"""The fixed references on the held-out start states: a random policy (the 0 of the report's normalisation)
and a still one (the middle of the action box), which on Ant-v5 earns the healthy reward of standing."""

import json
from pathlib import Path

from chdrl.coop.heldout import random_reference, still_reference
from chdrl.lab.report.references import PAPER_SAC

REFERENCES = Path(__file__).resolve().parents[1] / "chdrl/lab/report/references.json"


def test_standing_still_on_ant_earns_the_healthy_reward_that_random_actions_lose():
    still, random = still_reference("Ant-v5", episodes=1), random_reference("Ant-v5", episodes=1)
    assert 950 < still < 1010  # 1 per step for 1000 steps, give or take a little drift and contact cost
    assert random < 100
    assert still == still_reference("Ant-v5", episodes=1)  # the held-out start states are fixed


def test_the_committed_references_cover_every_env_with_both_policies():
    data = json.loads(REFERENCES.read_text())
    assert sorted(data["envs"]) == sorted(PAPER_SAC)
    for env, refs in data["envs"].items():
        assert set(refs) == {"random", "still", "paper_sac"}, env
        assert refs["paper_sac"] == PAPER_SAC[env]
