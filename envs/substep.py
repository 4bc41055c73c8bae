"""What takes part in every physics step of :class:`~armbench.envs.tracking_env.TrackingEnv`, besides the plant.

``TrackingEnv.step`` holds the action's torque over a control period of ``decimation`` physics steps. Two kinds
of component can join each physics step; both are explicit parts of the env, given to the constructor or set on
it (``env.unwrapped``) between episodes:

- one **sub-step controller** (:class:`SubStepController`; ``TrackingEnv(substep_controller=...)`` or
  :meth:`TrackingEnv.set_substep_controller`): ``reset()`` at every env reset, then at every physics step
  ``torque(t, q, qd, ref)`` from the *measured* state (sensor disturbances applied) and the reference at the
  step's start; its torque (N·m, all joints, shape ``(n,)``: another shape raises ``ValueError``) is added to the
  action's. A baseline controller runs this way (:class:`armbench.baselines.ControllerDrive`), and so does the base
  of a residual agent, under the agent's held action (:class:`armbench.agents.ResidualWrapper`). A sub-step
  controller may name the robot it was built for (a ``robot`` attribute, e.g. ``"puma560"``) and its number of
  joints (``n_dof``): the env refuses one that names another robot. If it raises, the step stops midway and the env
  refuses to step again until reset (:class:`armbench.envs.tracking_env.ResetNeeded`).
- any number of **physics observers** (:class:`PhysicsObserver`; :meth:`TrackingEnv.add_physics_observer`,
  :meth:`~TrackingEnv.remove_physics_observer`): ``observe(t, q, qd, tau_commanded, tau_applied)`` before every
  physics step with the *true* state at its start and the torques held over it (commanded: action + sub-step
  controller; applied: after every disturbance). The episode recorder (:func:`armbench.core.episodes.record_episode`)
  is one.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

#: a reference sample (q_d, qd_d, qdd_d): rad, rad/s, rad/s²
Ref = tuple[np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class SubStepController(Protocol):
    """Runs at every physics step; its torque is added to the action's."""

    def reset(self) -> None:
        """Clear internal state: called by the env at every reset, before the episode's first step."""

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        """Joint torques (N·m, all n joints) for the physics step starting at ``t`` (s), from the measured
        ``q`` (rad), ``qd`` (rad/s) and the reference there."""


@runtime_checkable
class PhysicsObserver(Protocol):
    """Sees every physics step."""

    def observe(self, t: float, q: np.ndarray, qd: np.ndarray, tau_commanded: np.ndarray,
                tau_applied: np.ndarray) -> None:
        """Called before the physics step starting at ``t`` (s) with the true state (rad, rad/s) and the torques
        (N·m) held over it."""


def check_substep_controller(obj: object) -> SubStepController | None:
    """``obj`` if it is ``None`` or implements :class:`SubStepController`, else ``ValueError``."""
    if obj is not None and not (callable(getattr(obj, "torque", None)) and callable(getattr(obj, "reset", None))):
        raise ValueError(f"TrackingEnv: substep_controller must implement reset() and torque(t, q, qd, ref) "
                         f"(armbench.envs.substep.SubStepController), got {type(obj).__name__}")
    return obj  # type: ignore[return-value]


def check_physics_observer(obj: object) -> PhysicsObserver:
    """``obj`` if it implements :class:`PhysicsObserver`, else ``ValueError``."""
    if not callable(getattr(obj, "observe", None)):
        raise ValueError(f"TrackingEnv: a physics observer must implement observe(t, q, qd, tau_commanded, "
                         f"tau_applied) (armbench.envs.substep.PhysicsObserver), got {type(obj).__name__}")
    return obj  # type: ignore[return-value]


__all__ = ["PhysicsObserver", "Ref", "SubStepController", "check_physics_observer", "check_substep_controller"]
