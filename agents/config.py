"""Training configuration: :class:`TrainConfig`, the profiles of ``hyperparameters.yaml`` and the seed ranges.

The training scenario may be a mixture, ``"a|b|c"``: each training episode draws one of its parts (each itself a
scenario, possibly "+"-joined) from its reset seed (:func:`draw_scenario`). The default,
:data:`DEFAULT_TRAIN_SCENARIO`, holds :data:`HELD_OUT_SCENARIOS` out of training (no time-varying torque, no
band-limited noise, no sensor noise, no friction), so the study's cells on them test generalisation.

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

from armbench.agents.residual import (
    DEFAULT_ERROR_SCALE,
    DEFAULT_GATE,
    DEFAULT_GATE_INTEGRAL_TIME,
    OBSERVATION_MODES,
    RESIDUAL_MODES,
    REWARD_MODES,
    default_residual,
)
from armbench.core.errors import is_finite_real, is_integer
from armbench.core.robots import ROBOTS

ALGOS = ("sac", "td3", "ppo")
#: training backends: one env per process on PyBullet or the analytic plant, or "batched": the native batched vector
#: env (``n_envs`` arms of the analytic URDF plant in one process, :mod:`armbench.agents.vec_residual`)
BACKENDS = ("pybullet", "analytic", "batched")
#: the algorithms a batched run trains (on-policy: one update per rollout of all arms; SAC/TD3's one update per
#: vector step would not use the arms)
BATCHED_ALGOS = ("ppo",)
#: the training rewards: the single env's, and the batched env's relative one
TRAIN_REWARDS = (*REWARD_MODES, "log-relative")
HYPERPARAMETERS_FILE = Path(__file__).with_name("hyperparameters.yaml")
#: keys of hyperparameters.yaml that are armbench's, not the SB3 constructor's
ARMBENCH_KEYS = ("timesteps", "eval_freq", "checkpoint_freq", "norm_reward", "action_noise", "torch_threads",
                 "init_output_scale", "init_log_std", "target_log_std", "warmup", "critic_burn_in")
WARMUPS = ("policy", "random")
#: the default training mixture: every scenario part whose disturbances the held-out scenarios do not add
DEFAULT_TRAIN_SCENARIO = "nominal|constant|uncertainty|payload|uncertainty+payload"
#: the default mixture of a batched run: DEFAULT_TRAIN_SCENARIO's parts that the batched plant can run (no payload)
DEFAULT_BATCHED_TRAIN_SCENARIO = "nominal|constant|uncertainty"
#: scenarios of armbench.core.scenarios with a disturbance no part of DEFAULT_TRAIN_SCENARIO has
HELD_OUT_SCENARIOS = ("time-varying", "noise40", "sensor-noise", "realistic")
#: the seed stream of the mixture draw (apart from the env's own use of the seed)
_MIXTURE_STREAM = 0x6D6978


def mixture_parts(scenario: str) -> list[str]:
    """The parts of a training scenario ``"a|b|c"`` (one part: a single scenario); ``ValueError`` naming a bad one."""
    from armbench.core.scenarios import scenario_names

    if not isinstance(scenario, str) or not scenario:
        raise ValueError(f"scenario must be a non-empty name, got {scenario!r}")
    parts = scenario.split("|")
    if len(set(parts)) != len(parts):
        raise ValueError(f"scenario mixture {scenario!r} names a part twice")
    for part in parts:
        scenario_names(part)
    return parts


def draw_scenario(scenario: str, seed: int) -> str:
    """The part of the mixture ``scenario`` that the episode of reset seed ``seed`` runs (uniform, seeded)."""
    import numpy as np

    parts = mixture_parts(scenario)
    if len(parts) == 1:
        return parts[0]
    rng = np.random.default_rng(np.random.SeedSequence([_MIXTURE_STREAM, int(seed)]))
    return parts[int(rng.integers(len(parts)))]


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


def hyperparameters(profile: str, algo: str, backend: str = "pybullet") -> dict[str, Any]:
    """A fresh copy of the hyperparameters of ``algo`` in ``profile`` (``ValueError`` if either is unknown); with
    ``backend="batched"`` the profile's ``<algo>-batched`` table (many arms per rollout)."""
    import copy

    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; accepted: {list(PROFILES)}")
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; accepted: {list(ALGOS)}")
    if backend == "batched":
        if algo not in BATCHED_ALGOS:
            raise ValueError(f"backend 'batched' trains {list(BATCHED_ALGOS)} only, got algo {algo!r} (SAC/TD3: "
                             f"backend pybullet or analytic, --n-envs for parallel envs)")
        return copy.deepcopy(dict(PROFILES[profile][f"{algo}-batched"]))
    return copy.deepcopy(dict(PROFILES[profile][algo]))


@dataclasses.dataclass
class TrainConfig:
    """Everything that defines one training run (saved as ``config.yaml`` beside the model).

    :param robot: ``"puma560"`` or ``"prob"``.
    :param base: the base controller's name (``armbench.baselines``) or ``"none"`` (pure RL).
    :param algo: ``"sac"``, ``"td3"`` or ``"ppo"``.
    :param scenario: the training scenario: a scenario name of ``armbench.core.scenarios`` (``"+"`` joins several
        into one) or a mixture ``"a|b|c"`` (each episode draws one part, :func:`draw_scenario`); default
        :data:`DEFAULT_TRAIN_SCENARIO` (``None``; with ``backend="batched"``
        :data:`DEFAULT_BATCHED_TRAIN_SCENARIO`).
    :param timesteps: training budget in agent steps (summed over envs); ``None`` → the profile's.
    :param seed: the run's seed (SB3's, and the root of the training resets' seeds).
    :param n_envs: parallel training envs (``SubprocVecEnv`` when > 1); with ``backend="batched"`` the number of
        arms of the batched env (split evenly among a mixture's parts: a multiple of their number).
    :param profile: ``"quick"`` or ``"full"`` (``hyperparameters.yaml``).
    :param backend: ``"pybullet"``, ``"analytic"`` or ``"batched"`` (:data:`BACKENDS`; batched: PPO, a base with a
        batched form, scenarios the vector env supports; its single env, for selection and evaluation, is the
        analytic URDF plant, the batch's own).
    :param gains: overrides of the base's default gains (``None``: ``baselines/gains.yaml``).
    :param model: the base controller's model, ``"plant"`` (the plant's own nominal model) or ``"paper"`` (the seed
        paper's closed form; :data:`armbench.envs.dynamics.CONTROLLER_MODELS`). A run folder whose config has no
        ``model`` was trained with ``"paper"`` (:meth:`from_dict`).
    :param alpha: residual bound as a fraction of the torque limit (``None``: 0.2 with a base, 1.0 without).
    :param control_dt: the agent's control period, s (a multiple of the 1 ms physics step).
    :param residual: ``"gated"`` (the residual's authority vanishes with the error), ``"torque"`` (plain additive)
        or ``None`` (gated with a base, torque for pure RL); :mod:`armbench.agents.residual`.
    :param gate: the gated residual's full-authority error: ``"auto"`` (each joint's from the base's stiffness) or
        rad.
    :param gate_integral_time: T_i of the gate's integral term, s (0: the gate sees |e| alone).
    :param observation: ``"scaled"`` (fixed scales, no running statistics) or ``"raw"`` (SI units and phase,
        VecNormalize).
    :param reward: ``"log"`` (− log(1 + mean (e/e0)²)), ``"quadratic"`` (the env's − w‖e‖²) or, batched only,
        ``"log-relative"`` (the log reward plus the base's own log cost at that step; the single envs of the run
        use ``"log"``).
    :param error_scale: e0 of the log reward, rad.
    :param overrides: hyperparameters replacing the profile's (same keys as ``hyperparameters.yaml``).
    """

    robot: str = "puma560"
    base: str = "ctc-pd"
    algo: str = "sac"
    scenario: str | None = None
    timesteps: int | None = None
    seed: int = 0
    n_envs: int = 1
    profile: str = "quick"
    backend: str = "pybullet"
    gains: dict[str, Any] | None = None
    model: str = "plant"
    alpha: float | None = None
    control_dt: float = 0.01
    residual: str | None = None
    gate: float | str = DEFAULT_GATE
    gate_integral_time: float = DEFAULT_GATE_INTEGRAL_TIME
    observation: str = "scaled"
    reward: str = "log"
    error_scale: float = DEFAULT_ERROR_SCALE
    overrides: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        from armbench.baselines import CONTROLLERS
        from armbench.envs.dynamics import CONTROLLER_MODELS

        def choice(name: str, value: Any, accepted: tuple[str, ...]) -> None:
            if value not in accepted:
                raise ValueError(f"unknown {name} {value!r}; accepted: {list(accepted)}")

        if self.scenario is None:
            self.scenario = DEFAULT_BATCHED_TRAIN_SCENARIO if self.backend == "batched" else DEFAULT_TRAIN_SCENARIO
        choice("robot", self.robot, list(ROBOTS))
        choice("base", self.base, ("none", *CONTROLLERS))
        choice("algo", self.algo, ALGOS)
        choice("profile", self.profile, tuple(PROFILES))
        choice("backend", self.backend, BACKENDS)
        choice("model", self.model, CONTROLLER_MODELS)
        mixture_parts(self.scenario)
        if self.residual is not None:
            choice("residual", self.residual, RESIDUAL_MODES)
        if self.residual == "gated" and self.base == "none":
            raise ValueError("residual 'gated' needs a base controller; pure RL (base='none') uses 'torque'")
        choice("observation", self.observation, OBSERVATION_MODES)
        choice("reward", self.reward, TRAIN_REWARDS)
        if self.backend == "batched":
            from armbench.agents.vec_residual import BATCHED_BASES

            choice("base of a batched run", self.base, BATCHED_BASES)
            choice("observation of a batched run", self.observation, ("scaled",))
            choice("reward of a batched run", self.reward, ("log", "log-relative"))
            parts = len(mixture_parts(self.scenario))
            if not (is_integer(self.n_envs) and self.n_envs >= parts and self.n_envs % parts == 0):
                raise ValueError(f"n_envs of a batched run is its number of arms, a multiple of the scenario's "
                                 f"{parts} part(s) (e.g. 256), got {self.n_envs!r}")
        elif self.reward == "log-relative":
            raise ValueError(f"reward 'log-relative' needs backend 'batched' (the base's cost per step comes from "
                             f"its probe arms), got backend {self.backend!r}")
        if self.gate != "auto" and not (is_finite_real(self.gate) and self.gate > 0):
            raise ValueError(f"gate must be 'auto' or a finite number > 0 (rad), got {self.gate!r}")
        if not (is_finite_real(self.gate_integral_time) and self.gate_integral_time >= 0):
            raise ValueError(f"gate_integral_time must be a finite number >= 0 (s), got {self.gate_integral_time!r}")
        if not (is_finite_real(self.error_scale) and self.error_scale > 0):
            raise ValueError(f"error_scale must be a finite number > 0 (rad), got {self.error_scale!r}")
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
        table = set(hyperparameters(self.profile, self.algo, self.backend))
        unknown = sorted(set(self.overrides or {}) - table - set(ARMBENCH_KEYS))
        if unknown:
            raise ValueError(f"unknown hyperparameter override(s) {unknown} for {self.algo}; accepted: "
                             f"{sorted(table | set(ARMBENCH_KEYS))}")
        check_hyperparameters(self.hyperparameters)

    @property
    def hyperparameters(self) -> dict[str, Any]:
        """The profile's hyperparameters of ``algo`` with ``overrides`` applied."""
        hp = hyperparameters(self.profile, self.algo, self.backend)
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

    @property
    def residual_mode(self) -> str:
        """``residual`` resolved (:func:`armbench.agents.residual.default_residual`)."""
        return self.residual if self.residual is not None else default_residual(self.base)

    @property
    def wrapper_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`armbench.agents.residual.make_residual_env` this config fixes."""
        return dict(alpha=self.alpha, gains=self.gains, model=self.model, control_dt=self.control_dt,
                    residual=self.residual_mode, gate=self.gate,
                    gate_integral_time=self.gate_integral_time, observation=self.observation, reward=self.reward,
                    error_scale=self.error_scale)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``. A key missing from a config written
        before it existed gets the value those runs used (:data:`LEGACY_DEFAULTS`: the paper model, the plain torque
        residual, the raw observation, the quadratic reward, the old default scenario)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainConfig key(s) {unknown}; accepted: {sorted(names)}")
        return cls(**{**LEGACY_DEFAULTS, **dict(data)})


#: the values of the keys a config written before them lacks (what those runs used)
LEGACY_DEFAULTS: dict[str, Any] = {"model": "paper", "residual": "torque", "observation": "raw",
                                   "reward": "quadratic", "scenario": "uncertainty+payload", "gate": 0.01,
                                   "gate_integral_time": 0.0}


def check_hyperparameters(hp: Mapping[str, Any]) -> None:
    """``ValueError`` (one line) for an armbench key or a discount of ``hp`` out of its range."""
    def number(key: str, low: float, high: float, low_open: bool = False, high_open: bool = False) -> None:
        if key not in hp:
            return
        v = hp[key]
        ok = is_finite_real(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
        if not ok:
            lo, hi = ("(" if low_open else "[") + f"{low:g}", f"{high:g}" + (")" if high_open else "]")
            raise ValueError(f"hyperparameter {key} must be a number in {lo}, {hi}, got {v!r}")

    number("gamma", 0.0, 1.0, low_open=True, high_open=True)
    number("init_output_scale", 0.0, 1.0)
    number("init_log_std", -20.0, 2.0)
    number("action_noise", 0.0, 1.0)
    if hp.get("target_log_std") is not None:
        number("target_log_std", -20.0, 2.0)
    if "warmup" in hp and hp["warmup"] not in WARMUPS:
        raise ValueError(f"hyperparameter warmup must be one of {list(WARMUPS)}, got {hp['warmup']!r}")
    burn = hp.get("critic_burn_in", 0)
    if not (is_integer(burn) and burn >= 0):
        raise ValueError(f"hyperparameter critic_burn_in must be an integer >= 0 (gradient steps), got {burn!r}")
    if "norm_reward" in hp and not isinstance(hp["norm_reward"], bool):
        raise ValueError(f"hyperparameter norm_reward must be true or false, got {hp['norm_reward']!r}")


__all__ = ["ALGOS", "BACKENDS", "BATCHED_ALGOS", "DEFAULT_BATCHED_TRAIN_SCENARIO", "DEFAULT_TRAIN_SCENARIO",
           "HELD_OUT_SCENARIOS", "LEGACY_DEFAULTS", "PROFILES", "TRAIN_REWARDS", "TrainConfig", "check_hyperparameters",
           "draw_scenario", "hyperparameters", "mixture_parts"]
