"""Recipe and study files on disk: reading them and the path checks, with no torch import, so that a wrong path
or a file that is not YAML answers in one line at once (``chdrl train missing.yaml``)."""

from __future__ import annotations

from pathlib import Path

import yaml

from chdrl.core.errors import RecipeError


def check_recipe_file(path: Path, chain: tuple[Path, ...] = ()) -> None:
    """Refuse a recipe path that is not a file, in one line.

    Args:
        path: the recipe file, or the file an ``extends:`` names.
        chain: the recipe files whose ``extends:`` led here, outermost first (empty for the recipe given).

    Returns:
        None: ``path`` is a file.

    Raises:
        RecipeError: ``path`` is missing, or a folder (with a recipe in it as an example, if it has one).
    """
    if path.is_file():
        return
    what = f"recipe file '{path}'" if not chain else f"'extends: {path}' in {chain[-1]}"
    if path.is_dir():
        found = sorted(p.name for p in path.glob("*.yaml"))[:3]
        hint = f", e.g. {path / found[0]}" if found else ""
        raise RecipeError(f"{what} is a folder, not a recipe file; give one YAML file{hint}")
    raise RecipeError(f"{what} not found; recipes live in recipes/*.yaml")


def read_yaml_file(path: Path, what: str, error: type[RecipeError] = RecipeError):
    """A YAML file's content; a file that is not UTF-8, unreadable or not YAML is one ``error`` line naming it.

    Args:
        path: the file.
        what: how the message names it (``"recipe file"``, ``"study file"``).
        error: the error class raised (a :class:`RecipeError` or a subclass).

    Returns:
        The parsed YAML (None for an empty file).

    Raises:
        RecipeError: (``error``) the file is not UTF-8, cannot be read or is not valid YAML.
    """
    try:
        return yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} '{path}': not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8 YAML"
        ) from None
    except OSError as exc:
        raise error(f"{what} '{path}': cannot be read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" line {line + 1}" if line is not None else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())  # one line
        raise error(f"{what} '{path}'{where}: not valid YAML ({problem})") from None
