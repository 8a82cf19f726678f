"""User-facing errors: one line, naming what is wrong and how to fix it (the CLI exits 2)."""


class ChdrlError(Exception):
    """Base class for errors caused by user input (recipes, CLI arguments, files)."""


class RecipeError(ChdrlError, ValueError):
    """A recipe (or a CLI override) is invalid."""
