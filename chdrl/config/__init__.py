from chdrl.config.recipe import Recipe, apply_overrides, load_recipe, recipe_differences, validate_recipe
from chdrl.config.schema import AGENT_CONFIGS, AgentConfig, CEMConfig, PPOConfig, SACConfig, register_agent_config

__all__ = ["Recipe", "load_recipe", "validate_recipe", "apply_overrides", "recipe_differences", "AGENT_CONFIGS", "AgentConfig",
           "SACConfig", "PPOConfig", "CEMConfig", "register_agent_config"]
