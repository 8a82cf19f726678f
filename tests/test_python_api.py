"""A run from Python (``Run.from_recipe`` / ``Run.fit``): no run directory unless asked, a result object, an env of
one's own (Algorithm 1 as ``chdrl train`` runs it)."""

import json
import os
import sys
from pathlib import Path

import pytest

import chdrl
from chdrl.core.errors import ChdrlError

ROOT = Path(__file__).resolve().parents[1]

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from cspc_from_python import recipe as cspc_recipe  # noqa: E402


@pytest.fixture(autouse=True)
def _own_env_registry(monkeypatch):
    """Envs registered by a test stay in it (chdrl.register_env's registry is the process's)."""
    from chdrl.core import envs

    monkeypatch.setattr(envs, "_FACTORIES", {})


def sac_recipe(env="Pendulum-v1", steps=1200):
    return {
        "name": "sac_py",
        "method": "SAC",
        "env": env,
        "seed": 1,
        "total_steps": steps,
        "network": {"hidden": [32, 32]},
        "eval": {"episodes": 1, "every": 600, "heldout_episodes": 1},
        "checkpoint": {"every": None},
        "agents": {"sac": {"type": "sac", "random_steps": 300, "update_after": 200, "updates_per_step": 0.25}},
    }


def test_a_run_without_run_dir_writes_nothing_and_computes_what_a_run_with_one_does(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # every arrow fires at every scoring: events to compare at a tiny budget; small networks and batches, two PPO
    # epochs, one episode a scoring
    overrides = ["coop.gap=always", "network.hidden=[16,16]", "eval.episodes=1", "eval.heldout_episodes=1"]
    overrides += ["agents.sac.batch_size=32", "agents.ppo.epochs=2", "agents.ppo.value_epochs=2"]
    bare = chdrl.Run.from_recipe(cspc_recipe(1500), overrides).fit()
    assert os.listdir(tmp_path) == []  # no file at all, not even the recipe's default runs/ folder
    assert bare.run_dir is None and isinstance(bare, chdrl.RunResult)
    filed = chdrl.Run.from_recipe(cspc_recipe(1500), overrides, run_dir=tmp_path / "runs").fit()
    assert filed.run_dir.parent == tmp_path / "runs" and (filed.run_dir / "summary.json").is_file()
    # the same seed computes the same run, files or not: curves, events and final scores
    assert bare.curves == filed.curves and set(bare.curves) == {"sac", "ppo", "cem"}
    assert bare.events == filed.events and len(bare.transfers) == bare.summary["transfers"] > 0
    assert bare.final_scores == filed.final_scores
    clock = {name for name in bare.scalars if name.endswith("wall_time_s")}  # the one thing a seed does not fix
    assert clock and "sac/eval_score" in bare.scalars and set(bare.scalars) == set(filed.scalars)
    assert {k: v for k, v in bare.scalars.items() if k not in clock} == {
        k: v for k, v in filed.scalars.items() if k not in clock
    }  # every other logged scalar, files or not
    assert bare.final_score == bare.final_scores[bare.elite_agent] and bare.summed_steps >= 1500
    on_disk = json.loads((filed.run_dir / "summary.json").read_text())
    assert {name: [tuple(row) for row in curve] for name, curve in on_disk["curves"].items()} == bare.curves


def test_an_env_factory_is_used_for_every_env_the_run_makes(tmp_path, monkeypatch):
    from torchrl.envs import GymEnv

    monkeypatch.chdir(tmp_path)
    made = []

    def factory():
        made.append(1)
        return GymEnv("Pendulum-v1")

    result = chdrl.Run.from_recipe(sac_recipe(env="MyPendulum", steps=600), env_factory=factory).fit()
    # training env, evaluation env, the diagnostics' probe env, the held-out env (final and best)
    assert len(made) >= 4 and result.summed_steps >= 600 and set(result.curves) == {"sac"}
    assert os.listdir(tmp_path) == []
    with pytest.raises(chdrl.core.errors.RecipeError, match="unknown gymnasium env id 'NoSuchEnv'"):
        chdrl.Run.from_recipe(sac_recipe(env="NoSuchEnv"))


def test_an_env_factory_cannot_reach_another_process(tmp_path):
    from torchrl.envs import GymEnv

    with pytest.raises(ChdrlError, match="coop.worker runs agents in another process; set coop.worker=false"):
        chdrl.Run.from_recipe(
            cspc_recipe(3000), ["coop.worker=true", "env=MyPendulum"], env_factory=lambda: GymEnv("Pendulum-v1")
        )
    with pytest.raises(ValueError, match="'Pendulum-v1' is a gymnasium env id; give your env a name of its own"):
        chdrl.register_env("Pendulum-v1", lambda: GymEnv("Pendulum-v1"))


def test_bad_arguments_are_one_line_errors(tmp_path):
    with pytest.raises(TypeError, match="recipe: a recipe file's path, a dict of recipe keys or a Recipe, got int"):
        chdrl.Run.from_recipe(42)
    with pytest.raises(TypeError, match="overrides: a list of 'key=value' strings"):
        chdrl.Run.from_recipe(cspc_recipe(3000), "total_steps=10")
    with pytest.raises(
        ChdrlError, match="memory.storage 'memmap' keeps the replay memory in files: give the run a run_dir"
    ):
        chdrl.Run.from_recipe(cspc_recipe(3000), ["memory.storage=memmap"])
    with pytest.raises(ChdrlError, match="not a chdrl run directory"):
        chdrl.Run.resume(tmp_path)
    with pytest.raises(ChdrlError, match="coop.worker"):  # a start-up failure with a run directory: none is left
        chdrl.Run.from_recipe(
            cspc_recipe(3000), ["coop.worker=true", "env=MyEnv"], run_dir=tmp_path / "runs", env_factory=lambda: None
        )
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_a_recipe_file_or_a_recipe_object_with_overrides(tmp_path, monkeypatch):
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(tmp_path)
    run = chdrl.Run.from_recipe(root / "recipes" / "pendulum" / "sac.yaml", ["total_steps=600", "seed=3"])
    try:
        assert (run.recipe.total_steps, run.recipe.seed, run.recipe.env) == (600, 3, "Pendulum-v1")
    finally:
        run.close()
    again = chdrl.Run.from_recipe(run.recipe, ["seed=4"])  # a Recipe, overridden: the given one is left as it was
    try:
        assert (again.recipe.seed, run.recipe.seed, again.recipe.total_steps) == (4, 3, 600)
    finally:
        again.close()
    with pytest.raises(chdrl.RecipeError, match="recipe key 'total_stepz'"):
        chdrl.Run.from_recipe(root / "recipes" / "pendulum" / "sac.yaml", ["total_stepz=600"])
    assert os.listdir(tmp_path) == []


def test_train_runs_from_python_without_a_run_directory_and_refuses_what_it_cannot_take(
    tmp_path, monkeypatch, tiny_sac
):
    """chdrl.train(recipe, None) failed with "'NoneType' object has no attribute 'dir'"; now None writes nothing."""
    monkeypatch.chdir(tmp_path)
    recipe = chdrl.load_recipe(ROOT / "recipes/pendulum/sac.yaml", tiny_sac)
    summary = chdrl.train(recipe, None, progress=False)
    assert summary["summed_steps"] == 400 and os.listdir(tmp_path) == []
    with pytest.raises(TypeError, match="a Recipe"):
        chdrl.train(str(ROOT / "recipes/pendulum/sac.yaml"))
    with pytest.raises(TypeError, match="run_log"):
        chdrl.train(recipe, "runs/")
    assert chdrl.TorchRLPolicy.__name__ == "TorchRLPolicy" and "TorchRLPolicy" in chdrl.__all__


def test_a_budget_that_ends_inside_the_warmup_is_said_in_one_line(capsys):
    from chdrl.coop.run import Run
    from chdrl.core.runlog import MemoryLog

    recipe = chdrl.load_recipe(ROOT / "recipes/pendulum/cspc.yaml", ["total_steps=100"])
    run = Run(recipe, MemoryLog(), progress=False)
    run.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ends inside the warm-up" in err and f"{recipe.coop.warmup_steps}" in err
