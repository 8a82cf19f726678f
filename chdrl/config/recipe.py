"""Load, override and validate a recipe YAML; every failure is one :class:`RecipeError` line."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from chdrl.agents import AGENT_CONFIGS, AGENTS, AgentConfig, AgentKind
from chdrl.config.files import check_recipe_file, read_yaml_file
from chdrl.config.hierarchy import check_hierarchy
from chdrl.config.schema import RecipeModel
from chdrl.core.errors import RecipeError
from chdrl.core.section import KeyProblem


@dataclass
class Recipe:
    """A validated recipe: the typed top level plus one typed config per agent. Every top-level key reads
    through (``recipe.env``, ``recipe.coop.gap``); :meth:`to_dict` gives the keys back.

    Attributes:
        model: the top level, checked (the schema's ``RecipeModel``).
        agents: each agent's name and its checked section (its type's ``AgentConfig``).
        source: where it was read from, for messages.
    """

    model: RecipeModel
    agents: dict[str, AgentConfig]
    source: str = "<dict>"

    def __getattr__(self, item):  # recipe.env, recipe.seed, ... read through to the model
        if item in ("model", "agents", "source"):
            raise AttributeError(item)
        return getattr(self.model, item)

    @property
    def method(self) -> str:
        return self.model.method or self.model.name

    def to_dict(self) -> dict[str, Any]:
        out = self.model.model_dump(mode="json")
        out["agents"] = {k: v.model_dump(mode="json") for k, v in self.agents.items()}
        return out


QUOTE = 200  # an error message quotes at most this many characters of the user's input


def quote(value: Any, limit: int = QUOTE) -> str:
    """``repr(value)``, cut to ``limit`` characters (a YAML alias bomb expands to megabytes)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fmt_loc(prefix: str, loc: tuple) -> str:
    parts = [prefix] if prefix else []
    # pydantic names each member of a union it tried (threads: 'constrained-int', "literal['auto']"): not keys
    parts += [str(p) for p in loc if isinstance(p, int) or str(p).isidentifier()]
    return ".".join(parts) or "<recipe>"


def _check_keys(raw: Any, model: type[BaseModel], path: str) -> None:
    """Reject unknown keys with the list of valid ones (pydantic alone only says 'extra input')."""
    if not isinstance(raw, dict):
        return
    fields = model.model_fields
    for key, value in raw.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise RecipeError(f"unknown recipe key '{where}'{hint}; valid keys here: {', '.join(fields)}")
        ann = fields[key].annotation
        for cand in getattr(ann, "__args__", ()) + (ann,):
            if isinstance(cand, type) and issubclass(cand, BaseModel):
                _check_keys(value, cand, where)
            elif getattr(cand, "__origin__", None) is list:
                inner = cand.__args__[0]
                if isinstance(inner, type) and issubclass(inner, BaseModel) and isinstance(value, list):
                    for i, item in enumerate(value):
                        _check_keys(item, inner, f"{where}.{i}")


def _validate(model: type[BaseModel], raw: Any, path: str):
    _check_keys(raw, model, path)
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        problem = (err.get("ctx") or {}).get("error")
        if isinstance(problem, KeyProblem):  # a cross-key check of the section (a model_validator)
            raise RecipeError(f"recipe key '{_fmt_loc(path, tuple(err['loc']) + (problem.key,))}': {problem}") from None
        got = err.get("input")
        got_s = "" if isinstance(got, dict) else f" (got {quote(got)})"
        raise RecipeError(f"recipe key '{_fmt_loc(path, err['loc'])}': {err['msg']}{got_s}") from None


def _check_env(env_id: str) -> None:
    import gymnasium as gym

    from chdrl.core.envs import registered_env

    if env_id not in gym.registry and not registered_env(env_id):
        close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else "; MuJoCo tasks look like 'Hopper-v5'"
        raise RecipeError(
            f"recipe key 'env': unknown gymnasium env id '{env_id}'{hint} (an env of your own: "
            f"gymnasium.register, or chdrl.register_env)"
        )


def _check_device_options(device: str, agents: dict[str, AgentConfig]) -> None:
    """``device`` names a torch device type chdrl runs on; agent options that need a device agree with it."""
    import torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, ValueError):
        raise RecipeError(f"recipe key 'device': {device!r} is not a torch device; use cpu, cuda or cuda:N") from None
    if kind not in ("cpu", "cuda"):
        raise RecipeError(f"recipe key 'device': {device} is not supported; use cpu or cuda")
    for name, cfg in agents.items():
        if getattr(cfg, "compile", None) == "reduce-overhead" and kind != "cuda":
            raise RecipeError(
                f"recipe key 'agents.{name}.compile': reduce-overhead (CUDA graphs) needs device: cuda; "
                f"use default or false on {kind}"
            )


def _check_sampled_agents(names: list[str], agents: dict[str, AgentConfig]) -> None:
    """``eval.sampled_agents`` names agents of the recipe that have a stochastic policy to sample from."""
    for i, name in enumerate(names):
        if name not in agents:
            raise RecipeError(
                f"recipe key 'eval.sampled_agents.{i}': unknown agent '{name}'; agents of this "
                f"recipe: {', '.join(agents)}"
            )
        cls = AGENTS.get(agents[name].type)
        if cls is not None and cls.kind is AgentKind.POPULATION:
            raise RecipeError(
                f"recipe key 'eval.sampled_agents.{i}': '{name}' is a population agent, whose members "
                f"act deterministically; list only agents with a stochastic policy (sac, ppo, ...)"
            )


def validate_recipe(raw: Any, source: str = "<dict>") -> Recipe:
    """A recipe from its keys, checked: an unknown key, a wrong type or a failed cross-key check is one line.

    Args:
        raw: the recipe's keys, as a YAML file holds them (``extends`` already resolved).
        source: where they came from, for the messages.

    Returns:
        The validated :class:`Recipe`.

    Raises:
        RecipeError: naming the key that is wrong and what it takes.
    """
    if not isinstance(raw, dict):
        raise RecipeError(f"{source}: a recipe must be a YAML mapping, got {type(raw).__name__}")
    model = _validate(RecipeModel, raw, "")
    if not model.agents:
        raise RecipeError("recipe key 'agents': at least one agent is required")
    agents: dict[str, AgentConfig] = {}
    for name, section in model.agents.items():
        where = f"agents.{name}"
        if not isinstance(section, dict) or "type" not in section:
            raise RecipeError(f"recipe key '{where}.type' is required; choose one of: {', '.join(AGENT_CONFIGS)}")
        kind = section["type"]
        configs = AGENT_CONFIGS
        if kind not in configs:
            raise RecipeError(f"recipe key '{where}.type': unknown agent '{kind}'; choose one of: {', '.join(configs)}")
        agents[name] = _validate(configs[kind], section, where)
    _check_env(model.env)
    _check_device_options(model.device, agents)
    _check_sampled_agents(model.eval.sampled_agents, agents)
    if model.coop is None and len(agents) != 1:
        raise RecipeError(
            "a recipe with several agents needs a 'coop' section (the hierarchy); see recipes/cspc_hopper.yaml"
        )
    if model.coop is not None:
        check_hierarchy(model.coop, agents)
    return Recipe(model=model, agents=agents, source=source)


def parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise RecipeError(f"override '{text}' must look like key.sub=value, e.g. total_steps=100000")
    key, value = text.split("=", 1)
    if not key or any(not p for p in key.split(".")):
        raise RecipeError(f"override '{text}': empty key part")
    try:
        parsed = yaml.safe_load(value) if value != "" else None
    except yaml.YAMLError:
        parsed = value
    return key.split("."), parsed


def apply_overrides(raw: dict, overrides: list[str]) -> dict:
    for text in overrides:
        parts, value = parse_override(text)
        node = raw
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part) if isinstance(node, dict) else None
            if nxt is None:
                nxt = node[part] = {}
            if not isinstance(nxt, dict):
                raise RecipeError(f"override '{text}': '{'.'.join(parts[: i + 1])}' is not a section")
            node = nxt
        node[parts[-1]] = value
    return raw


REPLACED_WHOLE = ("agents",)  # a child recipe's agent list replaces its parent's (to drop or swap agents)


def _deep_merge(base: dict, child: dict, top: bool = True) -> dict:
    out = dict(base)
    for key, value in child.items():
        if top and key in REPLACED_WHOLE:
            out[key] = value
            continue
        out[key] = (
            _deep_merge(out[key], value, top=False)
            if isinstance(value, dict) and isinstance(out.get(key), dict)
            else value
        )
    return out


def _read_yaml(path: Path, chain: tuple[Path, ...] = ()) -> Any:
    """Read a recipe; ``extends: other.yaml`` (relative to this file) deep-merges this one onto it."""
    check_recipe_file(path, chain)
    if path.resolve() in chain:
        raise RecipeError(f"recipe file '{path}': 'extends' loops back to itself")
    raw = read_yaml_file(path, "recipe file") or {}
    if chain and not isinstance(raw, dict):
        raise RecipeError(
            f"'extends: {path}' in {chain[-1]}: a recipe to extend must be a YAML mapping, got "
            f"{type(raw).__name__}; extend a recipe file such as recipes/cspc_hopper.yaml"
        )
    if isinstance(raw, dict) and "extends" in raw:
        parent = raw.pop("extends")
        if not isinstance(parent, str):
            raise RecipeError(f"recipe file '{path}': 'extends' must be a file name, got {quote(parent)}")
        base = _read_yaml(path.parent / parent, chain + (path.resolve(),))
        raw = _deep_merge(base, raw)
    return raw


def read_recipe_file(path: Path) -> Any:
    """A recipe file's raw content, its ``extends`` chain merged (not yet validated)."""
    return _read_yaml(Path(path))


def load_recipe(path: str | Path, overrides: list[str] | None = None) -> Recipe:
    """Read, resolve (``extends:``) and validate a recipe file.

    Args:
        path: the recipe YAML, e.g. ``recipes/cspc_hopper.yaml``.
        overrides: ``key=value`` strings applied on top, dotted for nested keys (``coop.gap=50``).

    Returns:
        The validated :class:`Recipe`.

    Raises:
        RecipeError: a missing file, invalid YAML, or a bad key, type or value, in one line.
    """
    path = Path(path)
    raw = _read_yaml(path)
    if isinstance(raw, dict):
        raw = apply_overrides(raw, overrides or [])
    return validate_recipe(raw, source=str(path))


def recipe_differences(saved: dict, recipe: Recipe) -> list[str]:
    """Top-level keys in which a run's saved recipe (its recipe.yaml, a checkpoint's) differs from ``recipe``.

    The saved one is validated again first, so a key this version of chdrl added since (with its default)
    is no difference: a run made before it can still be resumed, or found finished by a study.
    """
    try:
        saved = validate_recipe(saved).to_dict()
    except RecipeError:  # a key since removed or renamed: compare as saved
        pass
    new = recipe.to_dict()
    return sorted(k for k in set(saved) | set(new) if saved.get(k) != new.get(k))
