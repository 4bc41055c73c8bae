"""Training configuration: :class:`TrainConfig`, the profiles of ``hyperparameters.yaml`` and the seed ranges.

The seeds a run uses come from the seed plan (:mod:`armbench.core.seeds`): training resets in [0, 80 000), the
periodic evaluation (best-model selection) on 90 000 … 90 009, ``armbench evaluate`` from 95 000, the study from
100 000; so training never sees an evaluation seed, and the best model is not selected on the seeds it is reported
on.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from armbench.core.robots import ROBOTS

ALGOS = ("sac", "td3", "ppo")
BACKENDS = ("pybullet", "analytic")
HYPERPARAMETERS_FILE = Path(__file__).with_name("hyperparameters.yaml")
#: keys of hyperparameters.yaml that are armbench's, not the SB3 constructor's
ARMBENCH_KEYS = ("timesteps", "eval_freq", "checkpoint_freq", "norm_reward", "action_noise", "torch_threads",
                 "init_output_scale")


@functools.lru_cache(maxsize=1)
def _load_profiles() -> dict[str, dict[str, dict[str, Any]]]:
    import yaml

    data = yaml.safe_load(HYPERPARAMETERS_FILE.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{HYPERPARAMETERS_FILE}: expected a mapping profile -> algorithm -> hyperparameters")
    for profile, table in data.items():
        missing = [a for a in ALGOS if a not in (table or {})]
        if missing:
            raise ValueError(f"{HYPERPARAMETERS_FILE}: profile {profile!r} lacks algorithm(s) {missing}")
    return data


#: profile name -> algorithm -> hyperparameters (a read-only view of hyperparameters.yaml)
PROFILES: Mapping[str, Mapping[str, Mapping[str, Any]]] = _load_profiles()


def hyperparameters(profile: str, algo: str) -> dict[str, Any]:
    """A fresh copy of the hyperparameters of ``algo`` in ``profile`` (``ValueError`` if either is unknown)."""
    import copy

    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; accepted: {list(PROFILES)}")
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; accepted: {list(ALGOS)}")
    return copy.deepcopy(dict(PROFILES[profile][algo]))


@dataclasses.dataclass
class TrainConfig:
    """Everything that defines one training run (saved as ``config.yaml`` beside the model).

    :param robot: ``"puma560"`` or ``"prob"``.
    :param base: the base controller's name (``armbench.baselines``) or ``"none"`` (pure RL).
    :param algo: ``"sac"``, ``"td3"`` or ``"ppo"``.
    :param scenario: a scenario name of ``armbench.core.scenarios`` (``"+"`` joins several).
    :param timesteps: training budget in agent steps (summed over envs); ``None`` → the profile's.
    :param seed: the run's seed (SB3's, and the root of the training resets' seeds).
    :param n_envs: parallel training envs (``SubprocVecEnv`` when > 1).
    :param profile: ``"quick"`` or ``"full"`` (``hyperparameters.yaml``).
    :param backend: ``"pybullet"`` or ``"analytic"``.
    :param gains: overrides of the base's default gains (``None``: ``baselines/gains.yaml``).
    :param model: the base controller's model, ``"plant"`` (the plant's own nominal model) or ``"paper"`` (the seed
        paper's closed form; :data:`armbench.envs.dynamics.CONTROLLER_MODELS`). A run folder whose config has no
        ``model`` was trained with ``"paper"`` (:meth:`from_dict`).
    :param alpha: residual bound as a fraction of the torque limit (``None``: 0.2 with a base, 1.0 without).
    :param control_dt: the agent's control period, s (a multiple of the 1 ms physics step).
    :param overrides: hyperparameters replacing the profile's (same keys as ``hyperparameters.yaml``).
    """

    robot: str = "puma560"
    base: str = "ctc-pd"
    algo: str = "sac"
    scenario: str = "uncertainty+payload"
    timesteps: int | None = None
    seed: int = 0
    n_envs: int = 1
    profile: str = "quick"
    backend: str = "pybullet"
    gains: dict[str, Any] | None = None
    model: str = "plant"
    alpha: float | None = None
    control_dt: float = 0.01
    overrides: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        from armbench.baselines import CONTROLLERS
        from armbench.core.scenarios import scenario_names
        from armbench.envs.dynamics import CONTROLLER_MODELS

        def choice(name: str, value: Any, accepted: tuple[str, ...]) -> None:
            if value not in accepted:
                raise ValueError(f"unknown {name} {value!r}; accepted: {list(accepted)}")

        choice("robot", self.robot, list(ROBOTS))
        choice("base", self.base, ("none", *CONTROLLERS))
        choice("algo", self.algo, ALGOS)
        choice("profile", self.profile, tuple(PROFILES))
        choice("backend", self.backend, BACKENDS)
        choice("model", self.model, CONTROLLER_MODELS)
        scenario_names(self.scenario)
        for name in ("seed", "n_envs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "n_envs" else 0):
                raise ValueError(f"{name} must be an integer >= {1 if name == 'n_envs' else 0}, got {v!r}")
        if self.timesteps is not None and (isinstance(self.timesteps, bool) or not isinstance(self.timesteps, int)
                                           or self.timesteps < 1):
            raise ValueError(f"timesteps must be a positive integer or None (the profile's), got {self.timesteps!r}")
        if self.alpha is not None and not (isinstance(self.alpha, (int, float)) and 0 < self.alpha <= 1):
            raise ValueError(f"alpha must be in (0, 1] or None, got {self.alpha!r}")
        if self.gains is not None and not isinstance(self.gains, Mapping):
            raise ValueError(f"gains must be a mapping of gain name -> value or None, got {self.gains!r}")
        if self.gains and self.base == "none":
            raise ValueError("gains given with base='none' (pure RL has no controller)")
        if not (isinstance(self.control_dt, (int, float)) and self.control_dt > 0):
            raise ValueError(f"control_dt must be a positive time in s, got {self.control_dt!r}")
        unknown = sorted(set(self.overrides or {}) - set(hyperparameters(self.profile, self.algo)) -
                         set(ARMBENCH_KEYS))
        if unknown:
            raise ValueError(f"unknown hyperparameter override(s) {unknown} for {self.algo}; accepted: "
                             f"{sorted(set(hyperparameters(self.profile, self.algo)) | set(ARMBENCH_KEYS))}")

    @property
    def hyperparameters(self) -> dict[str, Any]:
        """The profile's hyperparameters of ``algo`` with ``overrides`` applied."""
        hp = hyperparameters(self.profile, self.algo)
        hp.update(dict(self.overrides or {}))
        return hp

    @property
    def total_timesteps(self) -> int:
        """``timesteps`` or the profile's budget."""
        return int(self.timesteps if self.timesteps is not None else self.hyperparameters["timesteps"])

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists instead of arrays) for YAML."""
        from armbench.core.files import to_plain

        return to_plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``. A config written before the controller
        model was recorded gets ``model="paper"``, the model those runs' bases used."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainConfig key(s) {unknown}; accepted: {sorted(names)}")
        return cls(**{"model": "paper", **dict(data)})


__all__ = ["ALGOS", "PROFILES", "TrainConfig", "hyperparameters"]
