"""The named disturbance scenarios of the study, of agent training and of the study's tuning, in one place.

A scenario is a set of disturbances put on a robot's standard task (:mod:`armbench.core.robots`: PUMA 560 a 2 s
quintic move from q = 0 to (0.5, −0.5, 0.5, 0.3, 0.3, 0.3) rad then holding; P-Rob the P-Rob paper's
θd = sin(πt) from 0.5 rad), over :data:`EPISODE_SECONDS` at a :data:`PHYSICS_DT` physics step. Every random draw
of a scenario (noise samples, plant constants, payload mass) comes from the env's ``reset(seed=...)`` generator,
so one scenario and one seed fix one episode.

- ``nominal``: no disturbance.
- ``constant``: a constant joint torque on every joint: P-Rob 3 N·m (the P-Rob paper's d1), PUMA 3% of each
  torque limit.
- ``time-varying``: the P-Rob paper's d2(t) = 3 + sin t/(1 + t) N·m on every joint (both robots).
- ``noise40``: band-limited white noise, σ = 0.4 × the per-joint RMS torque of the reference's inverse dynamics
  (the torque a perfect tracker needs: this scenario's reading of the computed-torque papers' "40 %", see
  :data:`NOISE_LEVEL`), held 0.1 s, on joints 1–3.
- ``uncertainty``: PUMA: the plant's model constants drawn within their published ± tolerances; P-Rob (its paper
  publishes none): each link's mass (and with it its inertia) scaled by a factor drawn in [0.8, 1.2]. The
  controllers keep the nominal model.
- ``payload``: the rated payload at the flange: PUMA 2.5 kg, P-Rob 3 kg.
- ``sensor-noise``: white noise on the measured q (σ 1 mrad) and q̇ (σ 0.01 rad/s).
- ``realistic``: uncertainty + a payload drawn in [0, rated] + joint friction (viscous 0.5% of each torque
  limit per rad/s, Coulomb 1% of it) + sensor noise.

Names join with "+": ``"uncertainty+payload"`` is the union of both disturbance lists.

A scenario's disturbances depend on two facts of the robot that its model gives (:class:`RobotFacts`: the torque
limits and the reference torque RMS); :func:`armbench.envs.scenarios.scenario_disturbances` computes them and
builds the specs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from armbench.core.robots import ROBOTS

#: episode length of every scenario, s (PUMA: 2 s move + 1 s hold; P-Rob: 1.5 periods of sin(πt))
EPISODE_SECONDS = 3.0
#: physics step of every scenario, s
PHYSICS_DT = 1e-3
#: the computed-torque and fuzzy-hybrid papers' noise: "band limited white noise with a predefined 40% of relative
#: to the input signal amplitude", sample time 0.1 s. armbench reads the 40 % as σ = NOISE_LEVEL × a per-joint
#: torque amplitude, and uses three amplitudes, each named where it is used:
#: the torque limit (the ``band-limited-noise`` disturbance's default; the tuner's PUMA noise task),
#: the reference torque RMS (the ``noise40`` scenario: the torque a perfect tracker needs, whatever the controller),
#: the controller's own torque RMS on the noise-free run (the reproductions: the papers' "input signal").
NOISE_LEVEL = 0.4
NOISE_SAMPLE_TIME = 0.1
#: rated payload per robot, kg (the registry's)
RATED_PAYLOAD = {name: spec.rated_payload for name, spec in ROBOTS.items()}


@dataclasses.dataclass(frozen=True)
class RobotFacts:
    """What a scenario's disturbances are scaled by.

    :param robot: the robot's name.
    :param torque_limit: each joint's torque limit, N·m (n,).
    :param reference_torque_rms: per-joint RMS of the standard task's inverse-dynamics torque, N·m (n,).
    """

    robot: str
    torque_limit: np.ndarray
    reference_torque_rms: np.ndarray


@dataclasses.dataclass(frozen=True)
class DisturbanceScenario:
    """A named disturbance set; ``disturbances(facts)`` returns the env's disturbance specs (plain dicts)."""

    name: str
    description: str
    disturbances: Callable[[RobotFacts], list[dict[str, Any]]]


def _constant(f: RobotFacts) -> list[dict[str, Any]]:
    value = 3.0 if f.robot == "prob" else (0.03 * f.torque_limit).round(3).tolist()
    return [{"name": "constant", "value": value}]


def _noise40(f: RobotFacts) -> list[dict[str, Any]]:
    joints = [0, 1, 2]
    return [{"name": "band-limited-noise", "level": NOISE_LEVEL,
             "amplitude": f.reference_torque_rms[joints].round(4).tolist(), "sample_time": NOISE_SAMPLE_TIME,
             "joints": joints}]


def _uncertainty(f: RobotFacts) -> list[dict[str, Any]]:
    if f.robot == "prob":  # the P-Rob paper publishes no tolerances
        return [{"name": "parameter-uncertainty", "mass_scale": {"uniform": [0.8, 1.2]}}]
    return [{"name": "parameter-uncertainty", "tolerance_fraction": 1.0}]


def _realistic(f: RobotFacts) -> list[dict[str, Any]]:
    limit = f.torque_limit
    return [*_uncertainty(f),
            {"name": "payload", "mass": {"uniform": [0.0, RATED_PAYLOAD[f.robot]]}},
            {"name": "friction", "viscous": (0.005 * limit).round(4).tolist(),
             "coulomb": (0.01 * limit).round(4).tolist()},
            {"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2}]


#: every scenario, by name
SCENARIOS: dict[str, DisturbanceScenario] = {s.name: s for s in (
    DisturbanceScenario("nominal", "no disturbance", lambda f: []),
    DisturbanceScenario("constant", "constant joint torque (P-Rob 3 N·m; PUMA 3% of the limits)", _constant),
    DisturbanceScenario("time-varying", "the P-Rob paper's d2 = 3 + sin t/(1+t) N·m on every joint",
                        lambda f: [{"name": "seed002-d2"}]),
    DisturbanceScenario("noise40", "band-limited noise, σ = 40% of the reference torque RMS, joints 1-3", _noise40),
    DisturbanceScenario("uncertainty", "plant constants within tolerance (P-Rob: masses, inertias ±20%)",
                        _uncertainty),
    DisturbanceScenario("payload", "rated payload (PUMA 2.5 kg, P-Rob 3 kg)",
                        lambda f: [{"name": "payload", "mass": RATED_PAYLOAD[f.robot]}]),
    DisturbanceScenario("sensor-noise", "noise on measured q (1 mrad) and q̇ (0.01 rad/s)",
                        lambda f: [{"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2}]),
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


__all__ = ["EPISODE_SECONDS", "NOISE_LEVEL", "NOISE_SAMPLE_TIME", "PHYSICS_DT", "RATED_PAYLOAD", "SCENARIOS",
           "DisturbanceScenario", "RobotFacts", "scenario_names"]
