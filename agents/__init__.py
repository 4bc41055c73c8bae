"""Residual Stable-Baselines3 agents on top of the classical baselines.

``ResidualWrapper(env, base, alpha)`` runs a baseline controller at every physics step and adds the agent's
bounded residual torque (gated by the error by default: a zero action is exactly the base); :func:`train` trains
SAC / TD3 / PPO on it (starting exactly as the base, on a seeded mixture of scenarios, with checkpoints, resume
and a best-model selection that never keeps a model worse than its base on nominal); :func:`load_agent` gives an
:class:`Agent` that acts on raw observations. Profiles and hyperparameters: ``hyperparameters.yaml``. Seed ranges:
:mod:`armbench.core.seeds`. See docs/agents.md.
"""

from armbench.agents.config import PROFILES, TrainConfig, hyperparameters
from armbench.agents.loading import Agent, load_agent
from armbench.agents.residual import ResidualWrapper, default_alpha, make_residual_env
from armbench.agents.training import TrainingInterrupted, make_env, train

__all__ = ["PROFILES", "Agent",
           "ResidualWrapper", "TrainConfig", "TrainingInterrupted", "default_alpha", "hyperparameters", "load_agent",
           "make_env", "make_residual_env", "train"]
