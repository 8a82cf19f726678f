"""Agents behind one interface (:class:`~chdrl.agents.base.Agent`) and a registry by recipe ``type``.

Each agent module holds its agent class and, beside it, the config class of its recipe section; one call,
:func:`register_agent`, adds both (an agent defined outside the package registers the same way). The loops
need no change.
"""

from chdrl.agents.a2c import A2CAgent, A2CConfig
from chdrl.agents.base import (
    Agent,
    AgentConfig,
    AgentContext,
    AgentKind,
    CollectorAgent,
    EnvAgent,
    Experience,
    episode_return,
)
from chdrl.agents.cem import CEMAgent, CEMConfig
from chdrl.agents.cmaes import CMAESAgent, CMAESConfig
from chdrl.agents.ppo import PPOAgent, PPOConfig
from chdrl.agents.sac import SACAgent, SACConfig
from chdrl.agents.td3 import TD3Agent, TD3Config
from chdrl.nets import bias_init

AGENTS: dict[str, type[Agent]] = {}  # recipe type -> agent class
AGENT_CONFIGS: dict[str, type[AgentConfig]] = {}  # recipe type -> the config class of its section


def register_agent(type_name: str, agent_cls: type[Agent], config_cls: type[AgentConfig]) -> None:
    """Make ``type: <type_name>`` a recipe agent: ``agent_cls`` built from a ``config_cls`` section.

    Args:
        type_name: the recipe's ``type`` for it (``agents.<name>.type``).
        agent_cls: the agent class, an :class:`Agent` built as ``agent_cls(name, config, ctx)``.
        config_cls: its section's class, a subclass of :class:`AgentConfig`.

    Returns:
        None. The agent is usable in recipes of this process from then on.
    """
    if not (isinstance(config_cls, type) and issubclass(config_cls, AgentConfig)):
        raise TypeError(f"register_agent({type_name!r}, ...): config_cls must subclass chdrl.agents.AgentConfig")
    AGENTS[type_name] = agent_cls
    AGENT_CONFIGS[type_name] = config_cls


def build_agent(name: str, config: AgentConfig, ctx: AgentContext) -> Agent:
    with bias_init(ctx.bias_init):  # network.bias_init, for every network the agent builds
        return AGENTS[config.type](name, config, ctx)


for _type, _agent, _config in [
    ("sac", SACAgent, SACConfig),
    ("ppo", PPOAgent, PPOConfig),
    ("cem", CEMAgent, CEMConfig),
    ("td3", TD3Agent, TD3Config),
    ("a2c", A2CAgent, A2CConfig),
    ("cmaes", CMAESAgent, CMAESConfig),
]:
    register_agent(_type, _agent, _config)

__all__ = [
    "Agent",
    "AgentConfig",
    "AgentKind",
    "EnvAgent",
    "CollectorAgent",
    "AgentContext",
    "Experience",
    "episode_return",
    "SACAgent",
    "SACConfig",
    "PPOAgent",
    "PPOConfig",
    "CEMAgent",
    "CEMConfig",
    "TD3Agent",
    "TD3Config",
    "A2CAgent",
    "A2CConfig",
    "CMAESAgent",
    "CMAESConfig",
    "AGENTS",
    "AGENT_CONFIGS",
    "register_agent",
    "build_agent",
]
