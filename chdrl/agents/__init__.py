"""Agents behind one interface (:class:`~chdrl.agents.base.Agent`) and a registry by recipe ``type``.

Add an agent (TD3, A2C, CMA-ES) with :func:`register_agent` and a config class registered through
:func:`chdrl.config.register_agent_config`; the loops need no change.
"""

from chdrl.agents.base import (Agent, AgentContext, AgentKind, CollectorAgent, EnvAgent, EpisodeAssembler, Experience,
                               episode_return)
from chdrl.agents.a2c import A2CAgent
from chdrl.agents.cem import CEMAgent
from chdrl.agents.cmaes import CMAESAgent
from chdrl.agents.ppo import PPOAgent
from chdrl.agents.sac import SACAgent
from chdrl.agents.td3 import TD3Agent

AGENTS: dict[str, type[Agent]] = {"sac": SACAgent, "ppo": PPOAgent, "cem": CEMAgent}


def register_agent(type_name: str, agent_cls: type[Agent]) -> None:
    AGENTS[type_name] = agent_cls


def agent_class(type_name: str) -> type[Agent]:
    return AGENTS[type_name]


def build_agent(name: str, config, ctx: AgentContext) -> Agent:
    return AGENTS[config.type](name, config, ctx)


# added through the registry, as any agent in its own file is (each module registers its config class)
register_agent("td3", TD3Agent)
register_agent("a2c", A2CAgent)
register_agent("cmaes", CMAESAgent)

__all__ = ["Agent", "AgentKind", "EnvAgent", "CollectorAgent", "AgentContext", "Experience", "EpisodeAssembler", "episode_return", "SACAgent",
           "PPOAgent", "CEMAgent", "TD3Agent", "A2CAgent", "CMAESAgent", "AGENTS", "register_agent", "agent_class", "build_agent"]
