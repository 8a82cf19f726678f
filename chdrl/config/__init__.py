"""The recipe: its schema (:mod:`chdrl.config.schema`) and its loading, overrides and checks.

The names below are imported on first use (as in :mod:`chdrl`): :mod:`chdrl.config.files`, which reads and
checks the files, loads no torch.
"""

from __future__ import annotations

__all__ = ["Recipe", "load_recipe", "validate_recipe", "apply_overrides", "recipe_differences"]


def __getattr__(name: str):
    if name not in __all__:
        raise AttributeError(f"module 'chdrl.config' has no attribute {name!r}")
    from chdrl.config import recipe

    value = getattr(recipe, name)
    globals()[name] = value  # the next access is a plain lookup
    return value
