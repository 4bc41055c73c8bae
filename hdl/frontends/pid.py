"""Front end "pid": independent-joint PID control (:mod:`armbench.baselines.pid`) as a Dag, with its integrators.

The law, per joint (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s, the measured velocity as in the Python controller)::

    ∫e_k = ∫e_(k−1) + e_k·Ts   (k ≥ 1; ∫e_0 = 0: the first sample after reset does not integrate)   (rad·s)
    τ    = clamp(Kp·e + Kv·ė + Ki·∫e [+ Ĝ(q)], ± the torque limit)                                 (N·m)

Ts is the control period (1 ms): the Python controller integrates with the time between its calls, which in the
closed loop is that period. The controller has no integral clamp or anti-windup, and neither has the graph. Each
integral is a ``state`` register loading ``state + select(first, e·Ts, 0)``, where ``first`` is one shared state
that is −1 at the first sample after reset and 0 afterwards (:func:`integrator`). The accumulator gets
``integral_width`` bits (:func:`format_overrides`, default 32). Otherwise its increments, about 10⁻⁴ of its range,
would be rounded away. It is narrowed (``cast``, 18 bits) for the Ki multiplier.

``gravity_compensation=True`` adds Ĝ(q) of the controller's model (``model``: "plant", the URDF model, or "paper",
the seed paper's closed form; all joints, as the smc-full front end lowers it). Inputs ``q_d{i}``, ``qd_d{i}``,
``q{i}``, ``qd{i}``, outputs ``tau{i}``. The gains are exact, on multipliers: the signed-digit (shift-add) form of pd
is not built for pid.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from armbench.hdl.dag import Dag

from . import smc_full
from .gains import joint_gains
from .smc_cf import SAMPLE_TIME

#: bits of each integral accumulator (the state and its next value), the default of :func:`format_overrides`
INTEGRAL_WIDTH = 32


def first_sample_flag(dag: Dag) -> int:
    """A state that is −1 at the first sample after reset and 0 at every later one (for ``select``)."""
    flag = dag.state(init=-1.0)
    dag.set_next(flag, dag.const(0.0))
    return dag.set_label(flag, "first")


def integrator(dag: Dag, e: int, first: int, ts: float, label: str) -> int:
    """The running integral ∫e dt of node ``e`` (rad·s for e in rad): ∫e_k = ∫e_(k−1) + e_k·``ts`` for k ≥ 1, 0 at
    the first sample (``first``: :func:`first_sample_flag`). That is the baselines' update with Δt = ``ts`` (s).
    The register (the integral of the samples before) is a state labelled ``label``; returned is its next value,
    ``label + "_next"``: the integral after this sample's update, what the controllers use at sample k."""
    acc = dag.set_label(dag.state(0.0), label)
    inc = dag.select(first, dag.mul(e, dag.const(ts)), dag.const(0.0))
    updated = dag.set_label(dag.add(acc, inc), f"{label}_next")
    dag.set_next(acc, updated)
    return updated


def pid_gains(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6) -> dict[str, Any]:
    """Kp (N·m/rad), Kv (N·m·s/rad), Ki (N·m/(rad·s)) per joint (``baselines/gains.yaml`` overridden by ``gains``),
    the torque limits, and ``gravity_compensation``."""
    merged, out = joint_gains(robot, "pid", gains, joints, ("kp", "kv", "ki", "gravity_compensation"),
                              ("kp", "kv", "ki"))
    gravity = merged.get("gravity_compensation", False)
    if not isinstance(gravity, bool):
        raise ValueError(f"pid gravity_compensation must be True or False, got {gravity!r}")
    return {**out, "gravity_compensation": gravity}


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              ts: float = SAMPLE_TIME, model: str = "paper", trig: str = "products") -> Dag:
    """The PID law of ``robot`` for joints 1..``joints`` as a :class:`Dag` (module docstring).

    :param ts: the control period, s (the integrators' step).
    :param model: the model of Ĝ(q) with ``gravity_compensation``, "plant" or "paper" (unused without it).
    :param trig: the lowering of Ĝ(q) (:data:`armbench.hdl.frontends.smc_full.TRIG_FORMS`).
    """
    from armbench.core.errors import is_finite_real

    if not (is_finite_real(ts) and ts > 0):
        raise ValueError(f"pid: ts must be the control period in s (a finite number > 0), got {ts!r}")
    g = pid_gains(robot, gains, joints)
    gravity_name = ("_g" + smc_full.model_suffix(model)) if g["gravity_compensation"] else ""
    dag = Dag(f"pid_{robot}_{joints}j" + gravity_name)
    x = {name: [dag.input(f"{name}{i + 1}") for i in range(joints)] for name in ("q_d", "qd_d", "q", "qd")}
    gravity = None
    if g["gravity_compensation"]:
        gravity = smc_full.gravity_torque(dag, robot, trig, x["q"], joints, model)
    first = first_sample_flag(dag) if any(g["ki"] > 0) else None
    for i in range(joints):
        j = i + 1
        kp, kv, ki, lim = (float(g[k][i]) for k in ("kp", "kv", "ki", "limit"))
        e = dag.set_label(dag.sub(x["q_d"][i], x["q"][i]), f"e{j}")
        ed = dag.set_label(dag.sub(x["qd_d"][i], x["qd"][i]), f"ed{j}")
        tau = dag.add(dag.mul(dag.const(kp), dag.set_label(dag.cast(e), f"e{j}_n")),
                      dag.mul(dag.const(kv), dag.set_label(dag.cast(ed), f"ed{j}_n")))
        if ki > 0:
            acc = integrator(dag, e, first, float(ts), f"int{j}")
            tau = dag.add(tau, dag.mul(dag.const(ki), dag.set_label(dag.cast(acc), f"int{j}_n")))
        if gravity is not None:
            tau = dag.add(tau, gravity[i])
        dag.output(f"tau{j}", dag.set_label(dag.clamp(tau, -lim, lim), f"tau_clamp{j}"))
    return dag


def format_overrides(dag: Dag, integral_width: int = INTEGRAL_WIDTH) -> dict[str, int | str]:
    """e and ė exact (as in pd); every integral accumulator ``int{j}`` (state and next value) ``integral_width``
    bits."""
    if not (isinstance(integral_width, int) and integral_width >= 2):
        raise ValueError(f"integral_width must be an int >= 2 (bits), got {integral_width!r}")
    out: dict[str, int | str] = {label: "exact" for label in dag.labels.values() if re.fullmatch(r"ed?\d+", label)}
    out.update({label: integral_width for label in dag.labels.values() if re.fullmatch(r"int\d+", label)})
    return out


__all__ = ["INTEGRAL_WIDTH", "build_dag", "first_sample_flag", "format_overrides", "integrator", "pid_gains"]
