"""The named disturbance scenarios of the study and of agent training, in one place.

A scenario is a set of disturbances put on a robot's standard tracking task (the env's default reference:
PUMA 560 a 2 s quintic move from q = 0 to (0.5, −0.5, 0.5, 0.3, 0.3, 0.3) rad then holding; P-Rob seed 002's
θd = sin(πt) from 0.5 rad), over :data:`EPISODE_SECONDS` at a 1 ms physics step. Every random draw of a
scenario (noise samples, plant constants, payload mass) comes from the env's ``reset(seed=...)`` generator, so
one scenario and one seed fix one episode.

- ``nominal``: no disturbance.
- ``constant``: a constant joint torque on every joint: P-Rob 3 N·m (seed 002's d1), PUMA 3% of each torque
  limit.
- ``time-varying``: seed 002's d2(t) = 3 + sin t/(1 + t) N·m on every joint (both robots).
- ``noise40``: band-limited white noise (seeds 001/003's "40 %"): σ = 0.4 × the per-joint RMS torque of the
  reference's inverse dynamics (the "input signal" of a perfect tracker), held 0.1 s, on joints 1–3.
- ``uncertainty``: PUMA: the plant's model constants drawn within their published ± tolerances; P-Rob (seed 002
  publishes none): each link's mass (and with it its inertia) scaled by a factor drawn in [0.8, 1.2]. The
  controllers keep the nominal model.
- ``payload``: the rated payload at the flange: PUMA 2.5 kg, P-Rob 3 kg (seed 002).
- ``sensor-noise``: white noise on the measured q (σ 1 mrad) and q̇ (σ 0.01 rad/s).
- ``realistic``: uncertainty + a payload drawn in [0, rated] + joint friction (viscous 0.5% of each torque
  limit per rad/s, Coulomb 1% of it) + sensor noise.

Names join with "+": ``"uncertainty+payload"`` is the union of both disturbance lists (issue 5's benchmark).

``scenario_env_kwargs(robot, name)`` gives the keyword arguments of
:class:`~armbench.envs.tracking_env.TrackingEnv`; ``make_scenario_env`` builds the env through ``gym.make``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numpy as np

#: episode length of every scenario, s (PUMA: 2 s move + 1 s hold; P-Rob: 1.5 periods of sin(πt))
EPISODE_SECONDS = 3.0
PHYSICS_DT = 1e-3
#: rated payload, kg (PUMA 560: 2.5 kg, Unimation's rating; P-Rob: 3 kg, seed 002 Section V)
RATED_PAYLOAD = {"puma560": 2.5, "prob": 3.0}
ENV_IDS = {"puma560": "armbench/Puma560-v0", "prob": "armbench/PRob-v0"}


@dataclasses.dataclass(frozen=True)
class DisturbanceScenario:
    """A named disturbance set; ``disturbances(robot)`` returns the env's disturbance specs (plain dicts)."""

    name: str
    description: str
    disturbances: Callable[[str], list[dict[str, Any]]]


def _limits(robot: str) -> np.ndarray:
    from armbench.envs.dynamics import load_model

    return np.asarray(load_model(robot).limits.torque, dtype=np.float64)


@functools.lru_cache(maxsize=4)
def reference_torque_rms(robot: str) -> np.ndarray:
    """Per-joint RMS (N·m) of τ_ref(t) = M̂(q_d) q̈_d + Ĉ(q_d, q̇_d) q̇_d + Ĝ(q_d) over the episode (nominal seed model).

    The torque a perfect tracker needs on the robot's default task: the "input signal" the seeds' 40% noise is
    relative to, computed without any controller so it does not depend on one.
    """
    from armbench.envs.tracking_env import TrackingEnv

    env = TrackingEnv(robot=robot, backend="analytic", episode_seconds=EPISODE_SECONDS)
    model = env.nominal
    t = np.arange(int(round(EPISODE_SECONDS / PHYSICS_DT))) * PHYSICS_DT
    refs = [env.reference(float(tk)) for tk in t]
    q, qd, qdd = (np.array([r[i] for r in refs]) for i in range(3))
    tau = np.einsum("bij,bj->bi", model.mass_matrix(q), qdd) + np.einsum("bij,bj->bi", model.coriolis(q, qd), qd)
    tau = tau + model.gravity(q)
    env.close()
    return np.sqrt(np.mean(tau**2, axis=0))


def _constant(robot: str) -> list[dict[str, Any]]:
    value = 3.0 if robot == "prob" else (0.03 * _limits(robot)).round(3).tolist()
    return [{"name": "constant", "value": value}]


def _noise40(robot: str) -> list[dict[str, Any]]:
    joints = [0, 1, 2]
    return [{"name": "band-limited-noise", "level": 0.4,
             "amplitude": reference_torque_rms(robot)[joints].round(4).tolist(), "sample_time": 0.1,
             "joints": joints}]


def _uncertainty(robot: str) -> list[dict[str, Any]]:
    if robot == "prob":  # seed 002 publishes no tolerances
        return [{"name": "parameter-uncertainty", "mass_scale": {"uniform": [0.8, 1.2]}}]
    return [{"name": "parameter-uncertainty", "tolerance_fraction": 1.0}]


def _realistic(robot: str) -> list[dict[str, Any]]:
    limit = _limits(robot)
    return [*_uncertainty(robot),
            {"name": "payload", "mass": {"uniform": [0.0, RATED_PAYLOAD[robot]]}},
            {"name": "friction", "viscous": (0.005 * limit).round(4).tolist(),
             "coulomb": (0.01 * limit).round(4).tolist()},
            {"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2}]


SCENARIOS: dict[str, DisturbanceScenario] = {s.name: s for s in (
    DisturbanceScenario("nominal", "no disturbance", lambda robot: []),
    DisturbanceScenario("constant", "constant joint torque (P-Rob 3 N·m; PUMA 3% of the limits)", _constant),
    DisturbanceScenario("time-varying", "seed 002's d2 = 3 + sin t/(1+t) N·m on every joint",
                        lambda robot: [{"name": "seed002-d2"}]),
    DisturbanceScenario("noise40", "band-limited noise, σ = 40% of the reference torque RMS, joints 1-3", _noise40),
    DisturbanceScenario("uncertainty", "plant constants within tolerance (P-Rob: masses, inertias ±20%)",
                        _uncertainty),
    DisturbanceScenario("payload", "rated payload (PUMA 2.5 kg, P-Rob 3 kg)",
                        lambda robot: [{"name": "payload", "mass": RATED_PAYLOAD[robot]}]),
    DisturbanceScenario("sensor-noise", "noise on measured q (1 mrad) and q̇ (0.01 rad/s)",
                        lambda robot: [{"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2}]),
    DisturbanceScenario("realistic", "uncertainty + payload in [0, rated] + friction + sensor noise", _realistic),
)}


def scenario_names(name: str) -> list[str]:
    """The parts of a (possibly "+"-joined) scenario name; raises ``ValueError`` naming an unknown part."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"scenario must be a non-empty name, got {name!r}; accepted: {list(SCENARIOS)}")
    parts = name.split("+")
    unknown = [p for p in parts if p not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown scenario {unknown[0]!r} in {name!r}; accepted: {list(SCENARIOS)} "
                         "(join several with '+')")
    return parts


def scenario_disturbances(robot: str, name: str) -> list[dict[str, Any]]:
    """The disturbance specs of scenario ``name`` on ``robot`` (a list of plain dicts for ``disturbance=``)."""
    if robot not in ENV_IDS:
        raise ValueError(f"unknown robot {robot!r}; accepted: {list(ENV_IDS)}")
    specs: list[dict[str, Any]] = []
    for part in scenario_names(name):
        specs.extend(SCENARIOS[part].disturbances(robot))
    return specs


def scenario_env_kwargs(robot: str, name: str, **overrides: Any) -> dict[str, Any]:
    """Keyword arguments of ``TrackingEnv`` for ``robot`` under scenario ``name``; ``overrides`` win."""
    kwargs: dict[str, Any] = dict(robot=robot, episode_seconds=EPISODE_SECONDS, physics_dt=PHYSICS_DT,
                                  disturbance=scenario_disturbances(robot, name))
    kwargs.update(overrides)
    return kwargs


def make_scenario_env(robot: str, name: str, **overrides: Any) -> Any:
    """``gym.make`` of ``robot``'s env under scenario ``name`` (``overrides``: backend, control_dt, ...)."""
    import gymnasium as gym

    import armbench  # noqa: F401  (registers the env ids)

    kwargs = scenario_env_kwargs(robot, name, **overrides)
    kwargs.pop("robot")
    return gym.make(ENV_IDS[robot], disable_env_checker=True, **kwargs)


__all__ = ["ENV_IDS", "EPISODE_SECONDS", "PHYSICS_DT", "RATED_PAYLOAD", "SCENARIOS", "DisturbanceScenario",
           "make_scenario_env", "reference_torque_rms", "scenario_disturbances", "scenario_env_kwargs",
           "scenario_names"]
