"""Front end "ctc-pid": PID computed torque (:mod:`armbench.baselines.ctc`) on the plant's or the seed paper's
model, as a Dag.

The law (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s; Kp 1/s², Kv 1/s, Ki 1/s³)::

    ∫e_k = ∫e_(k−1) + e_k·Ts   (k ≥ 1; ∫e_0 = 0: the first sample after reset does not integrate)   (rad·s)
    τ    = clamp(M̂(q)(q̈_d + Kv ė + Kp e + Ki ∫e) + Ĉ(q, q̇) q̇ + Ĝ(q), ± the torque limits)         (N·m)

M̂, Ĉ q̇ and Ĝ are lowered as for ctc-pd (:mod:`armbench.hdl.frontends.smc_full`, all joints, ``model`` "plant"
or "paper"); each ∫e is a ``state`` register (:func:`armbench.hdl.frontends.pid.integrator`), Ts the control
period. Inputs ``q_d{i}``, ``qd_d{i}``, ``qdd_d{i}``, ``q{i}``, ``qd{i}``; outputs ``tau{i}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from armbench.hdl.dag import Dag

from . import pid, smc_full
from .smc_cf import SAMPLE_TIME


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              trig: str = "products", model: str = "paper", ts: float = SAMPLE_TIME) -> Dag:
    """The "ctc-pid" law of ``robot`` (module docstring) as a :class:`Dag`.

    :param gains: overrides of the default "ctc-pid" gains (``kp``, ``kv``, ``ki``; gains.yaml).
    :param joints: must be the robot's number of joints (the model couples them all).
    :param ts: the control period, s (the integrators' step).
    :param model: the controller's model, "plant" or "paper" (:mod:`armbench.hdl.frontends.smc_full`).
    """
    return smc_full.computed_torque_dag("ctc-pid", robot, gains, joints, trig, model, ts)


def format_overrides(dag: Dag, integral_width: int = pid.INTEGRAL_WIDTH) -> dict[str, int | str]:
    """Every integral accumulator ``int{j}`` (state and next value) ``integral_width`` bits."""
    return {k: v for k, v in pid.format_overrides(dag, integral_width).items() if k.startswith("int")}


__all__ = ["build_dag", "format_overrides"]
