"""Front end "smc": seed 000's sliding-mode controller (:mod:`armbench.baselines.smc`, ``SlidingModeController``,
Kb = 0) on the plant's or the seed paper's model, as a Dag.

The law (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s, λ in 1/s, K in N·m, φ in rad/s)::

    S   = λ e + ė                       (surface "pd", the default; "pi", "pid" add (λ/2)² ∫e, a state register)
    τ   = clamp(M̂(q)(q̈_d + λ ė) + Ĉ(q, q̇) q̇ + Ĝ(q) + K·sw(S), ± the torque limits)              (N·m)
    sw  = sign(S)  (``switching="sign"``, the default: −1, 0, +1)  or  sat(S/φ)  (``"sat"``, boundary layer φ)

Built by :func:`armbench.hdl.frontends.smc_full.sliding_mode_dag` (all joints, ``model`` "plant" or "paper"). In
hardware sign(S) is a zero test and S's sign bit, and K·sign(S) a product by a 2-bit signal. Inputs ``q_d{i}``,
``qd_d{i}``, ``qdd_d{i}``, ``q{i}``, ``qd{i}``; outputs ``tau{i}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from armbench.hdl.dag import Dag

from . import ctc_pid, smc_full
from .smc_cf import SAMPLE_TIME


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              surface: str | None = None, switching: str | None = None, trig: str = "products",
              model: str = "paper", ts: float = SAMPLE_TIME) -> Dag:
    """The "smc" law of ``robot`` (module docstring) as a :class:`Dag`.

    :param gains: overrides of the default "smc" gains (``lam``, ``k``, ``phi``, ``surface``, ``switching``).
    :param surface, switching: None = from ``gains`` / gains.yaml ("pd", "sign"); given, they win.
    :param joints: must be the robot's number of joints (the model couples them all).
    :param ts: the control period, s (the integral's step, "pi"/"pid" surfaces only).
    :param model: the controller's model, "plant" or "paper" (:mod:`armbench.hdl.frontends.smc_full`).
    """
    return smc_full.sliding_mode_dag("smc", robot, gains, joints, surface, switching, trig, model, ts)


format_overrides = ctc_pid.format_overrides  # the integrals of the "pi"/"pid" surfaces, as ctc-pid's

__all__ = ["build_dag", "format_overrides"]
