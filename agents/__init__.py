"""Residual Stable-Baselines3 agents on top of the classical baselines (issue 5).

``ResidualWrapper(env, base, alpha)`` runs a baseline controller at every physics step and adds the agent's
bounded residual torque; :func:`train` trains SAC / TD3 / PPO on it (VecNormalize, checkpoints, periodic
evaluation on :data:`EVAL_SEEDS`, resume); :func:`load_agent` gives an :class:`Agent` that acts on raw
observations. Profiles and hyperparameters: ``hyperparameters.yaml``. Seed ranges: :mod:`armbench.agents.config`.
See docs/agents.md.
"""

from armbench.agents.config import (
    EVAL_SEEDS,
    EVALUATE_SEED_START,
    PROFILES,
    STUDY_SEED_START,
    TRAIN_SEED_END,
    TrainConfig,
    hyperparameters,
)
from armbench.agents.loading import Agent, load_agent
from armbench.agents.residual import ResidualWrapper, default_alpha, make_residual_env
from armbench.agents.training import TrainingInterrupted, make_env, train

__all__ = ["EVALUATE_SEED_START", "EVAL_SEEDS", "PROFILES", "STUDY_SEED_START", "TRAIN_SEED_END", "Agent",
           "ResidualWrapper", "TrainConfig", "TrainingInterrupted", "default_alpha", "hyperparameters", "load_agent",
           "make_env", "make_residual_env", "train"]
