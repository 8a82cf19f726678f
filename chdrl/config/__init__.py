"""The recipe: its schema (:mod:`chdrl.config.schema`) and its loading, overrides and checks."""

from chdrl.config.recipe import Recipe, apply_overrides, load_recipe, recipe_differences, validate_recipe

__all__ = ["Recipe", "load_recipe", "validate_recipe", "apply_overrides", "recipe_differences"]
