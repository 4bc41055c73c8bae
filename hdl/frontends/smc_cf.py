"""Front end "smc-cf": seed 000's FPGA part of the chattering-free SMC (the model-free law) for n joints, as a Dag.

The law (seed 000 eqs 123–136 without τ_eq; e = q_d − q in rad, ė by the numerical derivative of the FPGA)::

    ė_k = (e_k − e_{k−1}) / Ts                     (e_{−1} = 0: the register is reset to 0)
    S   = λ e + ė                                  (rad/s)
    τ   = Ka · sat(S/φ) + Kb · S,   clamped at ± the torque limit      (N·m)

Built with the constants folded so that the pipeline has one multiply level (Δe = e_k − e_{k−1})::

    τ = clamp( Kb·λ · e + (Kb/Ts) · Δe  +  clamp( (Ka·λ/φ) · e + (Ka/(φ·Ts)) · Δe, −Ka, Ka ),  ±τ_max )

which equals the law exactly in real arithmetic (Ka·sat(S/φ) = clamp(Ka·S/φ, −Ka, Ka) for Ka ≥ 0).

``gain_digits=D`` builds the fast form instead: each folded gain is rounded to at most D signed powers of two
(:func:`signed_digits`; the realised gains and their relative errors are in :func:`folded_gains`), and each
product by a gain becomes shifts and adds, so that the two sums are balanced adder trees of shifted e and Δe with
no multiplier. Every node up to the clamps is exact (:func:`format_overrides`): the law's own clamps are the only
narrowing, so nothing rounds or saturates before them. The float graph uses the rounded gains, so it is the law
with those gains exactly.
Inputs ``q_d{i}``, ``q{i}`` (rad), outputs ``tau{i}`` (N·m), i = 1..n (the naming of the other front ends).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.hdl.dag import Dag

from .gains import joint_gains
from .shift_add import is_shift_add, shift_add, shift_add_overrides, signed_digits

_ERRORS = r"d?e\d+"  # the labels of e and Δe
_SUMS = "tau_sum|kb_s|ka_s_phi"  # the sums' labels (with a joint number, and _t/_a for their terms and adds)
SAMPLE_TIME = 1e-3  # s: the control period (seed 000's Sample_clk; armbench's physics step)


def smc_cf_gains(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6) -> dict[str, Any]:
    """The law's gains per joint (defaults of ``baselines/gains.yaml`` overridden by ``gains``) and torque limits."""
    merged, out = joint_gains(robot, "smc-cf", gains, joints, ("lam", "ka", "kb", "phi", "surface", "switching"),
                              ("lam", "ka", "kb", "phi"), positive=("lam", "phi"))
    if merged.get("surface", "pd") != "pd":
        raise ValueError(f"smc-cf HDL: surface {merged['surface']!r} is not mapped; seed 000's FPGA law uses 'pd' "
                         "(S = λe + ė)")
    if merged.get("switching", "sat") != "sat":
        raise ValueError(f"smc-cf HDL: switching {merged['switching']!r} is not mapped; seed 000's FPGA 'sgn' is "
                         "sat(S/φ) (switching='sat')")
    return out


def folded_gains(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
                 ts: float = SAMPLE_TIME, gain_digits: int | None = None) -> list[dict[str, float]]:
    """Per joint, the four folded gains (Kb·λ, Kb/Ts, Ka·λ/φ, Ka/(φ·Ts)) as built, with their relative error
    against the exact ones when ``gain_digits`` rounds them to signed digits (0 otherwise)."""
    if not (ts > 0 and np.isfinite(ts)):
        raise ValueError(f"ts must be a positive sample time in s, got {ts!r}")
    g = smc_cf_gains(robot, gains, joints)
    out = []
    for i in range(joints):
        lam, ka, kb, phi = (float(g[k][i]) for k in ("lam", "ka", "kb", "phi"))
        row: dict[str, float] = {}
        for name, exact in (("kb_lam", kb * lam), ("kb_ts", kb / ts), ("ka_lam_phi", ka * lam / phi),
                            ("ka_phi_ts", ka / (phi * ts))):
            built = exact
            if gain_digits is not None and exact > 0:
                built = sum(s * 2.0**k for s, k in signed_digits(exact, gain_digits))
            row[name] = built
            row[name + "_rel_error"] = (built - exact) / exact if exact else 0.0
        out.append(row)
    return out


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              ts: float = SAMPLE_TIME, gain_digits: int | None = None) -> Dag:
    """The smc-cf law of ``robot`` for joints 1..``joints`` as a :class:`Dag` (see the module docstring).

    :param gain_digits: None = exact folded gains and products (one multiply level); D = gains rounded to ≤ D
        signed powers of two and the products as shift-add trees (the fast form, no multipliers).
    """
    g = smc_cf_gains(robot, gains, joints)
    folded = folded_gains(robot, gains, joints, ts, gain_digits)
    dag = Dag(f"smc_cf_{robot}_{joints}j" + (f"_d{gain_digits}" if gain_digits is not None else ""))
    for i in range(joints):
        j = i + 1
        ka, lim = float(g["ka"][i]), float(g["limit"][i])
        c = folded[i]
        q_d, q = dag.input(f"q_d{j}"), dag.input(f"q{j}")
        e = dag.set_label(dag.sub(q_d, q), f"e{j}")
        de = dag.set_label(dag.sub(e, dag.set_label(dag.delay(e), f"e{j}_prev")), f"de{j}")
        if gain_digits is None:
            en = dag.set_label(dag.cast(e), f"e{j}_n")  # e narrowed for the multipliers; Δe keeps full precision
            lin = dag.set_label(dag.add(dag.mul(dag.const(c["kb_lam"]), en), dag.mul(dag.const(c["kb_ts"]), de)),
                                f"kb_s{j}")
            sw_arg = dag.set_label(dag.add(dag.mul(dag.const(c["ka_lam_phi"]), en),
                                           dag.mul(dag.const(c["ka_phi_ts"]), de)), f"ka_s_phi{j}")
        else:
            lin = shift_add(dag, [(c["kb_lam"], e, 1), (c["kb_ts"], de, 2)], gain_digits, f"kb_s{j}")
            sw_arg = shift_add(dag, [(c["ka_lam_phi"], e, 1), (c["ka_phi_ts"], de, 2)], gain_digits,
                                f"ka_s_phi{j}")
        sw = dag.set_label(dag.clamp(sw_arg, -ka, ka), f"ka_sat{j}")
        tau = dag.set_label(dag.add(lin, sw), f"tau_sum{j}")
        dag.output(f"tau{j}", dag.set_label(dag.clamp(tau, -lim, lim), f"tau_clamp{j}"))
    return dag


def format_overrides(dag: Dag, output_width: int = 18, guard_bits: int = 3, carry_save: bool = False
                     ) -> dict[str, int | str]:
    """Formats the law needs beyond the defaults: e = q_d − q exact (no rounding, no saturation), so that Δe
    (multiplied by Kb/Ts and Ka/(φ·Ts), up to 4·10⁵) keeps the inputs' resolution.

    In the fast form (``gain_digits``), Δe is exact too, and the shift-add trees and the sum τ get
    :func:`~armbench.hdl.frontends.shift_add.shift_add_overrides`. With ``carry_save`` (the fast form for
    :mod:`armbench.hdl.carry_save`), every node up to the output clamp is exact, the Ka clamp included: the
    clamps and the output rounding are then the only narrowing."""
    if carry_save:
        if not is_shift_add(dag):
            raise ValueError("the carry-save form needs smc-cf's shift-add graph (gain_digits set)")
        pattern = rf"{_ERRORS}|(?:{_SUMS}|ka_sat)\d+(?:_[ta]\d+)?"
        return {label: "exact" for label in dag.labels.values() if re.fullmatch(pattern, label)}
    if not is_shift_add(dag):
        return {label: "exact" for label in dag.labels.values() if re.fullmatch(r"e\d+", label)}
    return shift_add_overrides(dag, _ERRORS, rf"(?:{_SUMS})(\d+)(?:_[ta]\d+)?", output_width,
                               guard_bits)


def reference_law(q_d: np.ndarray, q: np.ndarray, robot: str = "puma560", gains: Mapping[str, Any] | None = None,
                  ts: float = SAMPLE_TIME) -> np.ndarray:
    """The law written directly (numpy, not folded): (T, n) references and positions → (T, n) torques, N·m."""
    q_d, q = np.atleast_2d(np.asarray(q_d, float)), np.atleast_2d(np.asarray(q, float))
    g = smc_cf_gains(robot, gains, q.shape[1])
    e = q_d - q
    e_dot = np.diff(e, axis=0, prepend=np.zeros((1, e.shape[1]))) / ts
    s = g["lam"] * e + e_dot
    tau = g["ka"] * np.clip(s / g["phi"], -1.0, 1.0) + g["kb"] * s
    return np.clip(tau, -g["limit"], g["limit"])


__all__ = ["SAMPLE_TIME", "build_dag", "folded_gains", "format_overrides", "reference_law", "signed_digits",
           "smc_cf_gains"]
