"""A trained agent ready to act: :func:`load_agent` → :class:`Agent` (model + its VecNormalize + its config).

Which statistics go with which model file:

| model file | VecNormalize file |
|---|---|
| ``model.zip`` (final) | ``vecnormalize.pkl`` |
| ``best_model.zip`` (best on AGENT_EVAL_SEEDS) | ``best_vecnormalize.pkl`` |
| ``checkpoints/rl_model_<N>_steps.zip`` | ``checkpoints/rl_model_vecnormalize_<N>_steps.pkl`` |

A missing VecNormalize file is an error (an un-normalised observation would silently give another policy), and so
is a checkpoint model that is not part of a complete checkpoint (no manifest listing it: an interrupted save's
leftover; :mod:`armbench.agents.training`).
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
from armbench.agents.config import TrainConfig, mixture_parts
from armbench.agents.training import _CKPT_RE, algo_class, checkpoint_of, make_env, read_run_config


def _files(path: Path) -> tuple[Path, Path, Path]:
    """(model, vecnormalize, run folder) for a run folder or a model file inside one."""
    if path.is_dir():
        path = path / "model.zip"
    if path.suffix != ".zip":
        raise ValueError(f"{path}: expected a run folder or a model .zip (model.zip, best_model.zip, a checkpoint)")
    if not path.is_file():
        raise ValueError(f"model file {path} not found")
    if path.name == "model.zip":
        return path, path.with_name("vecnormalize.pkl"), path.parent
    if path.name == "best_model.zip":
        return path, path.with_name("best_vecnormalize.pkl"), path.parent
    m = _CKPT_RE.match(path.name)
    if m and path.parent.name == "checkpoints":
        ckpt = checkpoint_of(path)
        if ckpt is None:
            raise ValueError(f"{path}: not a complete checkpoint (no manifest lists it with its VecNormalize file: "
                             "an interrupted save left it); use another checkpoint, best_model.zip or model.zip")
        return path, ckpt.files["vecnormalize"], path.parent.parent
    raise ValueError(f"{path}: not a model of an armbench run (model.zip, best_model.zip or "
                     "checkpoints/rl_model_<N>_steps.zip)")


class Agent:
    """A trained policy with the observation normalisation and environment of its training.

    :attr model: the SB3 model. :attr config: its :class:`TrainConfig`. :attr obs_rms: the VecNormalize object
    (statistics frozen). :attr model_path, vecnormalize_path, run_dir: where they came from.
    """

    def __init__(self, model: Any, vecnormalize: Any, config: TrainConfig, model_path: Path, vecnormalize_path: Path,
                 run_dir: Path):
        self.model, self.vecnormalize, self.config = model, vecnormalize, config
        self.model_path, self.vecnormalize_path, self.run_dir = model_path, vecnormalize_path, run_dir

    def make_env(self, scenario: str | None = None, backend: str | None = None, robot: str | None = None) -> Any:
        """A plain ``gym.Env`` wrapped exactly as in training (defaults: the training scenario, backend and robot;
        a mixture gives :class:`~armbench.agents.training.ScenarioMixture`).

        Raises ``ValueError`` naming both sides if the env does not match the model (robot, spaces).
        """
        env = make_env(self.config, scenario=scenario, backend=backend, robot=robot)
        self.check_env(env)
        return env

    def check_env(self, env: Any) -> None:
        """``ValueError`` naming the model and the env if their robot or observation/action spaces differ."""
        env_robot = getattr(env.unwrapped, "robot", None)
        problems = []
        if env_robot != self.config.robot:
            problems.append(f"robot: model {self.config.robot!r}, env {env_robot!r}")
        for name in ("observation_space", "action_space"):
            ms, es = getattr(self.model, name), getattr(env, name)
            if ms.shape != es.shape:
                problems.append(f"{name}: model {ms}, env {es}")
        rms_shape = tuple(self.vecnormalize.obs_rms.mean.shape)
        if rms_shape != tuple(self.model.observation_space.shape):
            problems.append(f"VecNormalize {self.vecnormalize_path} has observation shape {rms_shape}, model "
                            f"{self.model.observation_space.shape}")
        if problems:
            raise ValueError(f"model {self.model_path} (robot {self.config.robot}, base {self.config.base}) does not "
                             f"match the env (robot {env_robot}, terms {getattr(env, 'observation_terms', '?')}): "
                             + "; ".join(problems))

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training (VecNormalize's statistics, clipped; unchanged for the
        scaled observation, whose VecNormalize does not normalise observations)."""
        obs = np.asarray(obs, dtype=np.float32)
        expected = tuple(self.model.observation_space.shape)
        if obs.shape[-len(expected):] != expected:
            raise ValueError(f"observation of shape {obs.shape}; model {self.model_path} expects {expected}")
        return self.vecnormalize.normalize_obs(obs).astype(np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the normalised observation (one observation or a batch)."""
        return self.model.predict(self.normalize(observation), state=state, episode_start=episode_start,
                                  deterministic=deterministic)

    def __repr__(self) -> str:
        c = self.config
        return f"Agent({c.algo} on {c.base}, {c.robot}/{c.scenario}, {self.model_path})"


def load_agent(path: str | Path) -> Agent:
    """Load a trained agent from a run folder (its ``model.zip``) or a model file inside one (see module docstring).

    Raises ``ValueError`` if the model, its VecNormalize file or the run's ``config.yaml`` is missing, or if the
    model's spaces do not match the env its config builds.
    """
    model_path, vn_path, run = _files(Path(path))
    if not vn_path.is_file():
        raise ValueError(f"VecNormalize statistics {vn_path} not found for model {model_path}: the policy was trained "
                         "on normalised observations and cannot run without them")
    cfg = TrainConfig.from_dict(read_run_config(run)["config"])
    try:
        model = algo_class(cfg.algo).load(model_path, device="cpu")
    except (AttributeError, KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"model {model_path} cannot be loaded as a {cfg.algo} model (the algorithm of "
                         f"{run / 'config.yaml'}): {type(exc).__name__}: {exc}") from None
    with open(vn_path, "rb") as f:
        vecnormalize = pickle.load(f)
    vecnormalize.training, vecnormalize.norm_reward = False, False
    agent = Agent(model, vecnormalize, cfg, model_path, vn_path, run)
    env = make_env(cfg, scenario=mixture_parts(cfg.scenario)[0])  # every part of a mixture has the same spaces
    try:
        agent.check_env(env)
    finally:
        env.close()
    return agent


__all__ = ["Agent", "load_agent"]
