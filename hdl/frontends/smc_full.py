"""Front end "smc-full": seed 000's complete chattering-free SMC (and "ctc-pd") with the nominal model, as a Dag.

Entry points (for ``armbench export-hdl``)::

    armbench.hdl.frontends.smc_full.build_dag(robot="puma560", gains=None, joints=6, surface="pd",
                                              switching="sat", trig="products") -> Dag
    armbench.hdl.frontends.smc_full.build_ctc_dag(robot="puma560", gains=None, joints=6, trig="products") -> Dag
    armbench.hdl.frontends.smc_full.sliding_mode_dag(controller, ...) -> Dag   # "smc", "smc-cf": any surface/sw
    armbench.hdl.frontends.smc_full.computed_torque_dag(controller, ...) -> Dag  # "ctc-pd", "ctc-pid"
    armbench.hdl.frontends.smc_full.gravity_torque(dag, robot, trig, q_nodes, joints) -> list[int]  # Ĝ(q) alone
    armbench.hdl.frontends.smc_full.dynamics_dag(robot="puma560", trig="products") -> Dag   # M, C·q̇, G alone
    armbench.hdl.frontends.smc_full.op_summary(dag) -> dict                               # multiplier count etc.

The law (:mod:`armbench.baselines.smc`, "smc-cf"), e = q_d − q, ė = q̇_d − q̇ (rad, rad/s)::

    S     = λ e + ė                                   (rad/s)
    q̈_r   = q̈_d + λ ė                                 (rad/s²)
    τ     = M̂(q) q̈_r + Ĉ(q, q̇) q̇ + Ĝ(q) + Ka·sat(S/φ) + Kb·S,   clamped at ± the torque limits (N·m)

Ka·sat(S/φ) is built as (Ka/φ)·clamp(S, −φ, φ): the same value with one multiply less. "ctc-pd"
(:mod:`armbench.baselines.ctc`): τ = M̂(q)(q̈_d + Kv ė + Kp e) + Ĉ q̇ + Ĝ, clamped likewise.

Graph inputs, per joint i = 1..n (all measured or reference samples of one control period; the velocity is
measured, so the graph has no ``delay``; the only registers are the integrals ∫e of the "pi"/"pid" surfaces and of
"ctc-pid", ``state`` nodes): ``q_d{i}``, ``qd_d{i}``, ``qdd_d{i}`` (reference
position, velocity, acceleration), ``q{i}``, ``qd{i}`` (measured position, velocity). Outputs ``tau{i}`` (N·m).
Inputs the law does not use are still declared, so every robot has the same 5n ports.

The controller's model (:data:`armbench.envs.dynamics.CONTROLLER_MODELS`): ``model="paper"``, the seed paper's
closed form, lowered as below; ``model="plant"`` (the default of the study and of ``export-hdl``), the plant's own
URDF model, a straight-line program lowered by :mod:`armbench.hdl.frontends.plant_model` (M̂·q̈_r + Ĉ q̇ + Ĝ as one
Newton–Euler pass). On the PUMA 560 the two models differ by at most 0.14 %, on the P-Rob by 13–58 %.

Lowering of the paper's nominal model (the sympy expressions of :mod:`armbench.envs.dynamics.symbolic` at the nominal
parameters, constants folded): C·q̇ is expanded and collected on the products q̇_j q̇_k (each product computed
once, shared by all rows), then ``sympy.cse`` runs over every entry of M, the collected coefficients and G together;
n-ary sums become chains of add/sub, products chains of mul (a constant factor last; 2·x becomes x + x), integer
powers repeated multiplies, sin/cos of a sum a sin/cos node on an add node. With ``trig="sums"`` the trig
polynomials are first rewritten product-to-sum (``sympy.simplify.fu.TR8``), trading multiplies for more sin/cos
nodes (of angles such as 2q2 + q3).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from armbench.envs.dynamics import check_controller_model
from armbench.hdl.dag import Dag

from .smc_cf import SAMPLE_TIME

TRIG_FORMS = ("products", "sums")
JOINT_INPUTS = ("q_d", "qd_d", "qdd_d", "q", "qd")


# -- the nominal model in sympy --------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4)
def _model_expressions(robot: str, trig: str):
    """(q, qd, M, [(qd product, row coefficients)], G) of ``robot``'s nominal seed model, numeric constants."""
    import importlib

    from armbench.envs.dynamics import load_model
    from armbench.envs.dynamics.generate import SPEC_MODULES
    from armbench.envs.dynamics.symbolic import derive

    if robot not in SPEC_MODULES:
        raise ValueError(f"unknown robot {robot!r}; accepted: {list(SPEC_MODULES)}")
    if trig not in TRIG_FORMS:
        raise ValueError(f"unknown trig form {trig!r}; accepted: {list(TRIG_FORMS)}")
    mod = importlib.import_module(f"armbench.envs.dynamics.{SPEC_MODULES[robot]}")
    derived = derive(mod.build_spec())
    params = load_model(robot).params.array  # the controllers' nominal model
    values = dict(zip(derived.spec.params, (sp.Float(float(v)) for v in params), strict=True))
    n = derived.spec.n_dof
    q, qd = list(derived.spec.q), list(derived.qd)

    def numeric(e: sp.Expr) -> sp.Expr:
        e = sp.expand(e.subs(values))
        if trig == "sums":
            from sympy.simplify.fu import TR8

            e = sp.expand(TR8(e))
        return e

    M = sp.Matrix(n, n, lambda i, j: numeric(derived.M[i, j]))
    G = [numeric(g) for g in derived.G]
    polys = [sp.Poly(sp.expand((derived.bias[i] - derived.G[i]).subs(values)), *qd) for i in range(n)]
    for i, poly in enumerate(polys):  # C(q, q̇)·q̇ is a quadratic form in q̇: nothing else may appear
        if not poly.is_zero and any(sum(m) != 2 for m in poly.monoms()):
            raise ValueError(f"{robot}: C(q, q̇)·q̇ row {i + 1} is not a quadratic form in q̇")
    terms = []
    for j in range(n):
        for k in range(j, n):
            exps = [0] * n
            exps[j] += 1
            exps[k] += 1
            coeffs = [numeric(poly.coeff_monomial(tuple(exps))) for poly in polys]
            if any(c != 0 for c in coeffs):
                terms.append((qd[j] * qd[k], (j, k), coeffs))
    return q, qd, M, terms, G


class _SharedDag:
    """Builds nodes on a :class:`Dag`, reusing an existing node for the same operation on the same operands
    (operands sorted for add and mul), so a product reached through two expressions is computed once."""

    def __init__(self, dag: Dag):
        self.base = dag
        self._seen: dict[tuple, int] = {}
        for i, node in enumerate(dag.nodes):
            self._seen.setdefault(self._key(node.op, node.args, node.param), i)

    @staticmethod
    def _key(op: str, args: tuple[int, ...], param: Any = None) -> tuple:
        return (op, tuple(sorted(args)) if op in ("add", "mul") else tuple(args), param)

    def _node(self, op: str, *args: int, param: Any = None) -> int:
        key = self._key(op, args, param)
        if key not in self._seen:
            build = getattr(self.base, op)
            self._seen[key] = build(*args) if param is None else build(*args, *param)
        return self._seen[key]

    def const(self, value: float) -> int:
        return self.base.const(value)

    def add(self, a: int, b: int) -> int:
        return self._node("add", a, b)

    def sub(self, a: int, b: int) -> int:
        return self._node("sub", a, b)

    def mul(self, a: int, b: int) -> int:
        return self._node("mul", a, b)

    def neg(self, a: int) -> int:
        return self._node("neg", a)

    def sin(self, a: int) -> int:
        return self._node("sin", a)

    def cos(self, a: int) -> int:
        return self._node("cos", a)


def constant_factor_groups(e: sp.Expr) -> dict[float, list[sp.Expr]]:
    """The terms of the sum ``e`` grouped by the magnitude of their numeric coefficient: |c| → the terms divided by
    |c| (sign kept), so that a group of several shares one multiply, c·(m1 − m2) rather than c·m1 − c·m2."""
    groups: dict[float, list[sp.Expr]] = {}
    for term in sp.Add.make_args(e):
        c, rest = term.as_coeff_Mul()
        groups.setdefault(abs(float(c)), []).append(rest if c > 0 else -rest)
    return groups


def unit_factors(product: sp.Expr) -> list[sp.Expr]:
    """The factors of a product without numeric coefficient, each integer power written out (x³ → x, x, x).

    :raises ValueError: a power that is not a positive integer."""
    factors: list[sp.Expr] = []
    for f in sp.Mul.make_args(product):
        base, ex = f.as_base_exp()
        if not (ex.is_Integer and int(ex) >= 1):
            raise ValueError(f"cannot lower the power {f} (only positive integer exponents)")
        factors += [base] * int(ex)
    return factors


class _Lowering:
    """sympy expressions → Dag nodes, memoised per expression (shared subexpressions become one node)."""

    def __init__(self, dag: Dag, env: Mapping[sp.Symbol, int]):
        self.dag = _SharedDag(dag)
        self.env = dict(env)

    def __call__(self, e: sp.Expr) -> int:
        if e in self.env:
            return self.env[e]
        node = self._lower(e)
        self.env[e] = node
        return node

    def _lower(self, e: sp.Expr) -> int:
        d = self.dag
        if e.is_Number:
            return d.const(float(e))
        if e.is_Symbol:
            raise ValueError(f"free symbol {e} has no node")
        if e.is_Add:
            # terms with the same constant factor (up to sign) share one multiply: c·(m1 − m2) not c·m1 − c·m2
            pos, neg = [], []
            for c, members in constant_factor_groups(e).items():
                if c == 1.0 or len(members) == 1:
                    for m in members:
                        t = m * sp.Float(c) if c != 1.0 else m
                        k, _ = t.as_coeff_Mul()
                        (neg if k < 0 else pos).append(-t if k < 0 else t)
                else:
                    inner = sp.Add(*members)
                    k, _ = inner.as_coeff_Mul()
                    if k < 0:
                        neg.append(sp.Mul(sp.Float(c), -inner, evaluate=False))
                    else:
                        pos.append(sp.Mul(sp.Float(c), inner, evaluate=False))
            if not pos:
                return d.neg(self(sp.Add(*neg)))
            acc = self(pos[0])
            for t in pos[1:]:
                acc = d.add(acc, self(t))
            for t in neg:
                acc = d.sub(acc, self(t))
            return acc
        if e.is_Mul:
            c, rest = e.as_coeff_Mul()
            if c < 0:
                return d.neg(self(-e))
            factors = unit_factors(rest)
            acc = self(factors[0])
            for f in factors[1:]:
                acc = d.mul(acc, self(f))
            if c == 2:
                return d.add(acc, acc)
            if c != 1:
                acc = d.mul(acc, d.const(float(c)))
            return acc
        if e.is_Pow:
            base, ex = e.as_base_exp()
            if not (ex.is_Integer and int(ex) >= 1):
                raise ValueError(f"cannot lower the power {e} (only positive integer exponents)")
            b = self(base)
            k = int(ex)
            # square-and-multiply
            result, sq = None, b
            while k:
                if k & 1:
                    result = sq if result is None else d.mul(result, sq)
                k >>= 1
                if k:
                    sq = d.mul(sq, sq)
            return result
        if isinstance(e, sp.sin):
            return d.sin(self(e.args[0]))
        if isinstance(e, sp.cos):
            return d.cos(self(e.args[0]))
        raise ValueError(f"cannot lower {type(e).__name__} {e} to the Dag (supported: +, −, ·, integer powers, "
                         f"sin, cos)")

    def lower_all(self, exprs: Sequence[sp.Expr]) -> list[int]:
        """Lower several expressions after a joint ``sympy.cse``."""
        replacements, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_x"), optimizations="basic")
        for sym, val in replacements:
            self.env[sym] = self(val)
        return [self(r) for r in reduced]


def _declare_inputs(dag: Dag, n: int) -> dict[str, list[int]]:
    return {name: [dag.input(f"{name}{i + 1}") for i in range(n)] for name in JOINT_INPUTS}


def _model_torque(dag: Dag, robot: str, trig: str, q_nodes: list[int], qd_nodes: list[int],
                  acc_nodes: list[int], model: str = "paper") -> list[int]:
    """Nodes of M̂(q)·acc + Ĉ(q, q̇)·q̇ + Ĝ(q) (N·m), one per joint, of ``model`` (``trig``: the paper model's)."""
    if check_controller_model(model) == "plant":
        from .plant_model import plant_inverse_dynamics

        return plant_inverse_dynamics(dag, robot, q_nodes, qd_nodes, acc_nodes)
    q, qd, M, terms, G = _model_expressions(robot, trig)
    n = len(q)
    low = _Lowering(dag, {**dict(zip(q, q_nodes, strict=True)), **dict(zip(qd, qd_nodes, strict=True))})
    dag = low.dag  # shared nodes from here on
    flat_m = [(i, j) for i in range(n) for j in range(n) if M[i, j] != 0]
    exprs = [M[i, j] for i, j in flat_m] + [c for _, _, cs in terms for c in cs] + list(G)
    nodes = low.lower_all(exprs)
    m_nodes = dict(zip(flat_m, nodes[: len(flat_m)], strict=True))
    pos = len(flat_m)
    coeff_nodes = []
    for _ in terms:
        coeff_nodes.append(nodes[pos: pos + n])
        pos += n
    g_nodes = nodes[pos: pos + n]
    products = {}
    narrow: dict[int, int] = {}  # q̇_j narrowed (cast) for the multipliers: one MULT18X18D per product, not four
    for _, (j, k), _ in terms:
        for m in (j, k):
            if m not in narrow:
                narrow[m] = dag.base.set_label(dag.base.cast(qd_nodes[m]), f"qd{m + 1}_n")
        products[(j, k)] = dag.mul(narrow[j], narrow[k])
    tau = []
    for i in range(n):
        parts = [dag.mul(m_nodes[(i, j)], acc_nodes[j]) for j in range(n) if (i, j) in m_nodes]
        for (_, jk, cs), cn in zip(terms, coeff_nodes, strict=True):
            if cs[i] != 0:
                parts.append(dag.mul(cn[i], products[jk]))
        if G[i] != 0:
            parts.append(g_nodes[i])
        acc = parts[0] if parts else dag.const(0.0)
        for p in parts[1:]:
            acc = dag.add(acc, p)
        tau.append(acc)
    return tau


def _check_joints(robot_model, joints: int) -> int:
    n = int(robot_model.n_dof)
    if joints != n:
        raise ValueError(f"joints={joints!r}: the full law of {robot_model.robot!r} couples all its {n} joints "
                         f"through M̂, Ĉ, Ĝ; accepted: joints={n} (the model-free smc-cf front end takes any n)")
    return n


def _scale(dag: Dag, a: int, k: float) -> int:
    """k·a, without a multiplier for k = 1."""
    if k == 1.0:
        return a
    return dag.mul(a, dag.const(k))


def nominal_model(robot: str, model: str):
    """The :class:`~armbench.envs.dynamics.RobotModel` a model-based law of ``robot`` is built on for ``model``:
    the URDF model of the PyBullet plant ("plant") or the seed paper's closed form ("paper")."""
    from armbench.envs.dynamics import controller_model

    return controller_model(robot, model, backend="pybullet")


def model_description(model: str) -> str:
    """The header's words for ``model``."""
    if check_controller_model(model) == "plant":
        return "plant (the URDF model of the PyBullet plant, rotor inertia included)"
    return "paper (the seed paper's closed form)"


def model_suffix(model: str) -> str:
    """The suffix of a design's name for ``model``: "_plant" for the plant's model, none for the paper's (the
    names of the designs built before the plant model was lowered)."""
    return "_plant" if check_controller_model(model) == "plant" else ""


def gravity_torque(dag: Dag, robot: str, trig: str, q_nodes: Sequence[int], joints: int,
                   model: str = "paper") -> list[int]:
    """Nodes of Ĝ(q) (N·m), one per joint, of ``robot``'s nominal ``model``, from the position nodes ``q_nodes``
    (all joints: gravity couples them).

    :raises ValueError: ``joints`` is not the robot's number of joints."""
    from armbench.envs.dynamics import load_model

    _check_joints(load_model(robot), joints)
    if check_controller_model(model) == "plant":
        from .plant_model import plant_gravity

        return plant_gravity(dag, robot, q_nodes)
    q, _, _, _, G = _model_expressions(robot, trig)
    return _Lowering(dag, dict(zip(q, q_nodes, strict=True))).lower_all(list(G))


def sliding_mode_dag(controller: str, robot: str = "puma560", gains: Mapping[str, Any] | None = None,
                     joints: int = 6, surface: str | None = None, switching: str | None = None,
                     trig: str = "products", model: str = "paper", ts: float = SAMPLE_TIME,
                     name: str | None = None) -> Dag:
    """Seed 000's SMC law (:class:`armbench.baselines.smc.SlidingModeController`) of registry controller
    ``controller`` ("smc": Kb = 0, or "smc-cf") on ``robot``'s nominal model, as a :class:`Dag`::

        S = λ e + ė  |  λ e + (λ/2)² ∫e  |  λ e + ė + (λ/2)² ∫e          (surface "pd" | "pi" | "pid"; rad/s)
        q̈_r = q̈_d + λ ė  (+ (λ/2)² e with an integral)                   (rad/s²)
        τ = clamp(M̂ q̈_r + Ĉ q̇ + Ĝ + K sw(S) + Kb S, ± the torque limits)   (N·m)

    sw(S) = sign(S) (``"sign"``: K·sign(S), a product by −1, 0 or 1) or sat(S/φ) (``"sat"``, built as
    (K/φ)·clamp(S, −φ, φ): the same value with one multiply less). ∫e is a state register stepped by ``ts`` (s), the
    first sample after reset not integrating (:func:`armbench.hdl.frontends.pid.integrator`).

    :param surface, switching: None = the controller's default (gains.yaml, then ``gains``); else they win.
    :param model: the controller's model, "plant" or "paper" (module docstring).
    """
    from armbench.baselines import make_controller

    from .pid import first_sample_flag, integrator

    options = {k: v for k, v in (("surface", surface), ("switching", switching)) if v is not None}
    robot_model = nominal_model(robot, model)
    n = _check_joints(robot_model, joints)
    ctrl = make_controller(controller, robot_model, **{**dict(gains or {}), **options})
    lam, k, kb, phi = ctrl.lam, ctrl.k, ctrl.kb, ctrl.switch.phi
    surface, switching = ctrl.surface, ctrl.switch.kind
    ki = (0.5 * lam) ** 2  # (λ/2)², 1/s², as the controller computes it
    limit = robot_model.limits.torque
    dag = Dag((name or f"{controller.replace('-', '_')}_{robot}_{surface}_{switching}") + model_suffix(model))
    x = _declare_inputs(dag, n)
    e = [dag.sub(x["q_d"][i], x["q"][i]) for i in range(n)]
    ed = [dag.sub(x["qd_d"][i], x["qd"][i]) for i in range(n)]
    acc = [dag.add(x["qdd_d"][i], _scale(dag, ed[i], float(lam[i]))) for i in range(n)]
    if surface == "pd":
        s = [dag.add(_scale(dag, e[i], float(lam[i])), ed[i]) for i in range(n)]
    else:
        first = first_sample_flag(dag)
        s = []
        for i in range(n):
            integral = integrator(dag, e[i], first, ts, f"int{i + 1}")
            acc[i] = dag.add(acc[i], _scale(dag, e[i], float(ki[i])))
            si = dag.add(_scale(dag, e[i], float(lam[i])), _scale(dag, dag.set_label(dag.cast(integral),
                                                                                     f"int{i + 1}_n"), float(ki[i])))
            s.append(dag.add(si, ed[i]) if surface == "pid" else si)
    tau_model = _model_torque(dag, robot, trig, x["q"], x["qd"], acc, model)
    for i in range(n):
        if switching == "sign":
            sw = _scale(dag, dag.sign(s[i]), float(k[i]))
        else:
            sw = _scale(dag, dag.clamp(s[i], -float(phi[i]), float(phi[i])), float(k[i] / phi[i]))
        robust = dag.add(sw, _scale(dag, s[i], float(kb[i]))) if kb[i] != 0 else sw
        tau = dag.add(tau_model[i], robust)
        dag.output(f"tau{i + 1}", dag.clamp(tau, -float(limit[i]), float(limit[i])))
    return dag


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              surface: str = "pd", switching: str = "sat", trig: str = "products", model: str = "paper") -> Dag:
    """The complete "smc-cf" law (module docstring) of ``robot`` with its nominal model, as a :class:`Dag`.

    :param gains: overrides of the default "smc-cf" gains (``lam``, ``ka``, ``kb``, ``phi``; gains.yaml).
    :param joints: must be the robot's number of joints (the model couples them all).
    :param surface: ``"pd"`` (seed 000's FPGA design), ``"pi"`` or ``"pid"`` (∫e in a state register).
    :param switching: ``"sat"`` (seed 000 eq 136, the FPGA's boundary-layer sgn) or ``"sign"``.
    :param trig: ``"products"`` or ``"sums"`` (module docstring; the paper model's lowering).
    :param model: the controller's model, "plant" or "paper" (module docstring).
    """
    default = surface == "pd" and switching == "sat"
    return sliding_mode_dag("smc-cf", robot, gains, joints, surface, switching, trig, model,
                            name=f"smc_full_{robot}" + ("" if default else f"_{surface}_{switching}"))


def computed_torque_dag(controller: str, robot: str = "puma560", gains: Mapping[str, Any] | None = None,
                        joints: int = 6, trig: str = "products", model: str = "paper",
                        ts: float = SAMPLE_TIME) -> Dag:
    """Computed torque (:class:`armbench.baselines.ctc.ComputedTorqueController`) of registry controller
    ``controller`` ("ctc-pd" or "ctc-pid") as a :class:`Dag`::

        τ = clamp(M̂(q)(q̈_d + Kv ė + Kp e + Ki ∫e) + Ĉ q̇ + Ĝ, ± the torque limits)   (N·m)

    ∫e (rad·s) is a state register stepped by ``ts`` (s), the first sample after reset not integrating
    (:func:`armbench.hdl.frontends.pid.integrator`); joints with Ki = 0 have none.

    :param gains: overrides of the controller's default gains (``kp`` 1/s², ``kv`` 1/s, ``ki`` 1/s³).
    :param model: the controller's model, "plant" or "paper" (module docstring).
    """
    from armbench.baselines import make_controller

    from .pid import first_sample_flag, integrator

    robot_model = nominal_model(robot, model)
    n = _check_joints(robot_model, joints)
    ctrl = make_controller(controller, robot_model, **dict(gains or {}))
    limit = robot_model.limits.torque
    dag = Dag(f"{controller.replace('-', '_')}_{robot}" + model_suffix(model))
    x = _declare_inputs(dag, n)
    first = first_sample_flag(dag) if np.any(ctrl.ki > 0) else None
    v = []
    for i in range(n):
        e = dag.sub(x["q_d"][i], x["q"][i])
        ed = dag.sub(x["qd_d"][i], x["qd"][i])
        vi = dag.add(dag.add(x["qdd_d"][i], _scale(dag, ed, float(ctrl.kv[i]))), _scale(dag, e, float(ctrl.kp[i])))
        if ctrl.ki[i] > 0:
            integral = integrator(dag, e, first, ts, f"int{i + 1}")
            vi = dag.add(vi, _scale(dag, dag.set_label(dag.cast(integral), f"int{i + 1}_n"), float(ctrl.ki[i])))
        v.append(vi)
    tau_model = _model_torque(dag, robot, trig, x["q"], x["qd"], v, model)
    for i in range(n):
        dag.output(f"tau{i + 1}", dag.clamp(tau_model[i], -float(limit[i]), float(limit[i])))
    return dag


def build_ctc_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
                  trig: str = "products", model: str = "paper") -> Dag:
    """"ctc-pd": τ = M̂(q)(q̈_d + Kv ė + Kp e) + Ĉ q̇ + Ĝ, clamped at the torque limits (same inputs/outputs).

    :param gains: overrides of the default "ctc-pd" gains (``kp`` 1/s², ``kv`` 1/s).
    :param model: the controller's model, "plant" or "paper" (module docstring).
    """
    return computed_torque_dag("ctc-pd", robot, gains, joints, trig, model)


def dynamics_dag(robot: str = "puma560", trig: str = "products") -> Dag:
    """M̂(q) (outputs ``M{i}{j}``), Ĉ(q, q̇)·q̇ (``Cqd{i}``) and Ĝ(q) (``G{i}``) lowered alone, for checking.

    Inputs ``q{i}``, ``qd{i}``; ``Cqd`` is M's lowering with q̈ = 0 minus G (same code path as the laws).
    """
    q, qd, M, terms, G = _model_expressions(robot, trig)
    n = len(q)
    dag = Dag(f"dynamics_{robot}")
    qn = [dag.input(f"q{i + 1}") for i in range(n)]
    qdn = [dag.input(f"qd{i + 1}") for i in range(n)]
    zero = dag.const(0.0)
    bias = _model_torque(dag, robot, trig, qn, qdn, [zero] * n)
    low = _Lowering(dag, {**dict(zip(q, qn, strict=True)), **dict(zip(qd, qdn, strict=True))})
    m_nodes = low.lower_all(list(M) + list(G))
    for i in range(n):
        for j in range(n):
            dag.output(f"M{i + 1}{j + 1}", m_nodes[i * n + j])
    for i in range(n):
        dag.output(f"G{i + 1}", m_nodes[n * n + i])
        dag.output(f"Cqd{i + 1}", dag.sub(bias[i], m_nodes[n * n + i]))
    return dag


def op_summary(dag: Dag) -> dict[str, int]:
    """Operation counts of a graph: ``mul_var`` (both operands signals), ``mul_const`` (a constant operand:
    a multiplier in general, a shift for a power of two), ``add`` (add + sub + neg), ``sin``, ``cos``,
    ``clamp``, ``nodes``."""
    mul_var = mul_const = 0
    for node in dag.nodes:
        if node.op == "mul":
            if any(dag.nodes[a].op == "const" for a in node.args):
                mul_const += 1
            else:
                mul_var += 1
    c = dag.op_counts()
    return dict(mul_var=mul_var, mul_const=mul_const, mul=mul_var + mul_const, add=c["add"] + c["sub"] + c["neg"],
                sin=c["sin"], cos=c["cos"], clamp=c["clamp"], nodes=len(dag.nodes))


def reference_inputs(robot: str, n_samples: int, seed: int = 0, *, error: float = 0.05, speed_error: float = 0.5,
                     acceleration: float = 10.0) -> dict[str, np.ndarray]:
    """Random graph inputs for tests and range analysis: q inside the joint range, q̇ inside the speed bounds,
    q_d = q + U(±error) rad, q̇_d = q̇ + U(±speed_error) rad/s, q̈_d = U(±acceleration) rad/s²."""
    from armbench.envs.dynamics import load_model

    lim = load_model(robot).limits
    rng = np.random.default_rng(seed)
    out = {}
    for i in range(len(lim.torque)):
        q = rng.uniform(lim.position_low[i], lim.position_high[i], n_samples)
        qd = rng.uniform(-lim.velocity[i], lim.velocity[i], n_samples)
        out[f"q{i + 1}"] = q
        out[f"qd{i + 1}"] = qd
        out[f"q_d{i + 1}"] = q + rng.uniform(-error, error, n_samples)
        out[f"qd_d{i + 1}"] = qd + rng.uniform(-speed_error, speed_error, n_samples)
        out[f"qdd_d{i + 1}"] = rng.uniform(-acceleration, acceleration, n_samples)
    return out


__all__ = ["JOINT_INPUTS", "TRIG_FORMS", "build_ctc_dag", "build_dag", "computed_torque_dag",
           "dynamics_dag", "gravity_torque", "model_description", "model_suffix", "nominal_model", "op_summary",
           "reference_inputs", "sliding_mode_dag"]
