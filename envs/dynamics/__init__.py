"""Robot dynamics models: the :class:`RobotModel` interface and :func:`load_model`."""

from __future__ import annotations

from armbench.core.robots import check_robot
from armbench.envs.dynamics.base import JointLimits, Parameter, ParameterSet, RobotModel

SOURCES = ("seed", "urdf")


def load_model(robot: str, source: str = "seed", params: ParameterSet | None = None) -> RobotModel:
    """Build a :class:`RobotModel`.

    :param robot: ``"puma560"`` or ``"prob"``.
    :param source: ``"seed"``: the closed-form model of the seed papers (corrected; see the robot's module);
        ``"urdf"``: the exact rigid-body model of the robot's URDF (through a private PyBullet instance) plus the
        rotor inertia the PyBullet plant applies.
    :param params: a perturbed :class:`ParameterSet` (default: the nominal one of that robot and source).
    """
    check_robot(robot)
    if source not in SOURCES:
        raise ValueError(f"unknown model source {source!r}; accepted: {list(SOURCES)}")
    if source == "urdf":
        from armbench.envs.dynamics.urdf_model import load_urdf_model

        return load_urdf_model(robot, params=params)
    if robot == "puma560":
        from armbench.envs.dynamics import _generated_puma560 as gen
        from armbench.envs.dynamics import puma560_seed as mod
    else:
        from armbench.envs.dynamics import _generated_prob as gen
        from armbench.envs.dynamics import prob_seed as mod
    from armbench.envs.dynamics.seed_model import SymbolicRobotModel

    return SymbolicRobotModel(robot, gen, params or mod.default_parameters(), mod.default_limits())


__all__ = ["JointLimits", "Parameter", "ParameterSet", "RobotModel", "SOURCES", "load_model"]
