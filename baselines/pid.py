"""Independent-joint PD and PID control ("pd", "pid"), the industrial reference.

Control law, for every joint i on its own (e = q_d − q, the seeds' sign convention)::

    τ_i = Kp_i e_i + Kv_i ė_i + Ki_i ∫ e_i dt  [+ Ĝ_i(q)]

- Kp: N·m/rad, Kv: N·m·s/rad, Ki: N·m/(rad·s); τ in N·m.
- ``gravity_compensation=True`` adds the nominal model's gravity torque Ĝ(q) (off by default: a plain
  independent-joint loop knows nothing of the arm).
- The integral is updated at every call with the time elapsed since the previous call
  (∫e ← ∫e + e·Δt, Δt = t_k − t_{k−1}; the first call after :meth:`reset` does not integrate).

No seed equation: seed 001 (Section I) names PD/PI/PID as the industrial controllers the model-based ones are
compared with; seed 000 eq 135 is the same PD law (U = Kp e + Kv ė) in its FPGA design.
"""

from __future__ import annotations

import numpy as np
from armbench.baselines.base import Controller, Ref, StepClock, check_model, checked_errors, gain_vector
from armbench.envs.dynamics import RobotModel


class PIDController(Controller):
    """Independent-joint PD (``ki = 0``) or PID control, optionally with the nominal gravity torque.

    τ = Kp e + Kv ė + Ki ∫e dt (+ Ĝ(q)), e = q_d − q (see the module docstring).

    :param model: the controller's nominal model (used for n and, with ``gravity_compensation``, for Ĝ).
    :param kp: proportional gains, N·m/rad (scalar or per joint, ≥ 0).
    :param kv: derivative gains, N·m·s/rad (scalar or per joint, ≥ 0).
    :param ki: integral gains, N·m/(rad·s) (scalar or per joint, ≥ 0; 0: PD).
    :param gravity_compensation: add Ĝ(q) of the nominal model.
    """

    def __init__(
        self,
        model: RobotModel,
        kp: float | np.ndarray,
        kv: float | np.ndarray,
        ki: float | np.ndarray = 0.0,
        gravity_compensation: bool = False,
    ):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.kp = gain_vector("kp", kp, n, "N·m/rad")
        self.kv = gain_vector("kv", kv, n, "N·m·s/rad")
        self.ki = gain_vector("ki", ki, n, "N·m/(rad·s)")
        if not isinstance(gravity_compensation, bool | np.bool_):
            raise ValueError(f"gravity_compensation must be True or False, got {gravity_compensation!r}")
        self.gravity_compensation = bool(gravity_compensation)
        self._integral_on = bool(np.any(self.ki > 0))
        self._clock = StepClock()
        self.integral = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        self._clock.reset()
        self.integral = np.zeros(self.n_dof)

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        _, _, _, e, ed = checked_errors(self, t, q, qd, ref)
        dt = self._clock.step(t)
        tau = self.kp * e + self.kv * ed
        if self._integral_on:
            if dt > 0.0:
                self.integral += e * dt
            tau += self.ki * self.integral
        if self.gravity_compensation:
            tau += self.model.gravity(q)
        return tau
