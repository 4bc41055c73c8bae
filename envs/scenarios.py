"""The named scenarios (:mod:`armbench.core.scenarios`) as env settings: disturbance specs, ``TrackingEnv``
keyword arguments, ready envs.

``scenario_disturbances(robot, name)`` gives the disturbance specs of a scenario on a robot (scaled by the
robot's torque limits and reference torque RMS, :func:`robot_facts`); ``scenario_env_kwargs(robot, name)`` the
keyword arguments of :class:`~armbench.envs.tracking_env.TrackingEnv`; ``make_scenario_env`` builds the env
through ``gym.make``.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from armbench.core.robots import ROBOTS, check_robot
from armbench.core.scenarios import EPISODE_SECONDS, PHYSICS_DT, SCENARIOS, RobotFacts, scenario_names


@functools.lru_cache(maxsize=4)
def reference_torque_rms(robot: str) -> np.ndarray:
    """Per-joint RMS (N·m) of τ_ref(t) = M̂(q_d) q̈_d + Ĉ(q_d, q̇_d) q̇_d + Ĝ(q_d) over the episode (nominal paper
    model).

    The torque a perfect tracker needs on the robot's standard task: what the ``noise40`` scenario's 40 % is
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


@functools.lru_cache(maxsize=4)
def robot_facts(robot: str) -> RobotFacts:
    """The torque limits and the reference torque RMS of ``robot`` (what scenarios are scaled by)."""
    from armbench.envs.dynamics import load_model

    return RobotFacts(robot, np.asarray(load_model(robot).limits.torque, dtype=np.float64),
                      reference_torque_rms(robot))


def scenario_disturbances(robot: str, name: str) -> list[dict[str, Any]]:
    """The disturbance specs of scenario ``name`` on ``robot`` (a list of plain dicts for ``disturbance=``)."""
    check_robot(robot)
    parts = scenario_names(name)
    facts = robot_facts(robot)
    specs: list[dict[str, Any]] = []
    for part in parts:
        specs.extend(SCENARIOS[part].disturbances(facts))
    return specs


def scenario_env_kwargs(robot: str, name: str, **overrides: Any) -> dict[str, Any]:
    """Keyword arguments of ``TrackingEnv`` for ``robot`` under scenario ``name``; ``overrides`` win (each must be
    an option of ``TrackingEnv``, else ``ValueError`` listing them; their values are checked by the env)."""
    import inspect

    from armbench.envs.tracking_env import TrackingEnv

    options = [p for p in inspect.signature(TrackingEnv.__init__).parameters if p not in ("self", "robot")]
    unknown = sorted(set(overrides) - set(options))
    if unknown:
        raise ValueError(f"scenario {name!r}: unknown TrackingEnv option(s) {unknown}; accepted: {options}")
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
    return gym.make(ROBOTS[robot].env_id, disable_env_checker=True, **kwargs)


__all__ = ["make_scenario_env", "reference_torque_rms", "robot_facts", "scenario_disturbances", "scenario_env_kwargs"]
