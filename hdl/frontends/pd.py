"""Front end "pd": independent-joint PD control (:mod:`armbench.baselines.pid`, ``ki = 0``) as a Dag.

The law, per joint (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s, the measured velocity as in the Python controller)::

    τ = clamp(Kp·e + Kv·ė, ± the torque limit)            (N·m)

``gain_digits=D`` (the default of the export) rounds Kp and Kv to at most D signed powers of two and builds the
sum as a shift-add tree without multipliers (:func:`armbench.hdl.frontends.shift_add.shift_add`); None keeps the exact
gains on multipliers. Inputs ``q_d{i}``, ``qd_d{i}``, ``q{i}``, ``qd{i}`` (the names of the other front ends),
outputs ``tau{i}``. Gravity compensation (Ĝ(q)) is not mapped: it is refused with that cause.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.hdl.dag import Dag

from .gains import joint_gains
from .shift_add import is_shift_add, shift_add, shift_add_overrides


def pd_gains(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6) -> dict[str, Any]:
    """Kp (N·m/rad), Kv (N·m·s/rad) per joint (``baselines/gains.yaml`` overridden by ``gains``) and the limits."""
    merged, out = joint_gains(robot, "pd", gains, joints, ("kp", "kv", "ki", "gravity_compensation"), ("kp", "kv"))
    if merged.get("gravity_compensation", False):
        raise ValueError("pd HDL: gravity_compensation=True is not in the shift-add pd form; export it as "
                         "controller 'pid' (its Ĝ(q) lowers the paper model; ki = 0 gives the pd law)")
    if np.any(np.asarray(merged.get("ki", 0.0), dtype=float) != 0):
        raise ValueError("pd HDL: ki ≠ 0 is the PID law; export it as controller 'pid'")
    return out


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              gain_digits: int | None = None) -> Dag:
    """The PD law of ``robot`` for joints 1..``joints`` as a :class:`Dag` (module docstring)."""
    g = pd_gains(robot, gains, joints)
    dag = Dag(f"pd_{robot}_{joints}j" + (f"_d{gain_digits}" if gain_digits is not None else ""))
    for i in range(joints):
        j = i + 1
        kp, kv, lim = (float(g[k][i]) for k in ("kp", "kv", "limit"))
        q_d, qd_d, q, qd = (dag.input(f"{name}{j}") for name in ("q_d", "qd_d", "q", "qd"))
        e = dag.set_label(dag.sub(q_d, q), f"e{j}")
        ed = dag.set_label(dag.sub(qd_d, qd), f"ed{j}")
        if gain_digits is None:
            tau = dag.add(dag.mul(dag.const(kp), dag.set_label(dag.cast(e), f"e{j}_n")),
                          dag.mul(dag.const(kv), dag.set_label(dag.cast(ed), f"ed{j}_n")))
        else:
            tau = shift_add(dag, [(kp, e, 1), (kv, ed, 1)], gain_digits, f"pd{j}")
        dag.output(f"tau{j}", dag.set_label(dag.clamp(tau, -lim, lim), f"tau_clamp{j}"))
    return dag


def format_overrides(dag: Dag, output_width: int = 18, guard_bits: int = 3) -> dict[str, int | str]:
    """e and ė exact; in the shift-add form, the tree as :func:`~armbench.hdl.frontends.shift_add.shift_add_overrides`
    sets it (exact, fraction bits limited to the output's plus ``guard_bits``)."""
    if not is_shift_add(dag):
        return {label: "exact" for label in dag.labels.values() if re.fullmatch(r"ed?\d+", label)}
    return shift_add_overrides(dag, r"ed?\d+", r"pd(\d+)(?:_[ta]\d+)?", output_width, guard_bits)


__all__ = ["build_dag", "format_overrides", "pd_gains"]
