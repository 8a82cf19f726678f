"""Bad input a new user gives: one clear line each, nothing written outside the run folder."""

import subprocess
import sys
from pathlib import Path

import pytest

from chdrl.cli import main
from chdrl.config import load_recipe
from chdrl.core.errors import RecipeError

ROOT = Path(__file__).resolve().parents[1]
PENDULUM = ROOT / "recipes/pendulum/sac.yaml"


@pytest.mark.parametrize("name", ["../escape", "a/b", "..", ".", ""])
def test_a_recipe_name_is_a_plain_name(name):
    with pytest.raises(RecipeError, match=r"recipe key 'name'.*plain name"):
        load_recipe(PENDULUM, [f"name={name}"] if name else ["name=''"])


@pytest.mark.parametrize("text", ["- a\n- b\n", "just text\n"])
def test_extends_a_file_that_is_not_a_mapping_is_one_line(tmp_path, text):
    (tmp_path / "base.yaml").write_text(text)
    (tmp_path / "child.yaml").write_text("extends: base.yaml\nname: x\n")
    with pytest.raises(RecipeError, match="a recipe to extend must be a YAML mapping") as info:
        load_recipe(tmp_path / "child.yaml")
    assert "\n" not in str(info.value)


def test_an_alias_bomb_is_quoted_short(tmp_path):
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n" for p, c in zip("abcde", "bcdef")
    )
    (tmp_path / "bomb.yaml").write_text(bomb + "name: *f\nenv: Pendulum-v1\ntotal_steps: 10\nagents: {}\n")
    with pytest.raises(RecipeError) as info:
        load_recipe(tmp_path / "bomb.yaml")
    assert len(str(info.value)) < 400 and "\n" not in str(info.value)


def test_threads_zero_names_the_key_only():
    with pytest.raises(RecipeError) as info:
        load_recipe(PENDULUM, ["threads=0"])
    assert str(info.value).startswith("recipe key 'threads':")


def test_cli_resume_of_a_file_and_version(tmp_path, capsys):
    not_a_run = tmp_path / "passwd"
    not_a_run.write_text("root:x:0:0\n")
    # the resume through the entry point in this process (no torch import in a new interpreter); --version on
    # the real command line (it imports no torch)
    code, err = main(["train", "--resume", str(not_a_run)]), capsys.readouterr().err
    assert code == 2 and "is not a chdrl run directory" in err and err.strip().count("\n") == 0, err
    version = subprocess.run(
        [sys.executable, "-m", "chdrl.cli", "--version"], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert version.returncode == 0 and version.stdout.startswith("chdrl ")
