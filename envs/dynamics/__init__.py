"""Robot dynamics models: the :class:`RobotModel` interface, :func:`load_model` and :func:`controller_model`.

Which model a model-based controller is handed (:data:`CONTROLLER_MODELS`, chosen explicitly everywhere a
controller is built: the env's :meth:`~armbench.envs.tracking_env.TrackingEnv.controller_model`, the study's
``NAME@paper`` labels, the residual agents' ``model``, the tuner's settings, the reproductions):

- ``"plant"`` (the default): the nominal rigid-body model of the plant the controller runs on — the URDF model
  (with rotor inertia) on the PyBullet backend, the analytic plant's own model on the analytic backend. What an
  engineer with an identified arm would use. The plant's disturbances (parameter uncertainty, payload) are not in
  it: the controller keeps the nominal model.
- ``"paper"``: the seed paper's closed-form model, a deliberate model-mismatch case on the PyBullet plant. On the
  PUMA 560 the two differ by at most 0.14 %; on the P-Rob by 13–58 % (the paper's model is no rigid chain:
  docs/prob_model.md), which dominates every P-Rob result that uses it.
"""

from __future__ import annotations

from armbench.core.robots import check_robot
from armbench.envs.dynamics.base import JointLimits, Parameter, ParameterSet, RobotModel

SOURCES = ("seed", "urdf")
#: the models a controller can be handed (module docstring)
CONTROLLER_MODELS = ("plant", "paper")


def load_model(robot: str, source: str = "seed", params: ParameterSet | None = None) -> RobotModel:
    """Build a :class:`RobotModel`.

    :param robot: ``"puma560"`` or ``"prob"``.
    :param source: ``"seed"``: the closed-form model of the seed papers (corrected; see the robot's module);
        ``"urdf"``: the exact rigid-body model of the robot's URDF plus the rotor inertia the PyBullet plant
        applies, as generated code (:class:`~armbench.envs.dynamics.urdf_generated.GeneratedUrdfModel`; equal to
        PyBullet's own computation, :class:`~armbench.envs.dynamics.urdf_model.UrdfRobotModel`, to ~1e-15).
    :param params: a perturbed :class:`ParameterSet` (default: the nominal one of that robot and source).
    """
    check_robot(robot)
    if source not in SOURCES:
        raise ValueError(f"unknown model source {source!r}; accepted: {list(SOURCES)}")
    if source == "urdf":
        from armbench.envs.dynamics.urdf_generated import load_generated_urdf_model

        return load_generated_urdf_model(robot, params=params)
    if robot == "puma560":
        from armbench.envs.dynamics import _generated_puma560 as gen
        from armbench.envs.dynamics import puma560_seed as mod
    else:
        from armbench.envs.dynamics import _generated_prob as gen
        from armbench.envs.dynamics import prob_seed as mod
    from armbench.envs.dynamics.seed_model import SymbolicRobotModel

    return SymbolicRobotModel(robot, gen, params or mod.default_parameters(), mod.default_limits())


def check_controller_model(model: str) -> str:
    """``model`` if it is one of :data:`CONTROLLER_MODELS` (``ValueError`` listing them otherwise)."""
    if not isinstance(model, str) or model not in CONTROLLER_MODELS:
        raise ValueError(f"unknown controller model {model!r}; accepted: {list(CONTROLLER_MODELS)} (plant: the "
                         "plant's own nominal model; paper: the seed paper's closed form)")
    return model


def controller_model(robot: str, model: str = "plant", backend: str = "pybullet",
                     plant_source: str = "seed") -> RobotModel:
    """The nominal model a controller of ``robot`` is handed (module docstring): ``model="plant"`` the model of
    the plant it runs on (``backend`` ``"pybullet"``: the URDF model; ``"analytic"``: the analytic plant's model,
    source ``plant_source``), ``model="paper"`` the seed paper's closed form."""
    check_controller_model(model)
    if model == "paper":
        return load_model(robot, "seed")
    if backend not in ("pybullet", "analytic"):
        raise ValueError(f"unknown backend {backend!r}; accepted: ['pybullet', 'analytic']")
    return load_model(robot, "urdf" if backend == "pybullet" else plant_source)


__all__ = ["CONTROLLER_MODELS", "JointLimits", "Parameter", "ParameterSet", "RobotModel", "SOURCES",
           "check_controller_model", "controller_model", "load_model"]
