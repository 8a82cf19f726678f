"""Each agent learns a cheap task within a small budget (seeded; thresholds set from runs made here).

Random policy, seed 0: Pendulum-v1 eval return -1311; InvertedPendulum-v5 6. These tests' own runs
(torch 2.13 CPU, `pytest -s tests/test_learning.py` prints the curves; AMD EPYC Zen 3): SAC InvertedPendulum-v5,
untrained 4-10 -> 107, 56, 90, 69, 65 at 2500 steps for seeds 0-4 (every one of them learns: another CPU kind's
float rounding makes another trajectory of a seed, so the threshold holds for every seed tried, not for one; on
Pendulum-v1 at 3000 steps SAC reached -216, -998, -217, -254, -1227 for seeds 0-4, a swing-up found or not;
bfloat16, emulated on this AVX2 CPU: 97 and 96 for seeds 0 and 1);
PPO InvertedPendulum-v5 7 -> 84, 86, 161, 173 at 8000, best 173, 74, 112, 118 for seeds 0-3; CEM
InvertedPendulum-v5 6 -> 170 at 20014, best 383 and 276 for seeds 1 and 2.
"""

import pytest
from helpers import tiny_recipe

from chdrl.config import validate_recipe
from chdrl.coop import train
from chdrl.core.machine import native_bfloat16
from chdrl.core.runlog import RunLog


def _run(tmp_path, raw):
    recipe = validate_recipe(raw)
    summary = train(recipe, RunLog(recipe, root=tmp_path), progress=False)
    print(recipe.agents, [(s, round(v, 1)) for s, v in summary["curve"]])  # pytest -s shows the curves
    return summary


@pytest.mark.parametrize(
    "precision",
    [
        "float32",
        pytest.param(
            "bfloat16",
            marks=pytest.mark.skipif(
                not native_bfloat16(),
                reason="bfloat16 is emulated on this CPU (no avx512_bf16 / amx_bf16): twice float32's "
                "time and no run would use it; test_sac_loss.py::test_bfloat16_update_stays_close_to_float32 still checks it",
            ),
        ),
    ],
)
def test_sac_learns_inverted_pendulum(tmp_path, precision):
    raw = tiny_recipe(
        {
            "type": "sac",
            "random_steps": 500,
            "update_after": 250,
            "batch_size": 128,
            "polyak": 0.99,
            "precision": precision,
        },
        env="InvertedPendulum-v5",
        steps=2500,
        hidden=(64, 64),
        every=500,  # (each scoring ends a turn, and a turn starts fresh episodes: the seeds were tried so)
        episodes=5,
    )
    summary = _run(tmp_path, raw)
    assert summary["curve"][0][1] < 20  # untrained
    assert summary["final_score"] > 40, summary["curve"]


def test_ppo_learns_inverted_pendulum(tmp_path):
    raw = tiny_recipe(
        {
            "type": "ppo",
            "rollout_steps": 1000,
            "epochs": 10,
            "value_epochs": 10,
            "minibatch_size": 200,
            "target_kl": None,
            "log_std_init": -1.0,
            "pi_lr": 0.001,
        },
        env="InvertedPendulum-v5",
        steps=8000,
        hidden=(64, 64),
        every=2000,
        episodes=5,
    )
    summary = _run(tmp_path, raw)
    assert summary["summed_steps"] == 8000  # 8 rollouts of 1000 steps
    assert summary["curve"][0][1] < 20  # untrained
    assert summary["best_score"] > 60, summary["curve"]  # (every seed tried: seed 1's best is 74)


def test_cem_learns_inverted_pendulum(tmp_path):
    raw = tiny_recipe(
        {"type": "cem", "sigma_init": 0.1, "damp": 0.01, "damp_limit": 0.001},
        env="InvertedPendulum-v5",
        steps=20000,
        hidden=(16,),
        every=4000,
        episodes=5,
    )
    summary = _run(tmp_path, raw)
    assert summary["summed_steps"] >= 20000  # whole episodes: CEM may overshoot by < one episode
    assert summary["best_score"] > 100, summary["curve"]
