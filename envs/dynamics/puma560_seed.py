"""PUMA 560 closed-form model of seeds 000/001 (Armstrong, Khatib & Burdick, ICRA 1986), corrected.

Joint convention (the one the AKB constants are written in, and the one the URDF follows through seed 000's
Table 2 read as standard D-H): at q = 0 the upper arm is horizontal and the forearm points straight up; a
positive q2 lowers the upper arm; G2(0) = g1 + g4 = −36.95 N·m.

What is taken from the seeds and what is derived
------------------------------------------------
- M(q): the printed inertia matrix (seed 000 eqs 35–46, seed 001 Table 1), with the corrections below. It
  depends on q2 and q3 only: the printed model is AKB's with the wrist at q4 = q5 = q6 = 0 folded into constants.
- G(q): the gradient of one potential energy V(q) (below), which reduces to the printed rows at q4 = q5 = 0.
- C(q, q̇): *derived* from M by Christoffel symbols (see :mod:`armbench.envs.dynamics.symbolic`), not
  transcribed; :func:`compare_with_printed_coriolis` lists where the printed b(q), C(q) differ.

Corrections to the printed model (each an OCR/typesetting error, fixed by symmetry or physical consistency)
------------------------------------------------------------------------------------------------------------
1. A11: "… + I21 s23² + 2 + [I5 c2 s23 + …" has a stray "+" between 2 and the bracket, and the bracket is never
   closed. Read as ``2·[I5 c2 s23 + I12 c2 c23 + I15 s23² + I16 c2 s23 + I22 s23 c23]`` (AKB's a11 at q4 = q5 = 0;
   a constant 2 added to an inertia would also make A11 unit-inconsistent).
2. A22: "I12 cos θ2" → ``I12 cos θ3``. A22 is the inertia seen by joint 2, which cannot depend on q2 (rotating
   the whole arm about the joint-2 axis changes nothing it sees); A23 = … + I12 cos θ3 confirms the term.
3. A53 is missing (eq 35 shows A35 alone): M is symmetric, so ``A53 = A35 = I15 + I17``.
4. G: the printed G5 = g5 s23 is not the gradient of any potential together with the printed G2, G3
   (∂G5/∂q2 = g5 c23 ≠ ∂G2/∂q5 = 0), so an unforced simulation would gain or lose energy. We use AKB's full
   g5 term, V5 = −g5 (c23 c5 − s23 c4 s5), whose gradient is G2, G3 += g5 (s23 c5 + c23 c4 s5),
   G4 = −g5 s23 s4 s5, G5 = g5 (c23 s5 + s23 c4 c5): exactly the printed rows at q4 = q5 = 0.
   The other rows are the gradient of V = g1 s2 − g2 c23 − g3 c2 + g4 s23, term by term the printed G2, G3.
5. The printed b(q), C(q) are not used (C comes from M); their own typos are reported by
   :func:`compare_with_printed_coriolis` (for example b112's I15 term has the wrong sign).
6. (comparison only) the printed centrifugal coefficients from "c22" on are labelled one matrix position behind
   eq 61's matrix; they are compared at the position the matrix gives them.

Seed 000's printed forward kinematics (eqs 10–21) carry Pz with the opposite sign of Table 2 read as standard
D-H with z0 up; the gravity constants' signs (g1 < 0 with q2 lowering the arm, g2 < 0 with the forearm up) fix
the reading used here, which is also the one :mod:`armbench.envs.robots` builds the URDF from.

Limits (not in the seeds): joint ranges and peak torques of the real arm (Unimation / Armstrong et al.: ±160°,
−225…45°, −45…225°, −110…170°, ±100°, ±266° in this convention; 97.6, 186.4, 89.4, 24.2, 20.1, 21.3 N·m); joint
speed bounds are armbench's choice (used only to flag divergence and to scale observations).
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from armbench.envs.dynamics.base import JointLimits, Parameter, ParameterSet
from armbench.envs.dynamics.symbolic import LagrangianSpec

# (name, value, ± tolerance) from seed 000 Tables 3–4 (= ../shared/reference/puma560.md), kg·m² and N·m.
INERTIAL_CONSTANTS: tuple[tuple[str, float, float], ...] = (
    ("I1", 1.43, 0.05), ("I2", 1.75, 0.07), ("I3", 1.38, 0.05), ("I4", 0.69, 0.02),
    ("I5", 0.372, 0.031), ("I6", 0.333, 0.016), ("I7", 0.298, 0.029), ("I8", -0.134, 0.014),
    ("I9", 0.0238, 0.012), ("I10", -0.0213, 0.0022), ("I11", -0.0142, 0.0070), ("I12", -0.011, 0.0011),
    ("I13", -0.00379, 0.0009), ("I14", 0.00164, 0.000070), ("I15", 0.00125, 0.0003), ("I16", 0.00124, 0.0003),
    ("I17", 0.000642, 0.0003), ("I18", 0.000431, 0.00013), ("I19", 0.0003, 0.0014), ("I20", -0.000202, 0.0008),
    ("I21", -0.0001, 0.0006), ("I22", -0.000058, 0.000015), ("I23", 0.00004, 0.00002),
    ("Im1", 1.14, 0.27), ("Im2", 4.71, 0.54), ("Im3", 0.827, 0.093), ("Im4", 0.2, 0.016),
    ("Im5", 0.179, 0.014), ("Im6", 0.193, 0.016),
)
GRAVITY_CONSTANTS: tuple[tuple[str, float, float], ...] = (
    ("g1", -37.2, 0.5), ("g2", -8.44, 0.20), ("g3", 1.02, 0.50), ("g4", 0.249, 0.025), ("g5", -0.0282, 0.0056),
)

POSITION_LIMITS_DEG = ((-160.0, 160.0), (-225.0, 45.0), (-45.0, 225.0), (-110.0, 170.0), (-100.0, 100.0),
                       (-266.0, 266.0))
PEAK_TORQUE = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)  # N·m
VELOCITY_LIMIT = (8.0, 10.0, 10.0, 5.0, 5.0, 5.0)  # rad/s, armbench's choice


def default_parameters() -> ParameterSet:
    """The published AKB constants with their ± tolerances."""
    return ParameterSet(
        [Parameter(n, v, t, "kg·m²", "AKB inertial constant") for n, v, t in INERTIAL_CONSTANTS]
        + [Parameter(n, v, t, "N·m", "AKB gravitational constant") for n, v, t in GRAVITY_CONSTANTS]
    )


def default_limits() -> JointLimits:
    lim = np.deg2rad(np.array(POSITION_LIMITS_DEG))
    return JointLimits(lim[:, 0], lim[:, 1], np.array(VELOCITY_LIMIT), np.array(PEAK_TORQUE))


def _trig(q):
    q1, q2, q3, q4, q5, q6 = q
    return dict(
        s2=sp.sin(q2), c2=sp.cos(q2), s3=sp.sin(q3), c3=sp.cos(q3), s23=sp.sin(q2 + q3), c23=sp.cos(q2 + q3),
        c4=sp.cos(q4), s5=sp.sin(q5), c5=sp.cos(q5),
    )


def build_spec() -> LagrangianSpec:
    """The corrected printed model as a :class:`LagrangianSpec`."""
    q = list(sp.symbols("q1:7", real=True))
    names = [n for n, _, _ in INERTIAL_CONSTANTS + GRAVITY_CONSTANTS]
    P = dict(zip(names, sp.symbols(names, real=True), strict=True))
    t = _trig(q)
    s2, c2, s3, c3, s23, c23 = (t[k] for k in ("s2", "c2", "s3", "c3", "s23", "c23"))
    I = P  # noqa: E741 - the seeds' own name for the constants
    A = sp.zeros(6, 6)
    A[0, 0] = (
        I["Im1"] + I["I1"] + I["I3"] * c2**2 + I["I7"] * s23**2 + I["I10"] * s23 * c23 + I["I11"] * s2 * c2
        + I["I21"] * s23**2
        + 2 * (I["I5"] * c2 * s23 + I["I12"] * c2 * c23 + I["I15"] * s23**2 + I["I16"] * c2 * s23
               + I["I22"] * s23 * c23)
    )  # correction 1
    A[0, 1] = I["I4"] * s2 + I["I8"] * c23 + I["I9"] * c2 + I["I13"] * s23 - I["I18"] * c23
    A[0, 2] = I["I8"] * c23 + I["I13"] * s23 - I["I18"] * c23
    A[1, 1] = I["Im2"] + I["I2"] + I["I6"] + 2 * (I["I5"] * s3 + I["I12"] * c3 + I["I15"] + I["I16"] * s3)  # corr. 2
    A[1, 2] = I["I5"] * s3 + I["I6"] + I["I12"] * c3 + I["I16"] * s3 + 2 * I["I15"]
    A[2, 2] = I["Im3"] + I["I6"] + 2 * I["I15"]
    A[2, 4] = I["I15"] + I["I17"]
    A[3, 3] = I["Im4"] + I["I14"]
    A[4, 4] = I["Im5"] + I["I17"]
    A[5, 5] = I["Im6"] + I["I23"]
    for i in range(6):
        for j in range(i):
            A[i, j] = A[j, i]  # eq 46 and correction 3 (A53 = A35)
    c4, s5, c5 = t["c4"], t["s5"], t["c5"]
    V = (
        P["g1"] * s2 - P["g2"] * c23 - P["g3"] * c2 + P["g4"] * s23
        - P["g5"] * (c23 * c5 - s23 * c4 * s5)  # correction 4
    )
    return LagrangianSpec(
        name="PUMA 560, seed 000/001 closed-form model (AKB constants), corrected",
        q=q,
        params=[P[n] for n in names],
        mass_matrix=A,
        potential=V,
    )


def printed_gravity(q_values: np.ndarray, params: ParameterSet) -> np.ndarray:
    """The gravity rows exactly as printed (seed 000 eqs 71–74), for comparison only."""
    q = np.asarray(q_values, dtype=np.float64)
    g1, g2, g3, g4, g5 = (params[k] for k in ("g1", "g2", "g3", "g4", "g5"))
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    s23, c23 = np.sin(q[..., 1] + q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    zero = np.zeros_like(s2)
    G2 = g1 * c2 + g2 * s23 + g3 * s2 + g4 * c23 + g5 * s23
    G3 = g2 * s23 + g4 * c23 + g5 * s23
    G5 = g5 * s23
    return np.stack([zero, G2, G3, zero, G5, zero], -1)


def printed_velocity_terms() -> dict[str, sp.Expr]:
    """The printed Coriolis b(q) and centrifugal C(q) coefficients (seed 000 eqs 47–70), transcribed for the
    comparison only, as functions of q2, q3. Keys: ``b_ijk`` (coefficient of q̇j q̇k in row i) and ``c_ij``
    (coefficient of q̇j² in row i). The printed C matrix has no row 4/6 entries and b225 is used in eq 60
    without a formula (both left out here)."""
    q2, q3 = sp.symbols("q2 q3", real=True)
    I = {n: sp.Symbol(n, real=True) for n, _, _ in INERTIAL_CONSTANTS}  # noqa: E741
    s2, c2, s3, c3 = sp.sin(q2), sp.cos(q2), sp.sin(q3), sp.cos(q3)
    s23, c23 = sp.sin(q2 + q3), sp.cos(q2 + q3)
    s223, c223 = sp.sin(2 * q2 + q3), sp.cos(2 * q2 + q3)
    b = {}
    b["b_112"] = 2 * (-I["I3"] * s2 * c2 + I["I5"] * c223 + I["I7"] * s23 * c23 - I["I12"] * s223
                      - I["I15"] * 2 * s23 * c23 + I["I16"] * c223 + I["I21"] * s23 * c23
                      + I["I22"] * (1 - 2 * s23**2)) + I["I10"] * (1 - 2 * s23**2) + I["I11"] * (1 - 2 * s2**2)
    b["b_113"] = 2 * (I["I5"] * c2 * c23 + I["I7"] * s23 * c23 - I["I12"] * c2 * s23 + I["I15"] * 2 * s23 * c23
                      + I["I16"] * c2 * c23 + I["I21"] * s23 * c23 + I["I22"] * (1 - 2 * s23**2)) \
        + I["I10"] * (1 - 2 * s23**2)
    b["b_115"] = 2 * (-s23 * c23 + I["I15"] * 2 * s23 * c23 + I["I16"] * c2 * c23 + I["I22"] * c23**2)
    b["b_123"] = 2 * (-I["I8"] * s23 + I["I13"] * c23 + I["I18"] * s23)
    b["b_214"] = I["I14"] * s23 + I["I19"] * s23 + 2 * I["I20"] * s23 * (1 - sp.Rational(1, 2))
    b["b_223"] = 2 * (-I["I12"] * s3 + I["I5"] * c3 + I["I16"] * c3)
    b["b_235"] = 2 * (I["I16"] * c3 + I["I22"])
    b["b_314"] = 2 * (I["I20"] * s23 * (1 - sp.Rational(1, 2))) + I["I14"] * s23 + I["I19"] * s23
    b["b_412"] = -(I["I14"] * s23 + I["I19"] * s23 + 2 * I["I20"] * s23 * (1 - sp.Rational(1, 2)))
    b["b_413"] = -2 * (I["I20"] * s23 * (1 - sp.Rational(1, 2))) + I["I14"] * s23 + I["I19"] * s23
    b["b_415"] = -I["I20"] * s23 - I["I17"] * s23
    b["b_514"] = I["I20"] * s23 + I["I17"] * s23
    # The printed centrifugal formulas are labelled c12, c13, c21, c22, c23, c31, c32, c52, but eq 61's matrix has
    # entries C12, C13, C21, C23, C31, C32, C51, C52: from the fourth on, each label is one matrix position behind
    # (a "c22" cannot exist: ∂M22/∂q2 = 0). They are filed here under the matrix position (correction 6).
    c = {}
    c["c_12"] = I["I4"] * c2 - I["I8"] * s23 - I["I9"] * s2 + I["I13"] * c23 + I["I18"] * s23
    c["c_13"] = b["b_123"] / 2
    c["c_21"] = -b["b_112"] / 2
    c["c_23"] = -I["I12"] * s3 + I["I5"] * c3 + I["I16"] * c3  # printed "c22 = 0.5 b223"
    c["c_31"] = -b["b_113"] / 2  # printed "c23 = −0.5 b113"
    c["c_32"] = I["I12"] * s3 - I["I5"] * c3 - I["I16"] * c3  # printed "c31 = −c23"
    c["c_51"] = -b["b_115"] / 2  # printed "c32 = −0.5 b115"
    c["c_52"] = -(I["I16"] * c3 + I["I22"])
    return {**b, **c}


def compare_with_printed_coriolis(n_samples: int = 200, seed: int = 0) -> list[dict]:
    """Compare the Christoffel-derived velocity terms with the printed b(q), C(q) of seed 000.

    For each coefficient (``b_ijk``: of q̇j q̇k, j < k, in row i; ``c_ij``: of q̇j² in row i) that is printed or
    that the derivation finds non-zero, returns a dict with the symbolic ``derived`` and ``printed`` expressions,
    ``max_abs_diff`` (N·m·s²/rad², at nominal constants over random q2, q3 with q4 = q5 = 0) and ``agrees``.
    """
    from armbench.envs.dynamics.symbolic import derive

    derived = derive(build_spec())
    q, qd = derived.spec.q, derived.qd
    velocity_terms = (derived.bias - derived.G).applyfunc(sp.expand)
    at_wrist_zero = {q[3]: 0, q[4]: 0, q[5]: 0}
    ours: dict[str, sp.Expr] = {}
    n = len(q)
    for i in range(n):
        row = velocity_terms[i]
        for j in range(n):
            c = sp.Rational(1, 2) * sp.diff(row, qd[j], 2)
            ours[f"c_{i + 1}{j + 1}"] = sp.simplify(c.subs(at_wrist_zero))
            for k in range(j + 1, n):
                b = sp.diff(row, qd[j], qd[k])
                ours[f"b_{i + 1}{j + 1}{k + 1}"] = sp.simplify(b.subs(at_wrist_zero))
    printed = printed_velocity_terms()
    values = {s: v for s, v in zip(derived.spec.params, default_parameters().array, strict=True)}
    q2, q3 = sp.symbols("q2 q3", real=True)
    rng = np.random.default_rng(seed)
    samples = rng.uniform(-np.pi, np.pi, size=(n_samples, 2))
    rows = []
    for key in sorted(set(printed) | {k for k, v in ours.items() if v != 0}):
        d = ours.get(key, sp.Integer(0))
        p = printed.get(key, sp.Integer(0))
        diff = sp.lambdify((q2, q3), (d - p).subs({sp.Symbol(str(s), real=True): v for s, v in values.items()}))
        err = max(abs(float(diff(a, b))) for a, b in samples)
        rows.append(dict(key=key, derived=d, printed=p if key in printed else None, max_abs_diff=err,
                         agrees=err < 1e-9))
    return rows
