"""Front end "smc-cf": seed 000's FPGA part of the chattering-free SMC (the model-free law) for n joints, as a Dag.

The law (seed 000 eqs 123–136 without τ_eq; e = q_d − q in rad, ė by the numerical derivative of the FPGA)::

    ė_k = (e_k − e_{k−1}) / Ts                     (e_{−1} = 0: the register is reset to 0)
    S   = λ e + ė                                  (rad/s)
    τ   = Ka · sat(S/φ) + Kb · S,   clamped at ± the torque limit      (N·m)

Built with the constants folded so that the pipeline has one multiply level (Δe = e_k − e_{k−1})::

    τ = clamp( Kb·λ · e + (Kb/Ts) · Δe  +  clamp( (Ka·λ/φ) · e + (Ka/(φ·Ts)) · Δe, −Ka, Ka ),  ±τ_max )

which equals the law exactly in real arithmetic (Ka·sat(S/φ) = clamp(Ka·S/φ, −Ka, Ka) for Ka ≥ 0).
Inputs ``q_d{i}``, ``q{i}`` (rad), outputs ``tau{i}`` (N·m), i = 1..n (the naming of the other front ends).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.hdl.dag import Dag

SAMPLE_TIME = 1e-3  # s: the control period (seed 000's Sample_clk; armbench's physics step)


def smc_cf_gains(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6) -> dict[str, Any]:
    """The law's gains per joint (defaults of ``baselines/gains.yaml`` overridden by ``gains``) and torque limits."""
    from armbench.baselines import default_gains
    from armbench.envs.dynamics import load_model

    model = load_model(robot)
    n = int(model.n_dof)
    if not (isinstance(joints, int) and 1 <= joints <= n):
        raise ValueError(f"joints must be an int in 1..{n} for {robot!r}, got {joints!r}")
    g = {**default_gains(robot, "smc-cf"), **dict(gains or {})}
    unknown = set(g) - {"lam", "ka", "kb", "phi", "surface", "switching"}
    if unknown:
        raise ValueError(f"smc-cf gains: unknown keys {sorted(unknown)}; accepted: lam, ka, kb, phi, surface, "
                         "switching")
    if g.get("surface", "pd") != "pd":
        raise ValueError(f"smc-cf HDL: surface {g['surface']!r} is not mapped; seed 000's FPGA law uses 'pd' "
                         "(S = λe + ė)")
    if g.get("switching", "sat") != "sat":
        raise ValueError(f"smc-cf HDL: switching {g['switching']!r} is not mapped; seed 000's FPGA 'sgn' is "
                         "sat(S/φ) (switching='sat')")
    out: dict[str, Any] = {}
    for key in ("lam", "ka", "kb", "phi"):
        v = np.broadcast_to(np.asarray(g[key], dtype=float), (n,))[:joints].copy()
        if not np.all(np.isfinite(v)) or np.any(v < 0) or (key in ("lam", "phi") and np.any(v <= 0)):
            raise ValueError(f"smc-cf gain {key} must be finite and {'> 0' if key in ('lam', 'phi') else '≥ 0'}, "
                             f"got {v}")
        out[key] = v
    out["limit"] = np.asarray(model.limits.torque, dtype=float)[:joints].copy()
    return out


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              ts: float = SAMPLE_TIME) -> Dag:
    """The smc-cf law of ``robot`` for joints 1..``joints`` as a :class:`Dag` (see the module docstring)."""
    if not (ts > 0 and np.isfinite(ts)):
        raise ValueError(f"ts must be a positive sample time in s, got {ts!r}")
    g = smc_cf_gains(robot, gains, joints)
    dag = Dag(f"smc_cf_{robot}_{joints}j")
    for i in range(joints):
        j = i + 1
        lam, ka, kb, phi, lim = (float(g[k][i]) for k in ("lam", "ka", "kb", "phi", "limit"))
        q_d, q = dag.input(f"q_d{j}"), dag.input(f"q{j}")
        e = dag.set_label(dag.sub(q_d, q), f"e{j}")
        de = dag.set_label(dag.sub(e, dag.set_label(dag.delay(e), f"e{j}_prev")), f"de{j}")
        en = dag.set_label(dag.cast(e), f"e{j}_n")  # e narrowed for the multipliers; Δe keeps e's full precision
        lin = dag.set_label(dag.add(dag.mul(dag.const(kb * lam), en), dag.mul(dag.const(kb / ts), de)), f"kb_s{j}")
        sw_arg = dag.set_label(dag.add(dag.mul(dag.const(ka * lam / phi), en), dag.mul(dag.const(ka / (phi * ts)), de)),
                               f"ka_s_phi{j}")
        sw = dag.set_label(dag.clamp(sw_arg, -ka, ka), f"ka_sat{j}")
        tau = dag.set_label(dag.add(lin, sw), f"tau_sum{j}")
        dag.output(f"tau{j}", dag.set_label(dag.clamp(tau, -lim, lim), f"tau_clamp{j}"))
    return dag


def format_overrides(joints: int, input_width: int) -> dict[str, int | str]:
    """Formats the law needs beyond the defaults: e = q_d − q exact (no rounding, no saturation), so that Δe
    (multiplied by Kb/Ts and Ka/(φ·Ts), up to 4·10⁵) keeps the inputs' resolution."""
    return {f"e{j + 1}": "exact" for j in range(joints)}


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


__all__ = ["SAMPLE_TIME", "build_dag", "format_overrides", "reference_law", "smc_cf_gains"]
