"""Front end "dob-ismc": the P-Rob DOB-ISMC paper's disturbance observer with its integral sliding-mode controller
(:mod:`armbench.baselines.dob_ismc`) on the plant's or the seed paper's model, as a Dag.

The law (e = q_d − q in rad, ė = q̇_d − q̇ in rad/s; gains c 1/s, k 1/s², ζ 1/s, μ rad/s²; X = Ω^½ M̂(q_x) Ω^½ in
kg·m²/s, the baseline's observer matrix; Ts the control period, s)::

    s    = c e + ė + k ∫e − s₀,   ∫e_k = ∫e_(k−1) + e_k·Ts  (∫e_0 = 0),   s₀ = (c e + ė)_0   (s_0 = 0)   (rad/s)
    τ_k  = M̂(q)(q̈_d + c ė + k e + ζ s + μ sw(s)) + ĥ(q, q̇) − d̂_k,   τ̄ = clamp(τ, ± the torque limits)    (N·m)
    y_k  = M̂(q_k)⁻¹ (ĥ_k − τ̄_k − d̂_k)                                                           (rad/s²)
    ξ_k  = ξ_(k−1) + Ts/2 · (y_(k−1) + M̂(q_k)⁻¹ (ĥ_k − τ̄_(k−1) − d̂_(k−1))),   ξ_0 = −q̇_0            (rad/s)
    d̂_k  = X (ξ_k + q̇_k)                                                                         (N·m)

with ĥ = Ĉ q̇ + Ĝ and sw = sign (the default) or sat(s/φ) (built as (μ/φ)·clamp(s, ±φ)). This is the baseline's
trapezoidal observer update z_k = z_(k−1) + Ts/2 · X (…) with its state z = X ξ: in ξ = X⁻¹ z the constant
matrix X multiplies once per sample instead of twice (z and X q̇), and d̂_0 = X (−q̇_0 + q̇_0) = 0 as in the
baseline. Both solves of a sample use the factorisation of M̂(q_k); the second, y_k, is needed only by the next
sample's trapezoid, so the factors L_k, r_k and the right-hand side b_k = ĥ_k − τ̄_k − d̂_k are held in registers
and y_k is solved at the start of sample k + 1, beside the model's terms of that sample, off the path to τ̄ (the
same integer operations on the same integers as solving it at sample k: the design's latency drops by the solve's
depth). ``observer=False`` (the baseline's ablation) builds the ISMC alone (d̂ = 0).

Registers (``state`` nodes): ``first`` (the first-sample flag), ``sig{j}`` (σ = k ∫e − s₀, the sliding surface's
integral part: σ_0 = −(c e + ė)_0, then σ_k = σ_(k−1) + k·Ts·e_k, so s = c e + ė + σ; one register instead of ∫e
and s₀, and no register that stays 0 when the run starts on the reference), ``xi{j}`` (ξ, the observer state),
``pp{j}`` (τ̄_(k−1) + d̂_(k−1)), and sample k−1's factors and right-hand side ``Lp{i}_{j}`` (L), ``rp{j}`` (the
reciprocals of the pivots that vary with q), ``bp{j}`` (b), from which y_(k−1) is solved.

The solves, without a division op: M̂ = L D Lᵀ (L unit lower triangular, D diagonal; M̂ is symmetric positive
definite), column by column::

    W_ij = M̂_ij − Σ_(m<j) W_im L_jm   (i > j),   D_j = M̂_jj − Σ_(m<j) W_jm² r_m,   L_ij = W_ij r_j,   r_j ≈ 1/D_j

then M̂ v = b by forward substitution L u = b, u_i·r_i, and back substitution Lᵀ v = u·r. The structural zeros of
M̂ (zero entries of the sympy model) and their fill-in pattern are followed, so no product by a known zero is
built. A pivot that does not depend on q (a constant entry with no coupling to earlier joints) has the constant
reciprocal 1/D_j.

The reciprocals: Newton–Raphson for 1/d from the constant start x₀ = 2/(d_lo + d_hi)::

    x ← x + x·(1 − d x)

which is x(2 − d x) written so that the correction x·(1 − d x) gets its own fixed-point format (1 − d x shrinks
to the quantisation level while x stays near 1/d); the first iterate is x₁ = 2x₀ − x₀²·d. With e = 1 − d x,
one step maps e to e², so for every pivot d in [d_lo, d_hi]::

    |1 − d x_K| ≤ ρ^(2^K),   ρ = (d_hi − d_lo) / (d_hi + d_lo) = (κ − 1)/(κ + 1),   κ = d_hi / d_lo

(attained at d = d_lo; the iterates approach 1/d from below). K is the smallest number of iterations with
ρ^(2^K) ≤ ``tolerance`` (default :data:`RECIPROCAL_TOLERANCE` = 2⁻¹⁸: below the resolution of the 18-bit
reciprocal, whose LSB is ≥ 2⁻¹⁷ of its full scale 1/d_lo). Only e₁ = 1 − d x₁ is measured; e_(k+1) = e_k² is
then one product beside x's own step (the same value in exact arithmetic, as in Goldschmidt's division), so each
step after the first adds two operations to the pivot's chain, not four.

The factorisation is one long chain through every pivot's reciprocal, so the start is made better where that
shortens it: the range is cut into S segments of equal ratio κ^(1/S) (:attr:`Reciprocal.segments`, S ≤
:data:`MAX_SEGMENTS`, chosen for the shortest chain, then the fewest segments), and the segment's 2c and c²
(c = 2/(b_s + b_(s+1))) are v₀ + Σ_s [d ≥ b_s](v_s − v_(s−1)): one select per boundary, a balanced sum tree. ρ is
then the segment's, (κ^(1/S) − 1)/(κ^(1/S) + 1). With one segment x₁ and the last iterate are clamped to
[1/d_hi, 1/d_lo] (the clamp only moves x toward 1/d, and keeps the result inside whatever the pivot); with
segments every iterate stays inside that interval by itself (after the first step e ≥ 0, and x rises toward
1/d), which is its format (:func:`format_overrides`), and no clamp is built.

[d_lo, d_hi] of each pivot (:func:`pivot_bounds`): the pivots D_j(q) of the numeric nominal model (np.linalg
Cholesky, D_j = L_jj²) on uniformly sampled poses (full turns [−π, π] per joint when M̂ depends on the angles
only through sin/cos of integer combinations, as for the PUMA 560 and the P-Rob; otherwise the joint limits), the
extreme samples polished by a local optimiser (L-BFGS-B), then widened by :data:`PIVOT_MARGIN` of the range and
:data:`PIVOT_FLOOR` of the value. Every pose's pivots lie inside (tested on an independent sample).

M̂, Ĉ q̇ and Ĝ are the controller's model (all joints): ``model="paper"``, the seed paper's closed form lowered as in
:mod:`armbench.hdl.frontends.smc_full`, or ``model="plant"``, the URDF model of the PyBullet plant lowered by
:mod:`armbench.hdl.frontends.plant_model` (M̂ and ĥ from one program; its M̂ is dense on both robots, so the
factorisation has no structural zeros to follow; its pivots are sampled on that model).

Inputs ``q_d{i}``, ``qd_d{i}``, ``qdd_d{i}``, ``q{i}``, ``qd{i}``; outputs ``tau{i}`` (N·m), the clamped torque
(what the drives deliver).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from armbench.envs.dynamics import check_controller_model
from armbench.hdl.dag import Dag
from armbench.hdl.fixed import FixedFormat

from . import pid, smc_full
from .smc_cf import SAMPLE_TIME

#: target relative error of every reciprocal, |1 − d·r| (2⁻¹⁸: half an LSB of an 18-bit signal at full scale)
RECIPROCAL_TOLERANCE = 2.0**-18
#: widening of a sampled pivot range, as a fraction of the range (each side)
PIVOT_MARGIN = 0.02
#: and as a fraction of the pivot value (each side): a pivot that hardly varies still gets a non-empty interval
PIVOT_FLOOR = 1e-6
#: poses sampled for the pivot ranges
PIVOT_SAMPLES = 20_000
#: bits of the observer state ξ and of the surface integrals σ (state and next value): their increments are
#: ~10⁻³ of their range and below
OBSERVER_WIDTH = pid.INTEGRAL_WIDTH


#: the most segments of a reciprocal's piecewise-constant start (a select tree of depth log2 of it)
MAX_SEGMENTS = 16


@dataclasses.dataclass(frozen=True)
class Reciprocal:
    """How r_j ≈ 1/D_j is computed for pivot ``pivot`` (1-based) with range [``d_lo``, ``d_hi``] (kg·m²):
    ``constant`` (D_j does not depend on q: r = 1/d_lo exactly), or ``iterations`` Newton steps from ``start``
    (1/(kg·m²); with ``segments`` > 1 the start of the segment d lies in instead, module docstring), the first
    (with one segment) and the last clamped to [1/d_hi, 1/d_lo]; ``bound`` is the guaranteed |1 − d·r| for d in
    the range."""

    pivot: int
    constant: bool
    d_lo: float
    d_hi: float
    start: float
    iterations: int
    bound: float
    segments: int = 1

    def rho(self) -> float:
        """ρ of one segment: (κ_s − 1)/(κ_s + 1), κ_s = (d_hi/d_lo)^(1/segments); |1 − d·x₀| ≤ ρ."""
        kappa = (self.d_hi / self.d_lo) ** (1.0 / self.segments)
        return (kappa - 1.0) / (kappa + 1.0)

    def boundaries(self) -> np.ndarray:
        """The segments' boundaries d_lo·κ^(s/S), s = 0..S (kg·m²): equal ratios, so every segment has the same ρ."""
        s = np.arange(self.segments + 1) / self.segments
        return self.d_lo * (self.d_hi / self.d_lo) ** s

    def starts(self) -> np.ndarray:
        """Each segment's start 2/(b_s + b_(s+1)), 1/(kg·m²)."""
        b = self.boundaries()
        return 2.0 / (b[:-1] + b[1:])


def reciprocal_depth(segments: int, iterations: int) -> int:
    """Operations from the pivot to its reciprocal (:func:`reciprocal`; a clamp counts two): x₁, then 4 for the
    first further step (1 − d·x₁ and x + x·e) and 2 for each later one (e squared beside it)."""
    steps = 0 if iterations < 2 else 4 + 2 * (iterations - 2)
    if segments == 1:
        return 4 + steps + (2 if iterations >= 2 else 0)
    return 3 + int(math.log2(segments)) + steps


def newton_iterations(d_lo: float, d_hi: float, tolerance: float = RECIPROCAL_TOLERANCE) -> tuple[int, float]:
    """(K, ρ^(2^K)): the fewest Newton steps from x₀ = 2/(d_lo + d_hi) after which |1 − d·x| ≤ ``tolerance`` for
    every d in [d_lo, d_hi] (module docstring), and that bound.

    :raises ValueError: not 0 < d_lo ≤ d_hi (finite), or ``tolerance`` not in (0, 1)."""
    if not (np.isfinite(d_lo) and np.isfinite(d_hi) and 0.0 < d_lo <= d_hi):
        raise ValueError(f"pivot range must satisfy 0 < d_lo <= d_hi (finite), got [{d_lo!r}, {d_hi!r}]")
    if not (isinstance(tolerance, float | int) and 0.0 < tolerance < 1.0):
        raise ValueError(f"tolerance must be a relative error in (0, 1), got {tolerance!r}")
    rho = (d_hi - d_lo) / (d_hi + d_lo)
    k, bound = 0, rho
    while bound > tolerance:
        k += 1
        bound = rho ** (2**k)
    return k, bound


def _trig_periodic(exprs: Sequence[sp.Expr], q: Sequence[sp.Symbol]) -> bool:
    """Whether ``exprs`` depend on ``q`` only through sin/cos of integer combinations of q (2π-periodic)."""
    qs = set(q)
    for e in exprs:
        trig = e.atoms(sp.sin, sp.cos)
        for f in trig:
            arg = sp.expand(f.args[0])
            rest = arg - sum(arg.coeff(s) * s for s in q)
            if rest.free_symbols & qs or not all(arg.coeff(s).is_integer for s in q):
                return False
        if e.xreplace({f: sp.Integer(1) for f in trig}).free_symbols & qs:
            return False
    return True


def _pivots(model, q: np.ndarray) -> np.ndarray:
    """LDLᵀ pivots D_j = L_jj² of the Cholesky factor of M̂(q) (kg·m²), shape q.shape."""
    chol = np.linalg.cholesky(np.asarray(model.mass_matrix(q), dtype=np.float64))
    return np.einsum("...ii->...i", chol) ** 2


def _mass_structure(robot: str, trig: str, model: str) -> tuple[int, set[tuple[int, int]], list[float | None],
                                                                  bool]:
    """(n, M̂'s structurally nonzero entries (i, j) below the diagonal, each diagonal entry's value if constant
    (else None), whether M̂ depends on q only through sin/cos of integer combinations of q) of ``model``."""
    if check_controller_model(model) == "plant":
        from .plant_model import plant_mass_pattern

        pattern = plant_mass_pattern(robot)
        n = max(i for i, _ in pattern) + 1
        # a serial chain of revolute joints: M̂ depends on q only through cos q_i, sin q_i
        return n, {ij for ij in pattern if ij[0] > ij[1]}, [pattern.get((j, j)) for j in range(n)], True
    q_sym, _, m_sym, _, _ = smc_full._model_expressions(robot, trig)
    n = m_sym.shape[0]
    nz = {(i, j) for i in range(n) for j in range(i) if m_sym[i, j] != 0}
    diag = [float(m_sym[j, j]) if m_sym[j, j].is_Number else None for j in range(n)]
    return n, nz, diag, _trig_periodic(list(m_sym), q_sym)


@functools.lru_cache(maxsize=8)
def pivot_bounds(robot: str, trig: str = "products", samples: int = PIVOT_SAMPLES,
                 seed: int = 0, model: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """(d_lo, d_hi) per LDLᵀ pivot of ``robot``'s nominal M̂(q) of ``model``, kg·m² (module docstring: sampled,
    polished, widened); read-only arrays."""
    from scipy.optimize import minimize

    if not (isinstance(samples, int) and samples >= 16):
        raise ValueError(f"samples must be an int >= 16 (poses), got {samples!r}")
    n, _, _, periodic = _mass_structure(robot, trig, model)
    model = smc_full.nominal_model(robot, model)
    if periodic:
        low, high = np.full(n, -math.pi), np.full(n, math.pi)
    else:
        low = np.asarray(model.limits.position_low, dtype=np.float64)
        high = np.asarray(model.limits.position_high, dtype=np.float64)
    rng = np.random.default_rng(seed)
    poses = rng.uniform(low, high, (samples, n))
    d = _pivots(model, poses)
    lo, hi = d.min(axis=0), d.max(axis=0)
    box = list(zip(low, high, strict=True))
    for j in range(n):
        if hi[j] - lo[j] <= PIVOT_FLOOR * hi[j]:
            continue  # (numerically) constant: the floor below covers it
        for sign in (1.0, -1.0):
            for start in poses[np.argsort(sign * d[:, j])[:3]]:
                res = minimize(lambda x, j=j, sign=sign: sign * float(_pivots(model, x)[j]), start,
                               method="L-BFGS-B", bounds=box)
                v = float(_pivots(model, np.clip(res.x, low, high))[j])
                lo[j], hi[j] = min(lo[j], v), max(hi[j], v)
    span = hi - lo
    lo, hi = lo - PIVOT_MARGIN * span - PIVOT_FLOOR * lo, hi + PIVOT_MARGIN * span + PIVOT_FLOOR * hi
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


def _fill_pattern(n: int, nonzero: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """(i, j), i > j, of the structurally nonzero entries of L in M̂ = L D Lᵀ (M̂'s nonzeros ``nonzero`` below the
    diagonal, and their fill-in)."""
    nz = set(nonzero)
    for j in range(n):
        for i in range(j + 1, n):
            if any((i, m) in nz and (j, m) in nz for m in range(j)):
                nz.add((i, j))
    return nz


def factor_pattern(robot: str = "puma560", trig: str = "products", model: str = "paper") -> set[tuple[int, int]]:
    """(i, j), i > j, of the structurally nonzero entries of L in ``robot``'s M̂ = L D Lᵀ of ``model``."""
    n, nonzero, _, _ = _mass_structure(robot, trig, model)
    return _fill_pattern(n, nonzero)


def reciprocal_plan(robot: str = "puma560", trig: str = "products",
                    tolerance: float = RECIPROCAL_TOLERANCE, model: str = "paper") -> list[Reciprocal]:
    """How each pivot's reciprocal is built for ``robot``'s ``model`` (module docstring), pivot 1..n."""
    n, _, diag, _ = _mass_structure(robot, trig, model)
    pattern = factor_pattern(robot, trig, model)
    lo, hi = pivot_bounds(robot, trig, model=model)
    plan = []
    for j in range(n):
        if diag[j] is not None and not any((j, m) in pattern for m in range(j)):
            value = diag[j]
            plan.append(Reciprocal(j + 1, True, value, value, 1.0 / value, 0, 0.0))
            continue
        d_lo, d_hi = float(lo[j]), float(hi[j])
        k, bound = newton_iterations(d_lo, d_hi, tolerance)
        best = (reciprocal_depth(1, k) if k else 0, 1, k, bound)
        segments = 2
        while k and segments <= MAX_SEGMENTS:  # the fewest segments of the shortest chain
            ks, bs = newton_iterations(1.0, (d_hi / d_lo) ** (1.0 / segments), tolerance)
            if ks >= 1 and reciprocal_depth(segments, ks) < best[0]:
                best = (reciprocal_depth(segments, ks), segments, ks, bs)
            segments *= 2
        _, segments, k, bound = best
        plan.append(Reciprocal(j + 1, False, d_lo, d_hi, 2.0 / (d_lo + d_hi), k, bound, segments))
    return plan


def reciprocal(dag: Dag, d: int, rec: Reciprocal, label: str) -> int:
    """Node of r ≈ 1/d (the pivot node ``d``) by ``rec``'s Newton steps, the first and the last clamped (module
    docstring), labelled ``label`` (the iterates ``{label}_x{k}``, the residuals ``{label}_e{k}``); a constant node
    (unlabelled) for a constant pivot or no step."""
    if rec.constant:
        return dag.const(1.0 / rec.d_lo)
    c, lo, hi = rec.start, 1.0 / rec.d_hi, 1.0 / rec.d_lo
    if rec.iterations == 0:
        return dag.const(c)
    if rec.segments == 1:
        x = dag.clamp(dag.sub(dag.const(2.0 * c), dag.mul(d, dag.const(c * c))), lo, hi)
    else:  # the segment's 2c and c² as v_0 + Σ_s [d ≥ b_s]·(v_s − v_(s−1)): one select per step, a sum tree
        b, starts = rec.boundaries(), rec.starts()
        above = [dag.set_label(dag.sub(d, dag.const(float(b[s]))), f"{label}_b{s}") for s in range(1, rec.segments)]
        zero = dag.const(0.0)

        def steps(values: np.ndarray, name: str) -> int:
            level = [dag.const(float(values[0]))]
            for s, cmp in enumerate(above, start=1):
                step = dag.const(float(values[s] - values[s - 1]))
                level.append(dag.set_label(dag.select(cmp, step, zero), f"{label}_{name}g{s}"))
            return balanced_sum(dag, level, f"{label}_{name}s")

        x = dag.sub(steps(2.0 * starts, "c"), dag.mul(d, steps(starts * starts, "q")))
    err = None
    for k in range(1, rec.iterations):
        dag.set_label(x, f"{label}_x{k}")
        # e_k = 1 − d·x_k, measured once; then e_(k+1) = e_k² (exact for Newton's step), beside x's own step
        err = dag.sub(dag.const(1.0), dag.mul(d, x)) if err is None else dag.mul(err, err)
        dag.set_label(err, f"{label}_e{k}")
        x = dag.add(x, dag.mul(x, err))
    if rec.segments == 1 and rec.iterations >= 2:  # a segmented start's iterates stay in range by themselves
        x = dag.clamp(x, lo, hi)
    return dag.set_label(x, label)


def balanced_sum(dag: Dag, nodes: Sequence[int], prefix: str) -> int:
    """Σ ``nodes`` as a balanced tree of adds (depth ⌈log2 n⌉ for operands ready together), the k-th add
    labelled ``{prefix}{k}``."""
    level, k = list(nodes), 0
    while len(level) > 1:
        pairs = []
        for u, v in zip(level[0::2], level[1::2], strict=False):
            k += 1
            pairs.append(dag.set_label(dag.add(u, v), f"{prefix}{k}"))
        level = pairs + ([level[-1]] if len(level) % 2 else [])
    return level[0]


def ldl_factor(dag: Dag, m: Mapping[tuple[int, int], int], n: int, pattern: set[tuple[int, int]],
               plan: Sequence[Reciprocal]) -> tuple[dict[tuple[int, int], int], list[int]]:
    """(L's entries (i, j) → node for i > j in ``pattern``, the reciprocals r_j of the pivots) of M̂ = L D Lᵀ.

    :param m: M̂'s lower triangle (i ≥ j) → node; a missing entry is a structural zero."""
    w: dict[tuple[int, int], int] = {}
    lower: dict[tuple[int, int], int] = {}
    r: list[int] = []

    def reduced(i: int, j: int) -> int | None:
        """M̂_ij − Σ_(m<j) W_im L_jm, None for a structural zero; a pivot (i = j) as M̂_jj − Σ_(m<j) W_jm² r_m, whose
        last term waits for r_m by one product, not two (L_jm = W_jm r_m first)."""
        acc = m.get((i, j))
        for k in range(j):
            if (i, k) in w and (j, k) in lower:
                p = dag.mul(dag.mul(w[(j, k)], w[(j, k)]), r[k]) if i == j else dag.mul(w[(i, k)], lower[(j, k)])
                acc = dag.neg(p) if acc is None else dag.sub(acc, p)
        return acc

    for j in range(n):
        d = reduced(j, j)
        if d is None:
            raise ValueError(f"M̂ has a structural zero on its diagonal at joint {j + 1}: not positive definite")
        d = dag.set_label(d, f"piv{j + 1}")
        r.append(reciprocal(dag, d, plan[j], f"rcp{j + 1}"))
        for i in range(j + 1, n):
            if (i, j) in pattern:
                wij = reduced(i, j)
                if wij is None:  # pragma: no cover - the pattern holds exactly the entries reduced() builds
                    raise AssertionError((i, j))
                w[(i, j)] = wij
                lower[(i, j)] = dag.set_label(dag.mul(wij, r[j]), f"L{i + 1}_{j + 1}")
    return lower, r


def ldl_solve(dag: Dag, lower: Mapping[tuple[int, int], int], r: Sequence[int], b: Sequence[int]) -> list[int]:
    """Nodes of v with M̂ v = b, from the factors of :func:`ldl_factor` (units of b over kg·m²)."""
    n = len(r)
    u: list[int] = []
    for i in range(n):  # L u = b
        acc = b[i]
        for k in range(i):
            if (i, k) in lower:
                acc = dag.sub(acc, dag.mul(lower[(i, k)], u[k]))
        u.append(acc)
    v: list[int | None] = [None] * n
    for i in range(n - 1, -1, -1):  # Lᵀ v = D⁻¹ u; the term of the latest v_k (k = i + 1) last: the chain's end
        acc = dag.mul(u[i], r[i])
        for k in range(n - 1, i, -1):
            if (k, i) in lower:
                acc = dag.sub(acc, dag.mul(lower[(k, i)], v[k]))
        v[i] = acc
    return [x for x in v if x is not None]


def model_terms(dag: Dag, robot: str, trig: str, q_nodes: Sequence[int], qd_nodes: Sequence[int],
                model: str = "paper") -> tuple[dict[tuple[int, int], int], list[int]]:
    """(M̂'s lower triangle (i ≥ j, structural zeros absent) → node in kg·m², ĥ = Ĉ q̇ + Ĝ per joint in N·m) of
    ``robot``'s nominal ``model``: the closed form lowered as :mod:`~armbench.hdl.frontends.smc_full` lowers it
    (one cse), or the plant's program (:func:`~armbench.hdl.frontends.plant_model.plant_terms`)."""
    if check_controller_model(model) == "plant":
        from .plant_model import plant_terms

        m_nodes, h = plant_terms(dag, robot, q_nodes, qd_nodes)
        return m_nodes, [x if dag.nodes[x].op == "const" else dag.set_label(x, f"h{i + 1}") for i, x in enumerate(h)]
    q, qd, m_sym, terms, g_sym = smc_full._model_expressions(robot, trig)
    n = len(q)
    low = smc_full._Lowering(dag, {**dict(zip(q, q_nodes, strict=True)), **dict(zip(qd, qd_nodes, strict=True))})
    shared = low.dag
    flat = [(i, j) for i in range(n) for j in range(i + 1) if m_sym[i, j] != 0]
    exprs = [m_sym[i, j] for i, j in flat] + [c for _, _, cs in terms for c in cs] + list(g_sym)
    nodes = low.lower_all(exprs)
    m_nodes = dict(zip(flat, nodes[: len(flat)], strict=True))
    pos = len(flat)
    narrow: dict[int, int] = {}  # q̇_j narrowed (cast) for the multipliers, as smc_full does
    products: dict[tuple[int, int], int] = {}
    h_parts: list[list[int]] = [[] for _ in range(n)]
    for _, (j, k), cs in terms:
        for m in (j, k):
            if m not in narrow:
                narrow[m] = dag.set_label(dag.cast(qd_nodes[m]), f"qd{m + 1}_n")
        products[(j, k)] = shared.mul(narrow[j], narrow[k])
        for i in range(n):
            if cs[i] != 0:
                h_parts[i].append(shared.mul(nodes[pos + i], products[(j, k)]))
        pos += n
    h = []
    for i in range(n):
        if g_sym[i] != 0:
            h_parts[i].append(nodes[pos + i])
        if not h_parts[i]:
            h.append(dag.const(0.0))  # shared: not labelled
            continue
        acc = h_parts[i][0]
        for p in h_parts[i][1:]:
            acc = shared.add(acc, p)
        h.append(acc if dag.nodes[acc].op == "const" else dag.set_label(acc, f"h{i + 1}"))
    return m_nodes, h


def _matvec(dag: Dag, m: Mapping[tuple[int, int], int], v: Sequence[int], n: int) -> list[int]:
    """M̂ v with the symmetric M̂ given by its lower triangle ``m``."""
    out = []
    for i in range(n):
        parts = [dag.mul(m[(max(i, j), min(i, j))], v[j]) for j in range(n) if (max(i, j), min(i, j)) in m]
        acc = parts[0]
        for p in parts[1:]:
            acc = dag.add(acc, p)
        out.append(acc)
    return out


def build_dag(robot: str = "puma560", gains: Mapping[str, Any] | None = None, joints: int = 6,
              trig: str = "products", model: str = "paper", ts: float = SAMPLE_TIME,
              tolerance: float = RECIPROCAL_TOLERANCE) -> Dag:
    """The "dob-ismc" law of ``robot`` (module docstring) as a :class:`Dag`.

    :param gains: overrides of the default "dob-ismc" gains (``c``, ``k``, ``zeta``, ``mu``, ``switching``,
        ``phi``, ``omega_o``, ``observer_pose``, ``observer``; gains.yaml).
    :param joints: must be the robot's number of joints (the model couples them all).
    :param trig: the lowering of the paper model (:data:`armbench.hdl.frontends.smc_full.TRIG_FORMS`).
    :param model: the controller's model, "plant" or "paper" (module docstring).
    :param ts: the control period, s (the integral's and the observer's step).
    :param tolerance: the reciprocals' relative error bound (:func:`newton_iterations`).
    """
    from armbench.baselines import make_controller
    from armbench.core.errors import is_finite_real

    if not (is_finite_real(ts) and ts > 0):
        raise ValueError(f"dob-ismc: ts must be the control period in s (a finite number > 0), got {ts!r}")
    if not (is_finite_real(tolerance) and 0.0 < tolerance < 1.0):
        raise ValueError(f"dob-ismc: tolerance must be a relative error in (0, 1), got {tolerance!r}")
    robot_model = smc_full.nominal_model(robot, model)
    n = smc_full._check_joints(robot_model, joints)
    ctrl = make_controller("dob-ismc", robot_model, **dict(gains or {}))
    limit = np.asarray(robot_model.limits.torque, dtype=np.float64)
    switching = ctrl.switch.kind
    dag = Dag(f"dob_ismc_{robot}" + smc_full.model_suffix(model) + ("" if switching == "sign" else f"_{switching}")
              + ("" if ctrl.use_observer else "_noobs"))
    x = smc_full._declare_inputs(dag, n)
    scale = smc_full._scale
    first = pid.first_sample_flag(dag)
    sig_reg = [dag.set_label(dag.state(0.0), f"sig{i + 1}") for i in range(n)]
    # the sliding variable and the ISMC's acceleration command
    acc = []
    for i in range(n):
        j = i + 1
        e = dag.set_label(dag.sub(x["q_d"][i], x["q"][i]), f"e{j}")
        ed = dag.set_label(dag.sub(x["qd_d"][i], x["qd"][i]), f"ed{j}")
        ce_ed = dag.add(scale(dag, e, float(ctrl.c[i])), ed)
        # σ = k ∫e − s₀: −(c e + ė) at the first sample, so that s(0) = 0 (eq 77), then + k·Ts·e per sample
        step = dag.set_label(dag.add(sig_reg[i], dag.mul(e, dag.const(float(ctrl.k[i]) * float(ts)))),
                             f"sig_step{j}")
        sig = dag.set_label(dag.select(first, step, dag.neg(ce_ed)), f"sig_now{j}")
        dag.set_next(sig_reg[i], sig)
        s = dag.set_label(dag.add(ce_ed, dag.set_label(dag.cast(sig), f"sig{j}_n")), f"s{j}")
        if switching == "sign":
            sw = scale(dag, dag.sign(s), float(ctrl.mu[i]))
        else:
            phi = float(ctrl.switch.phi[i])
            sw = scale(dag, dag.clamp(s, -phi, phi), float(ctrl.mu[i]) / phi)
        a = dag.add(dag.add(x["qdd_d"][i], scale(dag, ed, float(ctrl.c[i]))), scale(dag, e, float(ctrl.k[i])))
        a = dag.add(dag.add(a, scale(dag, s, float(ctrl.zeta[i]))), sw)
        acc.append(dag.set_label(a, f"acc{j}"))
    m_nodes, h = model_terms(dag, robot, trig, x["q"], x["qd"], model)
    tau_model = [dag.add(t, h[i]) for i, t in enumerate(_matvec(dag, m_nodes, acc, n))]
    if not ctrl.use_observer:
        for i in range(n):
            dag.output(f"tau{i + 1}", dag.set_label(dag.clamp(tau_model[i], -limit[i], limit[i]), f"tau_clamp{i + 1}"))
        return dag
    # the observer
    xi_reg = [dag.set_label(dag.state(0.0), f"xi{i + 1}") for i in range(n)]
    pp_reg = [dag.set_label(dag.state(0.0), f"pp{i + 1}") for i in range(n)]
    plan = reciprocal_plan(robot, trig, tolerance, model)
    pattern = factor_pattern(robot, trig, model)
    # y_(k−1) from sample k−1's factors and right-hand side (registers; all 0 after reset, so y = 0 there, unused)
    lower_p = {ij: dag.set_label(dag.state(0.0), f"Lp{ij[0] + 1}_{ij[1] + 1}") for ij in sorted(pattern)}
    r_p = [dag.const(1.0 / rec.d_lo) if rec.constant else dag.set_label(dag.state(0.0), f"rp{rec.pivot}")
           for rec in plan]
    b_p = [dag.set_label(dag.state(0.0), f"bp{i + 1}") for i in range(n)]
    y_prev = [dag.set_label(y, f"y{i + 1}") for i, y in enumerate(ldl_solve(dag, lower_p, r_p, b_p))]
    lower, r = ldl_factor(dag, m_nodes, n, pattern, plan)
    y_now = ldl_solve(dag, lower, r, [dag.sub(h[i], pp_reg[i]) for i in range(n)])
    half = dag.const(0.5 * float(ts))
    steps = []
    for i in range(n):
        steps.append(dag.set_label(dag.add(xi_reg[i], dag.mul(dag.add(y_prev[i], y_now[i]), half)),
                                   f"xi_step{i + 1}"))
        dag.set_next(xi_reg[i], dag.set_label(dag.select(first, steps[i], dag.neg(x["qd"][i])), f"xi_now{i + 1}"))
    # u = ξ + q̇ = X⁻¹ d̂ (rad/s): step + q̇, or 0 at the first sample (ξ_0 = −q̇_0), a select with a 0 branch (one
    # op) beside ξ's own select, not after it
    zero = dag.const(0.0)
    u = [dag.set_label(dag.select(first, dag.set_label(dag.add(step, x["qd"][i]), f"u{i + 1}_p1"), zero),
                       f"u{i + 1}") for i, step in enumerate(steps)]
    xm = np.asarray(ctrl.observer.x, dtype=np.float64)
    d_hat = []
    for i in range(n):
        # a balanced tree of partial sums (the products are ready together): depth ⌈log2 n⌉, not n − 1
        level = [dag.mul(u[j], dag.const(float(xm[i, j]))) for j in range(n) if xm[i, j] != 0.0]
        d_hat.append(dag.set_label(balanced_sum(dag, level, f"dhat{i + 1}_p"), f"dhat{i + 1}"))
    tau_bar = []
    for i in range(n):
        t = dag.set_label(dag.clamp(dag.sub(tau_model[i], d_hat[i]), -limit[i], limit[i]), f"tau_clamp{i + 1}")
        tau_bar.append(t)
        dag.output(f"tau{i + 1}", t)
    p_next = [dag.set_label(dag.add(tau_bar[i], d_hat[i]), f"pp_next{i + 1}") for i in range(n)]
    for i in range(n):
        dag.set_next(pp_reg[i], p_next[i])
        # b = ĥ − τ̄ − d̂ as (ĥ − d̂) − τ̄: one operation after the clamp, not two
        h_minus_dhat = dag.set_label(dag.sub(h[i], d_hat[i]), f"hd{i + 1}")
        dag.set_next(b_p[i], dag.set_label(dag.sub(h_minus_dhat, tau_bar[i]), f"b{i + 1}"))
    for ij, reg in lower_p.items():
        dag.set_next(reg, lower[ij])
    for rec, reg, now in zip(plan, r_p, r, strict=True):
        if not rec.constant:
            dag.set_next(reg, now)
    return dag


def header_parameters(robot: str = "puma560", joints: int = 6, trig: str = "products",
                      tolerance: float = RECIPROCAL_TOLERANCE, model: str = "paper") -> dict[str, Any]:
    """The generated header's parameters: controller, robot, joints, model, solve and reciprocal plan."""
    plan = []
    for rec in reciprocal_plan(robot, trig, tolerance, model):
        if rec.constant:
            plan.append(f"1/D{rec.pivot} = {1.0 / rec.d_lo:.6g} (constant pivot)")
        else:
            plan.append(f"1/D{rec.pivot}: D in [{rec.d_lo:.6g}, {rec.d_hi:.6g}] kg·m², {rec.iterations} Newton "
                        f"steps from {rec.start:.6g}, |1 - D·r| <= {rec.bound:.2e}")
    return {"controller": "dob-ismc", "robot": robot, "joints": joints,
            "model": smc_full.model_description(model),
            "solve": "M̂⁻¹ b by LDLᵀ (unit L, pivots D), two solves per sample on one factorisation",
            "reciprocals": plan,
            "states": f"σ = k∫e − s(0) and the observer state ξ = X⁻¹z in {OBSERVER_WIDTH}-bit registers, "
                      f"Ts = {SAMPLE_TIME:g} s"}


def observer_bounds(robot: str = "puma560", gains: Mapping[str, Any] | None = None, model: str = "paper"
                    ) -> dict[str, np.ndarray]:
    """Per-joint magnitude bounds of the observer's signals, from the design range |d̂_i| ≤ τ_lim,i (a disturbance
    beyond the drives' limits cannot be compensated): ``"u"`` = Σ_i |X⁻¹|_ji τ_lim,i (u = X⁻¹ d̂, rad/s),
    ``"dhat"`` = Σ_j |X_ij| u_j (every partial sum of X u, N·m), ``"xi"`` = u + the velocity limit (ξ = u − q̇,
    rad/s)."""
    from armbench.baselines import make_controller

    robot_model = smc_full.nominal_model(robot, model)
    ctrl = make_controller("dob-ismc", robot_model, **dict(gains or {}))
    xm = np.asarray(ctrl.observer.x, dtype=np.float64)
    limit = np.asarray(robot_model.limits.torque, dtype=np.float64)
    u = np.abs(np.linalg.inv(xm)) @ limit
    return {"u": u, "dhat": np.abs(xm) @ u, "xi": u + np.asarray(robot_model.limits.velocity, dtype=np.float64)}


def format_overrides(dag: Dag, robot: str = "puma560", gains: Mapping[str, Any] | None = None,
                     width: int = 18, state_width: int = OBSERVER_WIDTH, margin_bits: int = 1,
                     model: str = "paper") -> dict[str, FixedFormat | int]:
    """Formats the range-analysis run cannot give (``margin_bits`` added to every bound):

    - the registers σ (``sig{j}``, its step ``sig_step{j}``): ``state_width`` bits;
    - the observer's ξ (``xi{j}``, ``xi_step{j}``: ``state_width`` bits), u (``u{j}``) and d̂ (``dhat{j}`` and its
      partial sums, ``width`` bits) hold :func:`observer_bounds`: on a run without disturbance the estimate stays
      near 0, and formats from that run would saturate it on the first real disturbance;
    - Newton's unclamped iterates (``rcp{j}_x{k}``) hold [1/d_hi, 1/d_lo], where they stay (module docstring), and
      a segmented start's steps and their partial sums (``rcp{j}_cg…``, ``…_cs…``, ``…_qg…``, ``…_qs…``) the
      interval [v_last − v_0, v_0] of its constants v: the logged run sees only the pivots of its poses;
    - Newton's residuals 1 − d·x_k (``rcp{j}_e{k}``) hold their a-priori bound ρ^(2^k) (module docstring) or,
      if larger, κ·2^−(width−3): on the logged run the pivot stays near the middle of its range and the float
      residual far below the fixed-point rounding of x (κ·2^−(width−1)), which would saturate them."""
    from armbench.hdl.ranges import width_format

    for name, w in (("width", width), ("state_width", state_width)):
        if not (isinstance(w, int) and w >= 2):
            raise ValueError(f"{name} must be an int >= 2 (bits), got {w!r}")
    if not (isinstance(margin_bits, int) and margin_bits >= 0):
        raise ValueError(f"margin_bits must be an int >= 0, got {margin_bits!r}")
    labels = set(dag.labels.values())
    out: dict[str, FixedFormat | int] = {lab: state_width for lab in labels if re.fullmatch(r"sig(_step)?\d+", lab)}
    plans = {rec.pivot: rec for rec in reciprocal_plan(robot, model=model)}
    ids = {lab: i for i, lab in dag.labels.items()}
    for lab in labels:
        m = re.fullmatch(r"rcp(\d+)(?:_(x|e|cg|cs|qg|qs)(\d+))?", lab)
        if not m:
            continue
        rec, part = plans[int(m.group(1))], m.group(2)
        if part in (None, "x") and dag.nodes[ids[lab]].op not in ("clamp", "const"):
            # Newton's unclamped iterates: the interval they rise in toward 1/d; the final reciprocal shares its
            # format with its register (rp{j}), which is built first
            key = f"rp{rec.pivot}" if part is None and f"rp{rec.pivot}" in labels else lab
            out[key] = width_format(1.0 / rec.d_hi, 1.0 / rec.d_lo, width, margin_bits)
        elif part == "e":  # Newton's residuals 1 − d·x_k: their a-priori bound, above the fixed-point noise floor
            first = max(rec.rho() ** 2, rec.d_hi / rec.d_lo * 2.0 ** -(width - 3))
            b = first ** (2 ** (int(m.group(3)) - 1))  # e_k = e_1^(2^(k−1))
            out[lab] = width_format(-b, b, width, margin_bits)
        elif part is not None and part != "x":  # a segmented start's steps and their sums: [v_last − v_0, v_0]
            starts = rec.starts()
            values = 2.0 * starts if part[0] == "c" else starts * starts
            out[lab] = width_format(float(values.min() - values.max()), float(values.max()), width, margin_bits)
    if not any(re.fullmatch(r"xi\d+", lab) for lab in labels):
        return out  # no observer
    bounds = observer_bounds(robot, gains, model)
    for lab in labels:
        m = re.fullmatch(r"(xi|xi_step|u|dhat)(\d+)(_p\d+)?", lab)
        if m:
            key = {"xi_step": "xi"}.get(m.group(1), m.group(1))
            b = float(bounds[key][int(m.group(2)) - 1])
            w = state_width if key == "xi" else width
            out[lab] = width_format(-b, b, w, margin_bits)
    for lab in labels:  # ĥ − d̂, the early part of b: exact at d̂'s fraction, whatever the logged run saw of d̂
        m = re.fullmatch(r"hd(\d+)", lab)
        if m:
            b = float(bounds["dhat"][int(m.group(1)) - 1])
            out[lab] = f"exact:{width_format(-b, b, width, margin_bits).frac}"
    return out


__all__ = ["OBSERVER_WIDTH", "PIVOT_FLOOR", "PIVOT_MARGIN", "PIVOT_SAMPLES", "RECIPROCAL_TOLERANCE", "Reciprocal",
           "balanced_sum", "build_dag", "factor_pattern", "format_overrides", "header_parameters", "ldl_factor",
           "ldl_solve", "model_terms", "newton_iterations", "observer_bounds", "pivot_bounds", "reciprocal",
           "reciprocal_plan"]
