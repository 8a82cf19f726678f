"""Recipe validation: every bad input is a one-line RecipeError naming the key and the valid choices."""

from pathlib import Path

import pytest
import yaml
from helpers import tiny_recipe

from chdrl.config import load_recipe, validate_recipe
from chdrl.core.errors import RecipeError

ROOT = Path(__file__).resolve().parents[1]
RECIPES = sorted(ROOT.joinpath("recipes").rglob("*.yaml"))
# the committed study files (a study file: a mapping with a 'recipes' list; run directories' recipe.yaml are not)
STUDIES = sorted(
    p
    for p in ROOT.joinpath("results").rglob("*.yaml")
    if p.name != "recipe.yaml" and "recipes" in (yaml.safe_load(p.read_text()) or {})
)
assert len(STUDIES) >= 8, "the committed study files are under results/"


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.stem)
def test_shipped_recipes_load(path):
    recipe = load_recipe(path)
    assert recipe.total_steps > 0 and recipe.agents


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: str(p.relative_to(ROOT / "results")))
def test_committed_study_files_load(path):
    from chdrl.lab.study import load_study

    study = load_study(path)  # every recipe it names, with the study's overrides, seeds and budget
    assert study.recipes and study.seeds and study.total_steps > 0


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: str(p.relative_to(ROOT / "results")))
def test_committed_runs_are_the_runs_their_study_file_defines(path):
    """Every committed run folder was made with the recipe its study file resolves to today (the study refuses a
    folder made with another: `recipe_differences`), so moving or renaming a recipe cannot silently change a run
    the study says it holds."""
    from chdrl.lab.study import load_study, plan

    study = load_study(path)
    runs = plan(study, check_locks=False)  # raises StudyError on a folder made with another recipe
    summaries = {p.parent.name for p in study.out.glob("*/summary.json")}
    assert {r.name for r in runs if r.status == "finished"} == summaries & {r.name for r in runs}


def _err(raw) -> str:
    with pytest.raises(RecipeError) as info:
        validate_recipe(raw)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_unknown_top_level_key():
    raw = tiny_recipe({"type": "sac"})
    raw["totl_steps"] = 5
    msg = _err(raw)
    assert "totl_steps" in msg and "total_steps" in msg


def test_unknown_agent_key_lists_valid_ones():
    msg = _err(tiny_recipe({"type": "sac", "lrr": 0.1}))
    assert "agents.sac.lrr" in msg and "batch_size" in msg and "did you mean 'lr'" in msg


def test_unknown_nested_key():
    raw = tiny_recipe({"type": "sac"})
    raw["eval"]["episods"] = 3
    assert "eval.episods" in _err(raw)


def test_wrong_type():
    msg = _err(tiny_recipe({"type": "sac", "batch_size": "many"}))
    assert "agents.sac.batch_size" in msg and "'many'" in msg


def test_out_of_range():
    raw = tiny_recipe({"type": "sac"})
    raw["memory"]["p_local"] = 1.5
    assert "memory.p_local" in _err(raw)


def test_unknown_env_suggests():
    msg = _err(tiny_recipe({"type": "sac"}, env="Hoper-v5"))
    assert "Hoper-v5" in msg and "Hopper-v5" in msg


def test_unknown_agent_type_lists_choices():
    msg = _err(tiny_recipe({"type": "dqn"}))
    assert "'dqn'" in msg and "sac, ppo, cem" in msg


def test_missing_file(tmp_path):
    with pytest.raises(RecipeError, match="not found"):
        load_recipe(tmp_path / "nope.yaml")


def test_invalid_yaml(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(RecipeError, match="not valid YAML"):
        load_recipe(p)


def test_overrides_apply_and_are_validated(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(tiny_recipe({"type": "sac"})))
    recipe = load_recipe(p, ["agents.sac.lr=3e-4", "total_steps=123", "seed=7"])
    assert recipe.agents["sac"].lr == pytest.approx(3e-4) and recipe.total_steps == 123 and recipe.seed == 7
    with pytest.raises(RecipeError, match="agents.sac.nope"):
        load_recipe(p, ["agents.sac.nope=1"])
    with pytest.raises(RecipeError, match="key.sub=value"):
        load_recipe(p, ["total_steps"])


def test_extends_merges_sections_and_replaces_agents(tmp_path):
    base = tiny_recipe({"type": "sac", "lr": 0.01})
    base["agents"]["ppo"] = {"type": "ppo"}
    base["coop"] = {"transfers": [{"src": "sac", "dst": "ppo"}]}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "child.yaml").write_text(
        "extends: base.yaml\nname: child\neval: {episodes: 3}\ncoop: {transfers: []}\n"
        "agents: {sac: {type: sac, batch_size: 64}}\n"
    )
    recipe = load_recipe(tmp_path / "child.yaml")
    assert recipe.name == "child" and recipe.eval.episodes == 3 and recipe.eval.every == base["eval"]["every"]
    assert list(recipe.agents) == ["sac"]  # the child's agents replace the parent's list
    assert recipe.agents["sac"].batch_size == 64 and recipe.agents["sac"].lr == 1e-3  # not merged with base
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(RecipeError, match="loops back"):
        load_recipe(tmp_path / "loop.yaml")
    (tmp_path / "orphan.yaml").write_text("extends: missing.yaml\n")
    with pytest.raises(RecipeError, match="missing.yaml"):
        load_recipe(tmp_path / "orphan.yaml")


def test_every_ant_recipe_plays_gymnasium_v5s_ant():
    """Ant-v5 as gymnasium ships it, and the same for every method of the study: 105-dim observations (contact
    forces included), healthy z in [0.2, 1.0], 1000-step episodes; no recipe changes the env or its length."""
    from chdrl.core.envs import env_dims, make_env

    ant = [p for p in RECIPES if p.stem.endswith("_ant")]
    assert {p.stem for p in ant} >= {"cspc_ant", "cspc_reference_ant", "sac_ant", "ppo_ant", "cem_ant"}
    recipes = [load_recipe(p) for p in ant]
    assert {r.env for r in recipes} == {"Ant-v5"}
    assert {r.eval.max_episode_steps for r in recipes} == {None}  # the env's own limit
    env = make_env("Ant-v5", seed=0)
    try:
        gym_env = env._env
        assert env_dims(env) == (105, 8)
        assert gym_env.spec.max_episode_steps == 1000 and gym_env.spec.kwargs == {}
        assert gym_env.unwrapped._healthy_z_range == (0.2, 1.0)
        assert gym_env.unwrapped._include_cfrc_ext_in_observation
    finally:
        env.close()


@pytest.mark.parametrize("gap", ["-1", "nan", "inf", "-.inf"])
def test_a_negative_or_non_finite_gap_is_refused_in_one_line_and_exit_2(gap, capsys):
    from chdrl.cli import main

    with pytest.raises(RecipeError, match="coop.gap") as info:
        load_recipe(ROOT / "recipes/cspc_hopper.yaml", [f"coop.gap={gap}"])
    assert "\n" not in str(info.value)
    assert main(["train", str(ROOT / "recipes/cspc_hopper.yaml"), f"coop.gap={gap}", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "coop.gap" in err and "Traceback" not in err
    assert load_recipe(ROOT / "recipes/cspc_hopper.yaml", ["coop.gap=always"]).coop.gap == "always"
