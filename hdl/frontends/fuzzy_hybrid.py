"""Front end "fuzzy-hybrid": the fuzzy hybrid of computed torque and sliding mode with adaptive fuzzy
compensators (:mod:`armbench.baselines.fuzzy_hybrid`) on the plant's or the seed paper's model, as a Dag.

The law (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s; Ts the control period, s; per joint j, compensator k = 1, 2, 3
with inputs x¹ = q̇, x² = q̈_r, x³ = q̈̂)::

    S     = ė + λ e,   q̇_r = q̇_d + λ e,   q̈_r = q̈_d + λ ė                                     (rad/s, rad/s²)
    q̈̂_k   = q̈̂_(k−1) + α ((q̇_k − q̇_(k−1))/Ts − q̈̂_(k−1)),   α = Ts ω_f / (1 + Ts ω_f),   q̈̂_0 = 0      (rad/s²)
    ε^k_ab = μ_a(q/a_q) · μ_b(x^k/a_k)                         (a, b ∈ {N, Z, P}; Σ_ab ε^k_ab = 1)
    θ^k_ab ← clamp(θ^k_ab + Γ_k Ts S ε^k_ab − Γ_k σ Ts θ^k_ab, ± θ_max)   (from the second sample)        (N·m)
    τ     = clamp(M̂(q) q̈_r + Ĉ(q, q̇) q̇ + Ĝ(q) + Σ_k Σ_ab θ^k_ab ε^k_ab + K_D S + W sw(S), ± the torque limits)

with the normalised Gaussian memberships μ (:func:`armbench.baselines.fuzzy_hybrid.memberships`) of the inputs
saturated at ±2 set spacings, sw = sign or sat(S/φ) (built as (W/φ)·clamp(S, ±φ)), and the updated weights in τ,
as the baseline computes them. Ĉ(q, q̇) q̇ is the baseline's default ``coriolis="measured"``; the Slotine–Li form
(``"reference"``, Ĉ(q, q̇) q̇_r) is not lowered.

Hardware mapping:

- each membership is a table op (``fuzzy_n``, ``fuzzy_z``, ``fuzzy_p``) of u = clamp(x/a, ±2): every u has the
  clamp's format (:func:`format_overrides`), so the design holds three tables in all, shared by the 24 inputs of a
  6-joint arm (the sequential datapath keeps one copy of equal tables);
- q̈̂'s difference reads q̇_(k−1) from a ``delay``, replaced by q̇ itself at the first sample (``select`` on the
  first-sample flag), so the first sample's difference is 0 and q̈̂ stays 0, as in the baseline, whose first
  call does not update it; the weights' step Γ_k Ts S is 0 at the first sample likewise (the baseline's first call
  does not adapt);
- the weights are ``state`` registers ``th{j}_{k}{a}{b}`` of ``weight_width`` bits (default 32): a step
  Γ Ts S ε is about 10⁻⁵ of θ_max in tracking, and an 18-bit weight would round it away; they are narrowed
  (``cast``) for the products with ε;
- every Σ_ab θ ε (and its partial sums) lies in ± θ_max because Σ_ab ε = 1, so those formats are set from that
  bound rather than from the range run (whose weights need not have grown to it).

Inputs ``q_d{i}``, ``qd_d{i}``, ``qdd_d{i}``, ``q{i}``, ``qd{i}``; outputs ``tau{i}`` (N·m, clamped at the limits).
M̂ q̈_r + Ĉ q̇ + Ĝ is lowered as in :mod:`armbench.hdl.frontends.smc_full` (``model`` "plant": one Newton–Euler
pass of the URDF model; "paper": the seed paper's closed form).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.baselines.fuzzy_hybrid import LABELS
from armbench.hdl.dag import Dag
from armbench.hdl.fixed import FixedFormat

from . import smc_full
from .dob_ismc import balanced_sum
from .pid import first_sample_flag
from .smc_cf import SAMPLE_TIME

#: bits of each adaptive weight register (state and next value), the default of :func:`format_overrides`
WEIGHT_WIDTH = 32
#: bits of the other internal signals when the export is not told (``armbench.hdl.export.width_of``): at 18 the
#: plant model's torques and the sliding variable's LSB put the PUMA's nominal closed loop 6.1 % over the float
#: law's, at 20 it is 3.6 % (docs/hdl.md)
SIGNAL_WIDTH = 20
#: the start of every graph name this front end builds
NAME_PREFIX = "fuzzy_hybrid_"
#: the membership inputs are saturated at this many set spacings (the baseline's ±2a)
INPUT_BOUND = 2.0
#: the table op of each set, in the order of :data:`armbench.baselines.fuzzy_hybrid.LABELS`
TABLES = tuple(f"fuzzy_{label.lower()}" for label in LABELS)


def _memberships(dag: Dag, x: int, scale: float, label: str) -> list[int]:
    """The three table nodes μ_N, μ_Z, μ_P of ``x`` (in units of ``scale``), its clamped argument labelled
    ``label``."""
    u = dag.set_label(dag.clamp(smc_full._scale(dag, x, 1.0 / scale), -INPUT_BOUND, INPUT_BOUND), label)
    return [dag.table(name, u) for name in TABLES]


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              trig: str = "products", model: str = "paper", ts: float = SAMPLE_TIME) -> Dag:
    """The "fuzzy-hybrid" law of ``robot`` (module docstring) as a :class:`Dag`.

    :param gains: overrides of the default "fuzzy-hybrid" gains (gains.yaml; ``coriolis`` must be "measured").
    :param joints: must be the robot's number of joints (the model couples them all).
    :param trig: the lowering of the paper model (:data:`armbench.hdl.frontends.smc_full.TRIG_FORMS`).
    :param model: the controller's model, "plant" or "paper".
    :param ts: the control period, s (the q̈ estimate's and the adaptation's step).
    """
    from armbench.baselines import make_controller
    from armbench.core.errors import is_finite_real

    if not (is_finite_real(ts) and ts > 0):
        raise ValueError(f"fuzzy-hybrid: ts must be the control period in s (a finite number > 0), got {ts!r}")
    robot_model = smc_full.nominal_model(robot, model)
    n = smc_full._check_joints(robot_model, joints)
    ctrl = make_controller("fuzzy-hybrid", robot_model, **dict(gains or {}))
    if ctrl.coriolis != "measured":
        raise ValueError(f"fuzzy-hybrid: coriolis={ctrl.coriolis!r} (Ĉ(q, q̇) q̇_r) is not lowered to hardware; "
                         "accepted: 'measured' (Ĉ(q, q̇) q̇, the default)")
    switching = ctrl.switch.kind
    limit = np.asarray(robot_model.limits.torque, dtype=np.float64)
    dag = Dag(f"{NAME_PREFIX}{robot}" + smc_full.model_suffix(model) + ("" if switching == "sign" else f"_{switching}"))
    x = smc_full._declare_inputs(dag, n)
    scale = smc_full._scale
    ts = float(ts)
    first = first_sample_flag(dag)
    zero = dag.const(0.0)
    s_nodes, qdd_r = [], []
    for i in range(n):
        j, lam = i + 1, float(ctrl.lam[i])
        e = dag.set_label(dag.sub(x["q_d"][i], x["q"][i]), f"e{j}")
        ed = dag.set_label(dag.sub(x["qd_d"][i], x["qd"][i]), f"ed{j}")
        s_nodes.append(dag.set_label(dag.add(ed, scale(dag, e, lam)), f"s{j}"))
        qdd_r.append(dag.set_label(dag.add(x["qdd_d"][i], scale(dag, ed, lam)), f"qddr{j}"))
    tau_model = smc_full._model_torque(dag, robot, trig, x["q"], x["qd"], qdd_r, model)
    for i in range(n):
        j, s = i + 1, s_nodes[i]
        # the filtered backward difference of q̇
        bandwidth = float(ctrl.acc_filter[i])
        alpha = ts * bandwidth / (1.0 + ts * bandwidth)
        acc_reg = dag.set_label(dag.state(0.0), f"acc{j}")
        previous = dag.select(first, dag.delay(x["qd"][i]), x["qd"][i])
        rate = dag.set_label(scale(dag, dag.sub(x["qd"][i], previous), 1.0 / ts), f"rate{j}")
        acc_now = dag.set_label(dag.add(acc_reg, scale(dag, dag.sub(rate, acc_reg), alpha)), f"acc_now{j}")
        dag.set_next(acc_reg, acc_now)
        mu_q = _memberships(dag, x["q"][i], float(ctrl.q_scale[i]), f"uq{j}")
        inputs = ((x["qd"][i], ctrl.qd_scale[i]), (qdd_r[i], ctrl.acc_scale[i]), (acc_now, ctrl.acc_scale[i]))
        bound, leak = float(ctrl.theta_max[i]), float(ctrl.sigma[i])
        compensators = []
        for k, (xk, xs) in enumerate(inputs, start=1):
            mu_x = _memberships(dag, xk, float(xs), f"ux{j}_{k}")
            gamma = float(ctrl.gamma[k - 1, i])
            gain = dag.set_label(dag.select(first, dag.set_label(scale(dag, s, gamma * ts), f"gsm{j}_{k}"), zero),
                                 f"gs{j}_{k}")
            terms = []
            for a, la in enumerate(LABELS):
                for b, lb in enumerate(LABELS):
                    name = f"{j}_{k}{la}{lb}"
                    eps = dag.set_label(dag.mul(mu_q[a], mu_x[b]), f"eps{name}")
                    theta = dag.set_label(dag.state(0.0), f"th{name}")
                    step = dag.add(theta, dag.set_label(dag.mul(gain, eps), f"stp{name}"))
                    if leak > 0:
                        step = dag.sub(step, scale(dag, dag.set_label(dag.cast(theta), f"thl{name}"),
                                                   gamma * leak * ts))
                    updated = dag.set_label(dag.clamp(dag.set_label(step, f"ths{name}"), -bound, bound),
                                            f"thn{name}")
                    dag.set_next(theta, updated)
                    terms.append(dag.set_label(dag.mul(dag.set_label(dag.cast(updated), f"thc{name}"), eps),
                                               f"fz{j}_{k}{la}{lb}"))
            compensators.append(dag.set_label(balanced_sum(dag, terms, f"fz{j}_{k}_p"), f"fz{j}_{k}"))
        f = dag.set_label(balanced_sum(dag, compensators, f"f{j}_p"), f"f{j}")
        if switching == "sign":
            sw = scale(dag, dag.sign(s), float(ctrl.w[i]))
        else:
            phi = float(ctrl.switch.phi[i])
            sw = scale(dag, dag.clamp(s, -phi, phi), float(ctrl.w[i]) / phi)
        robust = dag.add(scale(dag, s, float(ctrl.kd[i])), sw) if ctrl.kd[i] != 0 else sw
        tau = dag.add(dag.add(tau_model[i], f), robust)
        dag.output(f"tau{j}", dag.set_label(dag.clamp(tau, -limit[i], limit[i]), f"tau_clamp{j}"))
    return dag


def format_overrides(dag: Dag, gains: Mapping[str, Any] | None = None, robot: str = "puma560",
                     model: str = "paper", width: int = 18, weight_width: int = WEIGHT_WIDTH,
                     margin_bits: int = 1) -> dict[str, FixedFormat | int]:
    """Formats the range-analysis run cannot give (module docstring):

    - the weights ``th…`` (register), their updates before and after the clamp (``ths…``, ``thn…``):
      ``weight_width`` bits in ± θ_max; their narrowed copies for the products (``thc…``, ``thl…``) ``width`` bits
      in ± θ_max;
    - every membership argument ``uq{j}``, ``ux{j}_{k}``: the clamp's ±2 (one format, so the tables are shared);
    - ε = μ_a μ_b ∈ [0, 1] (``eps…``), each θ ε and each partial sum of a compensator (``fz…``) in ± θ_max, the
      compensation and its partial sums (``f{j}``, ``f{j}_p…``) in ± 3 θ_max: ``width`` bits."""
    from armbench.baselines import make_controller
    from armbench.hdl.ranges import width_format

    for name, w in (("width", width), ("weight_width", weight_width)):
        if not (isinstance(w, int) and w >= 2):
            raise ValueError(f"{name} must be an int >= 2 (bits), got {w!r}")
    ctrl = make_controller("fuzzy-hybrid", smc_full.nominal_model(robot, model), **dict(gains or {}))
    bound = np.asarray(ctrl.theta_max, dtype=np.float64)
    out: dict[str, FixedFormat | int] = {}
    argument = width_format(-INPUT_BOUND, INPUT_BOUND, width, 0)
    for label in dag.labels.values():
        if re.fullmatch(r"u(q\d+|x\d+_\d)", label):
            out[label] = argument
        elif re.fullmatch(r"eps\d+_\d[NZP]{2}", label):
            out[label] = width_format(0.0, 1.0, width, 0)
        elif m := re.fullmatch(r"th([snlc]?)(\d+)_\d[NZP]{2}", label):
            b = float(bound[int(m.group(2)) - 1])
            bits = width if m.group(1) in ("l", "c") else weight_width
            out[label] = width_format(-b, b, bits, margin_bits if m.group(1) == "s" else 0)
        elif m := re.fullmatch(r"fz(\d+)_\d([NZP]{2}|_p\d+)?", label):
            b = float(bound[int(m.group(1)) - 1])
            out[label] = width_format(-b, b, width, margin_bits)
        elif m := re.fullmatch(r"f(\d+)(_p\d+)?", label):
            b = 3.0 * float(bound[int(m.group(1)) - 1])
            out[label] = width_format(-b, b, width, margin_bits)
    return out


def is_fuzzy_hybrid(dag: Dag) -> bool:
    """True when ``dag`` was built by :func:`build_dag`."""
    return dag.name.startswith(NAME_PREFIX)


def header_parameters(robot: str = "puma560", joints: int = 6, model: str = "paper",
                      gains: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The header's parameters: the law, the model, the weights' registers and the tables."""
    return {"controller": "fuzzy-hybrid (seed 003: CTC + SMC with adaptive fuzzy compensators)", "robot": robot,
            "joints": joints, "model": smc_full.model_description(model),
            "gains": {k: (np.round(v, 6).tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in dict(gains or {}).items()} or "gains.yaml defaults",
            "weights": f"3 compensators x 9 rules per joint, {WEIGHT_WIDTH}-bit registers clamped at ±θ_max",
            "memberships": "normalised Gaussian sets N, Z, P as three shared tables of u = clamp(x/a, ±2)",
            "Ts": SAMPLE_TIME}


__all__ = ["INPUT_BOUND", "NAME_PREFIX", "SIGNAL_WIDTH", "TABLES", "WEIGHT_WIDTH", "build_dag", "format_overrides",
           "header_parameters", "is_fuzzy_hybrid"]
