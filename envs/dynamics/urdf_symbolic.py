"""Generated rigid-body dynamics of a robot's URDF: M, C, G, bias, inverse and forward dynamics as straight-line code.

    python -m armbench.envs.dynamics.urdf_symbolic [puma560 prob]   # writes envs/dynamics/_generated_urdf_*.py

What is read from the URDF (``xml.etree``): every joint's ``origin`` (xyz, m; rpy, rad, ``R = Rz(y) Ry(p) Rx(r)``),
``axis`` (unit vector in the joint frame), type and ``limit`` (the movable joints must be the revolute
``joint1..joint6``, in a serial chain), and every link's ``inertial`` (mass, kg; origin xyz/rpy of the
centre-of-mass frame; inertia tensor about the centre of mass, kg·m²). Links attached by fixed joints (the flange,
``ee_link``) are rigidly merged into the moving body they hang on; links fixed to the base add only a constant
potential energy. Gravity (m/s², along −z of the base frame) is :func:`~armbench.envs.dynamics.urdf_model.
robot_gravity`; the rotor inertia is the yaml's (:func:`~armbench.envs.dynamics.urdf_model.rotor_inertia_from_meta`).

Inertia tensors: by default each link's tensor is taken as the PyBullet plant holds it
(:func:`pybullet_inertia_tensors`: principal moments and axes after PyBullet diagonalised the URDF tensor on
loading). PyBullet's Jacobi iteration stops at a relative threshold, so its tensor differs from the URDF's by up to
3e-8 of the link's inertia (link 4 of the PUMA 560; the P-Rob's tensors are diagonal and unchanged), which would
leave ~1e-9 relative on fast motions' torques; with the plant's tensor the generated model agrees with PyBullet to
~1e-15. ``inertia="urdf"`` in :func:`serial_chain` uses the URDF's tensor as written.

Body frames: body i's frame is the frame of joint i rotated by ``q_i`` about the joint axis, re-oriented by a
constant rotation so that the axis is its local z (exact 0/±1 matrices for axes along ±x, ±y, ±z), so every joint
rotation is ``Rz(q_i)`` after a constant (numeric) transform. Each body's inertia is kept as 10 numbers
(mass m, first moment h = m c, rotational inertia K about the frame origin), split into the part of the joint's
own child link and the part of the links fixed to it. Before the recursions, the part of each body's inertia that
a rotation about its own joint axis leaves unchanged (``K = diag(K_yy, K_yy, 0)``, ``h = (0, 0, h_z)`` and the
mass, all about the origin on the axis) is moved onto the body before it, from the tip to the base (the grouping
of inertial parameters of revolute joints): it has the same kinetic and potential energy there for every q, so
the dynamics are unchanged, and every body is left with ``m = h_z = K_yy = 0``, which shortens the recursions.

Parameters (runtime arguments of every generated function, vector ``p`` in the order of ``PARAMS``):
``mass_scale_1..6`` multiply the mass and the inertia tensor of the child link of joint i (its centre of mass is
unchanged; links fixed to it are not scaled), so body i's inertia is ``s_i (m, h, K)_link + (m, h, K)_fixed``
and every dynamic term is linear in the ``s_i``; ``rotor_1..6`` (kg·m², reflected to the joints) are added to
the diagonal of M and contribute ``rotor_i q̈_i`` to the torque (constant: nothing to C).

Method (exact, no finite differences; "unrolled" means the recursion over the 6 bodies is written out with the
numeric URDF constants folded in and structural zeros dropped):

- ``M(q)``: the composite rigid body algorithm, unrolled, plus ``diag(rotor)``;
- ``C(q, q̇)``: Christoffel symbols of the first kind of that M,
  ``C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k``, with ``∂M/∂q_k`` by exact symbolic (forward-mode)
  differentiation of the unrolled M (so ``dM/dt − 2C`` is skew-symmetric);
- ``G(q) = ∂V/∂q``: exact symbolic differentiation of ``V(q) = g Σ m_i z_i`` (the composite first moments);
- ``bias = C q̇ + G`` and the inverse dynamics ``τ = M q̈ + C q̇ + G``: the recursive Newton–Euler algorithm,
  unrolled (equal to ``C q̇ + G`` and ``M q̈`` identically, and much cheaper than forming C);
- forward dynamics ``q̈ = M⁻¹ (τ − bias)``: M and the bias in one pass, then an unrolled LDLᵀ solve.

Every intermediate quantity becomes a sympy symbol as soon as it is built (a straight-line program, so the
expressions never expand; parameter-only expressions become constants ``k<j>``), then :func:`sympy.cse` runs over
each function's whole program; signs are propagated into the users of a definition (no unary minus), and the
temporaries are printed as reusable names (a value is freed as soon as it is dead). Deriving and printing takes
about 6 s (P-Rob) and 17 s (PUMA 560) of CPU time, most of it in C and the fused functions.

The printed module has three variants of each function: ``name(..., p, xp)`` for an array namespace ``xp``
(``numpy`` or ``torch``; arrays of shape (..., n), p of shape (P,) or (..., P)), as the seed models' generated
code; ``name_floats(..., k)`` on one state (sequences of floats, ``math.sin``/``math.cos``; ``k =
constants_floats(p)``, computed once per parameter set), returning (nested) tuples of floats; ``name_one(..., k)``,
the same with new arrays out; and ``name_batch(..., k, out)``, a loop of ``name_floats`` over a batch of states
``(B, n)`` that writes into preallocated arrays. The last three are compiled by numba
(:mod:`armbench.envs.dynamics.jit`) and run as plain Python where numba is disabled. Units: SI, radians.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import re
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import sympy as sp
from armbench.core.robots import ROBOTS
from armbench.envs.dynamics.symbolic import _XpPrinter
from armbench.envs.dynamics.urdf_generated import UrdfInertial, parse_urdf, rpy_matrix
from armbench.envs.dynamics.urdf_model import (
    JOINT_NAMES,
    resolve_robot,
    robot_gravity,
    rotor_inertia_from_meta,
)

#: parameter names, in the order of the generated functions' ``p``
PARAM_NAMES = tuple(f"mass_scale_{i}" for i in range(1, 7)) + tuple(f"rotor_{i}" for i in range(1, 7))


# -- the serial chain in body frames -----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class BodyInertia:
    """10 inertial numbers of a rigid body in a frame: mass (kg), first moment ``h = m c`` (kg·m) and the
    rotational inertia ``K`` about the frame origin (kg·m², 3×3)."""

    mass: float
    h: np.ndarray
    K: np.ndarray

    @staticmethod
    def zero() -> BodyInertia:
        return BodyInertia(0.0, np.zeros(3), np.zeros((3, 3)))

    @staticmethod
    def of_link(inertial: UrdfInertial | None, rot: np.ndarray, pos: np.ndarray) -> BodyInertia:
        """A link's inertia in a frame where the link frame has rotation ``rot`` and origin ``pos``."""
        if inertial is None or inertial.mass == 0.0 and not np.any(inertial.inertia):
            return BodyInertia.zero()
        m = inertial.mass
        c = rot @ inertial.com + pos
        ic = rot @ inertial.inertia @ rot.T
        return BodyInertia(m, m * c, ic + m * (float(c @ c) * np.eye(3) - np.outer(c, c)))

    def __add__(self, other: BodyInertia) -> BodyInertia:
        return BodyInertia(self.mass + other.mass, self.h + other.h, self.K + other.K)


@dataclasses.dataclass(frozen=True)
class SerialChain:
    """A fixed-base serial chain of revolute joints in body frames whose z axis is the joint axis.

    Body i's frame at ``q_i`` is ``(rot[i] Rz(q_i), pos[i])`` relative to body i−1's frame (body 0: the base
    frame). ``link[i]`` is the inertia of joint i's child link (scaled by ``mass_scale_{i+1}``), ``fixed[i]`` that
    of the links fixed to it; ``base_potential`` (J) is the constant ``g Σ m z`` of links fixed to the base.
    """

    name: str
    rot: list[np.ndarray]
    pos: list[np.ndarray]
    link: list[BodyInertia]
    fixed: list[BodyInertia]
    gravity: float
    rotor: np.ndarray
    base_potential: float

    @property
    def n_dof(self) -> int:
        return len(self.rot)


def axis_alignment(axis: np.ndarray) -> np.ndarray:
    """A rotation ``A`` with ``A e_z = axis`` (exact 0/±1 entries for axes along ±x, ±y, ±z)."""
    a = np.asarray(axis, dtype=np.float64)
    exact = {
        (0, 0, 1): np.eye(3),
        (0, 0, -1): np.diag([1.0, -1.0, -1.0]),
        (1, 0, 0): np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
        (-1, 0, 0): np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
        (0, 1, 0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
        (0, -1, 0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    }
    key = tuple(int(v) for v in a) if np.all(a == np.round(a)) else None
    if key in exact:
        return exact[key]
    z = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def pybullet_inertia_tensors(urdf_path: str | Path) -> dict[str, np.ndarray]:
    """Link name -> the inertia tensor about the centre of mass in the link frame (kg·m², 3×3) as PyBullet
    simulates it: ``R diag(I) Rᵀ`` from the principal moments ``I`` and inertial-frame orientation ``R`` that
    ``loadURDF(..., URDF_USE_INERTIA_FROM_FILE)`` keeps (non-base links only)."""
    import pybullet as p

    cid = p.connect(p.DIRECT)
    if cid < 0:
        raise RuntimeError("could not start a PyBullet DIRECT client")
    try:
        body = p.loadURDF(str(urdf_path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        out = {}
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            name = p.getJointInfo(body, j, physicsClientId=cid)[12].decode()
            info = p.getDynamicsInfo(body, j, physicsClientId=cid)
            r = np.array(p.getMatrixFromQuaternion(info[4])).reshape(3, 3)
            out[name] = r @ np.diag(info[2]) @ r.T
        return out
    finally:
        p.disconnect(physicsClientId=cid)


def serial_chain(robot: str, urdf_path: str | Path | None = None, inertia: str = "pybullet") -> SerialChain:
    """The :class:`SerialChain` of ``robot``'s URDF (joints ``joint1..joint6``), gravity and rotor inertia.

    :param inertia: ``"pybullet"`` (default): each link's inertia tensor as the PyBullet plant holds it
        (:func:`pybullet_inertia_tensors`, see the module docstring); ``"urdf"``: the URDF's tensor as written.
    """
    if inertia not in ("pybullet", "urdf"):
        raise ValueError(f"inertia must be 'pybullet' or 'urdf', got {inertia!r}")
    path, meta = resolve_robot(robot, urdf_path)
    urdf = parse_urdf(path)
    if inertia == "pybullet":
        tensors = pybullet_inertia_tensors(path)
        links = dict(urdf.links)
        for name, tensor in tensors.items():
            own = links.get(name)
            if own is None:
                continue
            scale = max(float(np.abs(own.inertia).max()), 1e-300)
            if float(np.abs(tensor - own.inertia).max()) > 1e-6 * scale:
                raise ValueError(f"{path}: PyBullet's inertia of {name!r} differs from the URDF's by more than 1e-6")
            links[name] = dataclasses.replace(own, inertia=tensor)
        urdf = dataclasses.replace(urdf, links=links)
    by_name = {j.name: j for j in urdf.joints}
    movable = [j.name for j in urdf.joints if j.type != "fixed"]
    if sorted(movable) != sorted(JOINT_NAMES) or any(by_name[n].type != "revolute" for n in JOINT_NAMES):
        raise ValueError(f"{path}: the movable joints must be exactly the revolute {list(JOINT_NAMES)}, "
                         f"got {movable}")
    g = robot_gravity(robot, meta)
    # every link: (body index, rotation, position of its frame in that body's frame); body 0 is the base
    body_of: dict[str, tuple[int, np.ndarray, np.ndarray]] = {urdf.root: (0, np.eye(3), np.zeros(3))}
    align = {0: np.eye(3)}
    rot, pos = [], []
    pending = list(urdf.joints)
    while pending:
        progressed = False
        for j in list(pending):
            if j.parent not in body_of:
                continue
            b, r_pl, p_pl = body_of[j.parent]
            r_joint = r_pl @ rpy_matrix(j.rpy)
            p_joint = r_pl @ j.xyz + p_pl
            if j.type == "fixed":
                body_of[j.child] = (b, r_joint, p_joint)
            else:
                i = JOINT_NAMES.index(j.name) + 1
                if b != i - 1:
                    raise ValueError(f"{path}: joint {j.name!r} hangs on body {b}, expected body {i - 1} "
                                     "(the joints must form a serial chain joint1 → joint6)")
                a = axis_alignment(j.axis)
                align[i] = a
                rot.append((i, r_joint @ a))
                pos.append((i, p_joint))
                # link frame = body frame · Aᵀ (the joint rotation about the axis is A Rz(q) Aᵀ)
                body_of[j.child] = (i, a.T, np.zeros(3))
            pending.remove(j)
            progressed = True
        if not progressed:
            raise ValueError(f"{path}: joints {[j.name for j in pending]} are not connected to the root link")
    n = len(JOINT_NAMES)
    rot_list = [r for _, r in sorted(rot, key=lambda t: t[0])]
    pos_list = [p for _, p in sorted(pos, key=lambda t: t[0])]
    link = [BodyInertia.zero() for _ in range(n)]
    fixed = [BodyInertia.zero() for _ in range(n)]
    base_potential = 0.0
    for name, inertial in urdf.links.items():
        b, r, p = body_of[name]
        inert = BodyInertia.of_link(inertial, r, p)
        if b == 0:
            if name != urdf.root:  # PyBullet's potential counts every non-base link
                base_potential += g * float(inert.h[2])
        elif name == by_name[JOINT_NAMES[b - 1]].child:
            link[b - 1] = inert
        else:
            fixed[b - 1] = fixed[b - 1] + inert
    return SerialChain(robot, rot_list, pos_list, link, fixed, g, rotor_inertia_from_meta(meta, n), base_potential)


# -- straight-line symbolic programs -----------------------------------------------------------------------------
def _num(v: float) -> sp.Expr:
    """A URDF-derived constant as sympy: exact 0 and ±1 as integers (so structural zeros vanish), else Float."""
    v = float(v)
    if v == 0.0:
        return sp.S.Zero
    if v in (1.0, -1.0):
        return sp.Integer(int(v))
    return sp.Float(v)


def _is_trivial(e: sp.Expr) -> bool:
    if e.is_Atom:
        return True
    return bool(e.is_Mul and len(e.args) == 2 and e.args[0].is_Number and e.args[1].is_Symbol)


class ConstantRegistry:
    """Parameter-only expressions (of ``ms_i``, ``ro_i``) as named constants ``k<j>``, shared by all functions of a
    module so that the ``_floats`` functions can take them precomputed, once per parameter set."""

    def __init__(self, n: int):
        real = {"real": True}
        self.scale = list(sp.symbols(f"ms1:{n + 1}", **real))
        self.rotor = list(sp.symbols(f"ro1:{n + 1}", **real))
        self.defs: dict[sp.Symbol, sp.Expr] = {}
        self._by_expr: dict[sp.Expr, sp.Symbol] = {}
        self.atoms: set[sp.Symbol] = set(self.scale) | set(self.rotor)

    def constant(self, expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if expr.is_Number or expr in self.atoms:
            return expr
        if expr not in self._by_expr:
            k = sp.Symbol(f"k{len(self.defs)}", real=True)
            self.defs[k] = expr
            self._by_expr[expr] = k
            self.atoms.add(k)
        return self._by_expr[expr]

    def closure(self, symbols) -> list[sp.Symbol]:
        """The constants that ``symbols`` need (with the constants they are built from), in definition order."""
        need: set[sp.Symbol] = set()
        stack = [s for s in symbols if s in self.defs]
        while stack:
            s = stack.pop()
            if s not in need:
                need.add(s)
                stack.extend(a for a in self.defs[s].free_symbols if a in self.defs)
        return [s for s in self.defs if s in need]


class Program:
    """A straight-line program: every non-trivial expression passed to :meth:`let` becomes a new symbol ``t<k>``
    with its definition, so expressions built on top stay small; parameter-only expressions become constants of
    the shared :class:`ConstantRegistry`. :meth:`derivative` differentiates exactly (forward mode) through the
    definitions."""

    def __init__(self, n: int, constants: ConstantRegistry):
        self.n = n
        self.defs: dict[sp.Symbol, sp.Expr] = {}
        self.constants = constants
        self._count = itertools.count()
        real = {"real": True}
        self.q = list(sp.symbols(f"q1:{n + 1}", **real))
        self.qd = list(sp.symbols(f"qd1:{n + 1}", **real))
        self.qdd = list(sp.symbols(f"qdd1:{n + 1}", **real))
        self.tau = list(sp.symbols(f"tau1:{n + 1}", **real))
        self.cos = list(sp.symbols(f"c1:{n + 1}", **real))
        self.sin = list(sp.symbols(f"s1:{n + 1}", **real))
        self.scale = constants.scale
        self.rotor = constants.rotor

    def let(self, expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if expr.is_Atom:
            return expr
        if expr.free_symbols <= self.constants.atoms:
            return self.constants.constant(expr)
        if _is_trivial(expr):
            return expr
        t = sp.Symbol(f"t{next(self._count)}", real=True)
        self.defs[t] = expr
        return t

    def vec(self, v) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        return tuple(self.let(x) for x in v)

    def closure(self, exprs: Sequence[sp.Expr]) -> list[sp.Symbol]:
        """The defined symbols ``exprs`` depend on, in definition (topological) order."""
        need: set[sp.Symbol] = set()
        stack = [s for e in exprs for s in sp.sympify(e).free_symbols if s in self.defs]
        while stack:
            s = stack.pop()
            if s in need:
                continue
            need.add(s)
            stack.extend(a for a in self.defs[s].free_symbols if a in self.defs and a not in need)
        return [s for s in self.defs if s in need]

    def derivative(self, exprs: Sequence[sp.Expr], k: int) -> list[sp.Expr]:
        """``∂e/∂q_k`` of each expression (k 0-based), exactly, through the definitions."""
        d: dict[sp.Symbol, sp.Expr] = {self.cos[k]: -self.sin[k], self.sin[k]: self.cos[k]}
        for s in self.closure(exprs):
            e = self.defs[s]
            terms = [sp.diff(e, a) * d[a] for a in e.free_symbols if a in d]
            if terms:
                ds = self.let(sp.Add(*terms))
                if ds != 0:
                    d[s] = ds
        out = []
        for e in exprs:
            e = sp.sympify(e)
            out.append(self.let(sp.Add(*[sp.diff(e, a) * d[a] for a in e.free_symbols if a in d])))
        return out


# vector helpers on 3-tuples of sympy expressions (numeric operands are numpy arrays)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(*vs):
    return tuple(sp.Add(*[v[i] for v in vs]) for i in range(3))


def _scale(s, v):
    return tuple(s * x for x in v)


def _matvec(m: np.ndarray, v):
    """Numeric matrix times symbolic vector."""
    return tuple(sp.Add(*[_num(m[i, j]) * v[j] for j in range(3)]) for i in range(3))


def _matvec_sym(m, v):
    """Symbolic 3×3 (nested lists) times vector."""
    return tuple(sp.Add(*[m[i][j] * v[j] for j in range(3)]) for i in range(3))


def _congruence(r: np.ndarray, k: dict) -> dict:
    """``r k rᵀ`` for a numeric rotation r and a symmetric symbolic k given by its upper triangle: each entry as a
    combination of k's six entries with the products of r's entries as (numeric) coefficients."""
    out = {}
    for a in range(3):
        for b in range(a, 3):
            terms = []
            for c in range(3):
                for d in range(c, 3):
                    coef = r[a, c] * r[b, d] + (r[a, d] * r[b, c] if c != d else 0.0)
                    if coef != 0.0:
                        terms.append(_num(coef) * k[c, d])
            out[a, b] = sp.Add(*terms)
    return out


def _dot(a, b):
    return sp.Add(*[a[i] * b[i] for i in range(3)])


class ChainDynamics:
    """The unrolled recursive algorithms of a :class:`SerialChain` on a :class:`Program`."""

    def __init__(self, chain: SerialChain, constants: ConstantRegistry | None = None):
        self.chain = chain
        self.n = chain.n_dof
        self.prog = Program(self.n, constants or ConstantRegistry(self.n))
        P = self.prog
        # body inertia: s_i * link + fixed (mass, first moment, rotational inertia about the origin)
        self.mass, self.h, self.K = [], [], []
        for i in range(self.n):
            s, lk, fx = P.scale[i], chain.link[i], chain.fixed[i]
            self.mass.append(P.let(s * _num(lk.mass) + _num(fx.mass)))
            self.h.append(tuple(P.let(s * _num(lk.h[a]) + _num(fx.h[a])) for a in range(3)))
            self.K.append({(a, b): P.let(s * _num(lk.K[a, b]) + _num(fx.K[a, b]))
                           for a in range(3) for b in range(a, 3)})
        self._cos2: dict[int, tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]] = {}
        self.base_first_moment_z = self._regroup()

    def _regroup(self) -> sp.Expr:
        """Move, from the tip to the base, the part of each body's inertia that is invariant under rotation about
        its joint axis (``K_A = diag(K_yy, K_yy, 0)``, ``h_A = (0, 0, h_z)``, mass m, about the body origin, which is
        on the axis) onto the body before it, where it has the same kinetic and potential energy for every q (the
        grouping of inertial parameters of a revolute joint). Exact; it leaves each body with ``m = h_z = K_yy = 0``
        and shortens the recursions. Returns the z first moment (base frame) of what reaches the fixed base."""
        P = self.prog
        zero = sp.S.Zero
        base_hz = zero
        for i in range(self.n - 1, -1, -1):
            m, h, K = self.mass[i], self.h[i], self.K[i]
            yy = K[1, 1]
            k_a = {(a, b): zero for a in range(3) for b in range(a, 3)}
            k_a[0, 0] = k_a[1, 1] = yy
            h_a = (zero, zero, h[2])
            self.mass[i] = zero
            self.h[i] = (h[0], h[1], zero)
            K[0, 0], K[1, 1] = P.let(K[0, 0] - yy), zero
            r, p = self.chain.rot[i], [_num(x) for x in self.chain.pos[i]]
            h_t = P.vec(_matvec(r, h_a))
            k_t = _congruence(r, k_a)
            h_new = _add(h_t, _scale(m, p))
            if i == 0:
                base_hz = P.let(h_new[2])
                continue
            pp, ph = _dot(p, p), _dot(p, h_t)
            self.mass[i - 1] = P.let(self.mass[i - 1] + m)
            self.h[i - 1] = P.vec(_add(self.h[i - 1], h_new))
            for a in range(3):
                for b in range(a, 3):
                    term = k_t[a, b] - m * p[a] * p[b] - (p[a] * h_t[b] + h_t[a] * p[b])
                    if a == b:
                        term += m * pp + 2 * ph
                    self.K[i - 1][a, b] = P.let(self.K[i - 1][a, b] + term)
        return base_hz

    # rotations: body i's frame relative to body i-1's is rot[i] Rz(q_i)
    def rot_to_child(self, i: int, v):
        """Components in body i's frame of a vector given in body i−1's frame: ``Rz(q_i)ᵀ rot[i]ᵀ v``."""
        P = self.prog
        u = P.vec(_matvec(self.chain.rot[i].T, v))
        c, s = P.cos[i], P.sin[i]
        return P.vec((c * u[0] + s * u[1], -s * u[0] + c * u[1], u[2]))

    def rot_to_parent(self, i: int, v):
        """Components in body i−1's frame of a vector given in body i's frame: ``rot[i] Rz(q_i) v``."""
        P = self.prog
        c, s = P.cos[i], P.sin[i]
        u = P.vec((c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]))
        return P.vec(_matvec(self.chain.rot[i], u))

    def inertia_to_parent(self, i: int, K: dict) -> dict:
        """``R K Rᵀ`` with ``R = rot[i] Rz(q_i)``, for a symmetric K given by its upper triangle."""
        P = self.prog
        c, s = P.cos[i], P.sin[i]
        cc, ss, cs, c2 = self.squares(i)
        kxx, kxy, kxz, kyy, kyz, kzz = (K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2], K[2, 2])
        rxx = P.let(cc * kxx - 2 * cs * kxy + ss * kyy)
        ryy = P.let(kxx + kyy - rxx)
        rxy = P.let(cs * (kxx - kyy) + c2 * kxy)
        rxz = P.let(c * kxz - s * kyz)
        ryz = P.let(s * kxz + c * kyz)
        m1 = {(0, 0): rxx, (0, 1): rxy, (0, 2): rxz, (1, 1): ryy, (1, 2): ryz, (2, 2): kzz}
        return {key: P.let(v) for key, v in _congruence(self.chain.rot[i], m1).items()}

    def squares(self, i: int) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]:
        """``(cos² q_i, sin² q_i, cos q_i sin q_i, cos 2q_i)``."""
        if i not in self._cos2:
            P = self.prog
            c, s = P.cos[i], P.sin[i]
            cc, ss = P.let(c * c), P.let(s * s)
            self._cos2[i] = (cc, ss, P.let(c * s), P.let(cc - ss))
        return self._cos2[i]

    # -- composite rigid body algorithm ------------------------------------------------------------------------
    def composites(self):
        """Composite (mass, first moment, inertia about the origin) of bodies i..n in body i's frame, and the
        composite first moment of the whole arm in the base frame."""
        P = self.prog
        n = self.n
        m_c, h_c, K_c = [None] * n, [None] * n, [None] * n
        m_c[n - 1], h_c[n - 1], K_c[n - 1] = self.mass[n - 1], self.h[n - 1], self.K[n - 1]
        for i in range(n - 1, 0, -1):
            mt, ht, Kt = self.shift_to_parent(i, m_c[i], h_c[i], K_c[i])
            m_c[i - 1] = P.let(self.mass[i - 1] + mt)
            h_c[i - 1] = P.vec(_add(self.h[i - 1], ht))
            K_c[i - 1] = {key: P.let(self.K[i - 1][key] + Kt[key]) for key in Kt}
        h_base = _add(self.rot_to_parent(0, h_c[0]), _scale(m_c[0], [_num(x) for x in self.chain.pos[0]]))
        return m_c, h_c, K_c, P.vec(h_base)

    def shift_to_parent(self, i: int, m, h, K):
        """A body's (m, h, K) given in body i's frame, expressed in body i−1's frame (about its origin)."""
        P = self.prog
        p = [_num(x) for x in self.chain.pos[i]]
        ht = self.rot_to_parent(i, h)
        Kt = self.inertia_to_parent(i, K)
        h_new = P.vec(_add(ht, _scale(m, p)))
        pp = _dot(p, p)
        ph = P.let(_dot(p, ht))
        out = {}
        for a in range(3):
            for b in range(a, 3):
                term = Kt[a, b] - m * p[a] * p[b] - (p[a] * ht[b] + ht[a] * p[b])
                if a == b:
                    term += m * pp + 2 * ph
                out[a, b] = P.let(term)
        return m, h_new, out

    def mass_matrix(self, rotor: bool = True) -> list[list[sp.Expr]]:
        """M(q) (the composite rigid body algorithm), plus diag(rotor) if ``rotor``."""
        P = self.prog
        n = self.n
        _, h_c, K_c, _ = self.composites()
        M = [[sp.S.Zero] * n for _ in range(n)]
        for j in range(n):
            # spatial force at the origin of body j for a unit acceleration of joint j, in body j's frame
            f = (-h_c[j][1], h_c[j][0], sp.S.Zero)
            nm = (K_c[j][0, 2], K_c[j][1, 2], K_c[j][2, 2])
            M[j][j] = P.let(nm[2] + P.rotor[j]) if rotor else nm[2]
            for i in range(j - 1, -1, -1):
                f = self.rot_to_parent(i + 1, f)
                p = [_num(x) for x in self.chain.pos[i + 1]]
                nm = P.vec(_add(self.rot_to_parent(i + 1, nm), _cross(p, f)))
                M[i][j] = M[j][i] = nm[2]
        return M

    def potential(self) -> sp.Expr:
        """V(q) = g Σ m z over all non-base links, J."""
        *_, h_base = self.composites()
        g = _num(self.chain.gravity)
        return self.prog.let(g * (h_base[2] + self.base_first_moment_z) + _num(self.chain.base_potential))

    # -- recursive Newton–Euler ------------------------------------------------------------------------------
    def newton_euler(self, qd: bool = True, qdd: bool = True, gravity: bool = True, rotor: bool = True):
        """τ of the rigid chain for the program's q̇ (if ``qd``), q̈ (if ``qdd``) and gravity, plus rotor·q̈.

        Kinematics in body frames; ``U = [ω̇×] + [ω×]²`` gives the acceleration ``U r`` of a point r of the body
        relative to its origin (and ``U h`` the force of the first moment h); gravity enters as an upward
        acceleration of the base.
        """
        P = self.prog
        n = self.n
        zero = sp.S.Zero
        w = (zero, zero, zero)
        wd = (zero, zero, zero)
        a = (zero, zero, _num(self.chain.gravity)) if gravity else (zero, zero, zero)
        U = None
        forces, moments = [], []
        for i in range(n):
            if i > 0:
                p = [_num(x) for x in self.chain.pos[i]]
                a = P.vec(_add(a, _matvec_sym(U, p)))
            w_in = self.rot_to_child(i, w)
            wd_in = self.rot_to_child(i, wd)
            a = self.rot_to_child(i, a)
            qdi = P.qd[i] if qd else zero
            qddi = P.qdd[i] if qdd else zero
            w = P.vec((w_in[0], w_in[1], w_in[2] + qdi))
            wd = P.vec((wd_in[0] + w_in[1] * qdi, wd_in[1] - w_in[0] * qdi, wd_in[2] + qddi))
            U = self._u_matrix(w, wd)
            m, h, K = self.mass[i], self.h[i], self.K[i]

            def kdot(v, K=K):
                return P.vec(tuple(sp.Add(*[K[min(r, c), max(r, c)] * v[c] for c in range(3)]) for r in range(3)))

            f = P.vec(_add(_scale(m, a), _matvec_sym(U, h)))
            nm = P.vec(_add(kdot(wd), _cross(w, kdot(w)), _cross(h, a)))
            forces.append(f)
            moments.append(nm)
        tau = [sp.S.Zero] * n
        f_next = m_next = None
        for i in range(n - 1, -1, -1):
            f, nm = forces[i], moments[i]
            if f_next is not None:
                fr = self.rot_to_parent(i + 1, f_next)
                p = [_num(x) for x in self.chain.pos[i + 1]]
                mr = self.rot_to_parent(i + 1, m_next)
                f = P.vec(_add(f, fr))
                nm = P.vec(_add(nm, mr, _cross(p, fr)))
            tau[i] = P.let(nm[2] + P.rotor[i] * P.qdd[i]) if (rotor and qdd) else nm[2]
            f_next, m_next = f, nm
        return tau

    def _u_matrix(self, w, wd):
        """``[ω̇×] + [ω×]²`` as a 3×3 nested list."""
        P = self.prog
        xx, yy, zz = P.let(w[0] * w[0]), P.let(w[1] * w[1]), P.let(w[2] * w[2])
        xy, xz, yz = P.let(w[0] * w[1]), P.let(w[0] * w[2]), P.let(w[1] * w[2])
        return [
            [P.let(-yy - zz), P.let(xy - wd[2]), P.let(xz + wd[1])],
            [P.let(xy + wd[2]), P.let(-xx - zz), P.let(yz - wd[0])],
            [P.let(xz - wd[1]), P.let(yz + wd[0]), P.let(-xx - yy)],
        ]

    # -- derived quantities ----------------------------------------------------------------------------------
    def gravity_vector(self) -> list[sp.Expr]:
        """G = ∂V/∂q (exact derivative of the unrolled potential)."""
        V = self.potential()
        return [self.prog.derivative([V], k)[0] for k in range(self.n)]

    def coriolis(self) -> list[list[sp.Expr]]:
        """C(q, q̇) from the Christoffel symbols of the first kind of the unrolled M."""
        P = self.prog
        n = self.n
        M = self.mass_matrix(rotor=False)
        flat = [M[i][j] for i in range(n) for j in range(n)]
        dM = []
        for k in range(n):
            d = P.derivative(flat, k)
            dM.append([[d[i * n + j] for j in range(n)] for i in range(n)])
        C = [[sp.S.Zero] * n for _ in range(n)]
        for i in range(n):
            for j in range(n):
                C[i][j] = P.let(sp.Add(*[(dM[k][i][j] + dM[j][i][k] - dM[i][j][k]) * P.qd[k]
                                         for k in range(n)]) / 2)
        return C

    def ldlt_solve(self, M: list[list[sp.Expr]], rhs: list[sp.Expr]) -> list[sp.Expr]:
        """x = M⁻¹ rhs for symmetric positive definite M, by an unrolled LDLᵀ factorisation."""
        P = self.prog
        n = self.n
        L = {}
        D, Dinv = [None] * n, [None] * n
        for j in range(n):
            v = [P.let(L[j, k] * D[k]) for k in range(j)]
            D[j] = P.let(M[j][j] - sp.Add(*[L[j, k] * v[k] for k in range(j)]))
            Dinv[j] = P.let(1 / D[j])
            for i in range(j + 1, n):
                L[i, j] = P.let((M[i][j] - sp.Add(*[L[i, k] * v[k] for k in range(j)])) * Dinv[j])
        y = [None] * n
        for i in range(n):
            y[i] = P.let(rhs[i] - sp.Add(*[L[i, k] * y[k] for k in range(i)]))
        x = [None] * n
        for i in range(n - 1, -1, -1):
            x[i] = P.let(y[i] * Dinv[i] - sp.Add(*[L[k, i] * x[k] for k in range(i + 1, n)]))
        return x


#: placeholder of the ``_floats`` functions' unpacking of ``k`` (filled in once every constant is known)
CONSTANTS_UNPACK = "<<constants>>"


# -- printing -------------------------------------------------------------------------------------------------
class _Printer(_XpPrinter):
    """The seed generator's printer with exact float constants, ``1/x`` and a choice of math prefix."""

    def __init__(self, prefix: str = "xp."):
        super().__init__()
        self.prefix = prefix

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_sin(self, expr):
        return f"{self.prefix}sin({self._print(expr.args[0])})"

    def _print_cos(self, expr):
        return f"{self.prefix}cos({self._print(expr.args[0])})"

    def _print_Add(self, expr, order=None):
        """As sympy's, but led by a positive term where there is one (``b - a`` instead of ``-a + b``: one operation
        fewer)."""
        terms = list(self._as_ordered_terms(expr, order=order))
        lead = next((i for i, t in enumerate(terms) if not t.could_extract_minus_sign()), 0)
        terms.insert(0, terms.pop(lead))
        prec = sp.printing.precedence.precedence(expr)
        parts = []
        for term in terms:
            t = self._print(term)
            if t.startswith("-") and not term.is_Add:
                sign, t = "-", t[1:]
            else:
                sign = "+"
            parts.extend([sign, f"({t})" if sp.printing.precedence.precedence(term) < prec or term.is_Add else t])
        sign = parts.pop(0)
        return ("" if sign == "+" else sign) + " ".join(parts)

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp == -1:
            return f"1/{self.parenthesize(base, sp.printing.precedence.PRECEDENCE['Pow'])}"
        return super()._print_Pow(expr, rational=rational)


@dataclasses.dataclass
class _Output:
    """One returned array: its entries (row-major) and shape."""

    entries: list[sp.Expr]
    shape: tuple[int, ...]


def _symbol_key(s: sp.Symbol) -> tuple[str, int]:
    """Sort key of generated names (``t12`` before ``t100``): deterministic whatever the hash seed."""
    m = re.fullmatch(r"([a-z]+)(\d+)", s.name)
    return (m.group(1), int(m.group(2))) if m else (s.name, -1)


def _toposort(defs: dict[sp.Symbol, sp.Expr], roots: Sequence[sp.Expr]) -> list[sp.Symbol]:
    """The definitions the roots need, dependencies first (depth-first, in a fixed order)."""
    order: list[sp.Symbol] = []
    state: dict[sp.Symbol, int] = {}

    def deps(e) -> list[sp.Symbol]:
        return sorted((a for a in sp.sympify(e).free_symbols if a in defs), key=_symbol_key, reverse=True)

    for root in roots:
        stack = [(s, False) for s in deps(root)]
        while stack:
            s, done = stack.pop()
            if done:
                if state.get(s) != 2:
                    state[s] = 2
                    order.append(s)
                continue
            if state.get(s):
                continue
            state[s] = 1
            stack.append((s, True))
            stack.extend((a, False) for a in deps(defs[s]) if not state.get(a))
    return order


def _allocate_registers(order: list[sp.Symbol], defs: dict[sp.Symbol, sp.Expr],
                        outs: list[sp.Expr]) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """Rename the temporaries to reusable names ``r<j>``, a name taken again as soon as its value is dead, so dead
    values are freed at once (Python's float free list and the memory numpy reuses stay warm: ~30% faster).
    Returns the statements ``(name, expression)`` in order and the returned expressions."""
    temps = set(order)
    last: dict[sp.Symbol, int] = {}
    for i, s in enumerate(order):
        for a in defs[s].free_symbols:
            if a in temps:
                last[a] = i
    for e in outs:
        for a in sp.sympify(e).free_symbols:
            if a in temps:
                last[a] = len(order)
    free: list[sp.Symbol] = []
    reg: dict[sp.Symbol, sp.Symbol] = {}
    stmts = []
    count = 0
    for i, s in enumerate(order):
        operands = sorted((a for a in defs[s].free_symbols if a in temps), key=_symbol_key)
        e = defs[s].xreplace({a: reg[a] for a in operands})
        for a in operands:
            if last[a] == i:
                free.append(reg.pop(a))
        if free:
            r = free.pop()
        else:
            r = sp.Symbol(f"r{count}", real=True)
            count += 1
        reg[s] = r
        stmts.append((r, e))
    outs = [sp.sympify(e).xreplace({a: reg[a] for a in sp.sympify(e).free_symbols if a in temps}) for e in outs]
    return stmts, outs


class FunctionPrinter:
    """Prints the functions of one :class:`ChainDynamics` (cse over each function's whole program)."""

    def __init__(self, dyn: ChainDynamics):
        self.dyn = dyn
        P = dyn.prog
        n = dyn.n
        self.inputs = {"q": P.q, "qd": P.qd, "qdd": P.qdd, "tau": P.tau}
        self.trig = {P.cos[i]: (sp.cos, P.q[i]) for i in range(n)} | {P.sin[i]: (sp.sin, P.q[i]) for i in range(n)}
        self.params = P.scale + P.rotor

    def function(self, fname: str, doc: str, args: Sequence[str], outputs: Sequence[_Output]) -> tuple[str, str]:
        """Source of the ``xp`` variant and of the ``_floats`` variant."""
        P = self.dyn.prog
        roots = [e for o in outputs for e in o.entries]
        needed = P.closure(roots)
        rhs = [P.defs[s] for s in needed]
        repl, reduced = sp.cse(rhs + roots, symbols=sp.numbered_symbols("x"), optimizations="basic", order="none")
        defs = dict(repl)
        defs.update(zip(needed, reduced[: len(needed)], strict=True))
        outs = list(reduced[len(needed):])
        # drop pure copies (a = b) that cse leaves behind
        alias = {s: e for s, e in defs.items() if e.is_Symbol}
        while alias:
            for s in alias:
                del defs[s]
            defs = {s: e.xreplace(alias) for s, e in defs.items()}
            outs = [sp.sympify(e).xreplace(alias) for e in outs]
            alias = {s: e for s, e in defs.items() if e.is_Symbol}
        order = _toposort(defs, outs)
        # sign propagation: a definition that would print with a leading minus stores its negation instead, and
        # its users take the sign (free in a sum; in a product it moves on to the product's own definition)
        flipped: dict[sp.Symbol, sp.Expr] = {}
        returned = {e for e in outs if isinstance(e, sp.Symbol)}
        for s in order:
            e = defs[s].xreplace(flipped) if flipped else defs[s]
            if s not in returned and e.could_extract_minus_sign():
                e = -e
                flipped[s] = -s
            defs[s] = e
        outs = [sp.sympify(e).xreplace(flipped) for e in outs]
        used = set()
        for s in order:
            used |= defs[s].free_symbols
        for e in outs:
            used |= sp.sympify(e).free_symbols
        state_syms = set(itertools.chain(*(self.inputs[a] for a in args if a in self.inputs))) | set(self.trig)
        batched: set[sp.Symbol] = set()
        for s in order:
            if defs[s].free_symbols & (state_syms | batched):
                batched.add(s)
        # which returned entries carry the state's batch shape (the others get "zero +")
        out_batched = [bool(sp.sympify(e).free_symbols & (state_syms | batched)) for e in outs]
        stmts, outs = _allocate_registers(order, defs, outs)
        common = (fname, doc, args, outputs, stmts, outs, used, out_batched)
        return self._source(*common, floats=False), self._source(*common, floats=True)

    def _source(self, fname, doc, args, outputs, stmts, outs, used, out_batched, floats):
        P = self.dyn.prog
        printer = _Printer("" if floats else "xp.")
        state_args = [a for a in args if a in self.inputs]
        if floats:
            sig = [*state_args, "k"]
            doc = doc + " One state: float sequences in (k = constants_floats(p)), tuples out."
            fname = fname + "_floats"
        else:
            sig = [*state_args, "p", "xp"]
        lines = ["@jit"] if floats else []
        lines += [f"def {fname}({', '.join(sig)}):", f'    """{doc}"""']
        trig_needed = [s for s in self.trig if s in used]
        q_needed = {self.trig[s][1] for s in trig_needed}
        for a in state_args:
            syms = self.inputs[a]
            if floats:
                lines.append(f"    {', '.join(str(s) for s in syms)} = {a}")
            else:
                lines += [f"    {s} = {a}[..., {i}]" for i, s in enumerate(syms) if s in used or s in q_needed]
        if floats:
            lines.append(f"    {CONSTANTS_UNPACK} = k")
        else:
            consts = P.constants.closure(used)
            need_p = set().union(*(P.constants.defs[k].free_symbols for k in consts)) | used
            lines += [f"    {s} = p[..., {i}]" for i, s in enumerate(self.params) if s in need_p]
            lines += [f"    {k} = {printer.doprint(P.constants.defs[k])}" for k in consts]
        for s in trig_needed:
            fn, arg = self.trig[s]
            lines.append(f"    {s} = {printer.doprint(fn(arg))}")
        lines += [f"    {r} = {printer.doprint(e)}" for r, e in stmts]
        uses_zero = False

        def entry(e, is_batched):
            nonlocal uses_zero
            e = sp.sympify(e)
            if floats and e.is_Number:
                return repr(float(e))  # a float, so that the returned tuples are homogeneous
            if floats or is_batched:
                return printer.doprint(e)
            uses_zero = True
            return "zero" if e == 0 else f"zero + {printer.doprint(e)}"

        pos = 0
        returns = []
        for o in outputs:
            size = int(np.prod(o.shape))
            ents = [entry(e, b) for e, b in zip(outs[pos: pos + size], out_batched[pos: pos + size], strict=True)]
            pos += size
            if o.shape == ():
                returns.append(ents[0])
            elif len(o.shape) == 1:
                returns.append(("(" + ", ".join(ents) + ")") if floats else "xp.stack([" + ", ".join(ents) + "], -1)")
            else:
                r, c = o.shape
                rows = [ents[i * c: (i + 1) * c] for i in range(r)]
                if floats:
                    body = ",\n        ".join("(" + ", ".join(x) + ")" for x in rows)
                    returns.append("(\n        " + body + ",\n    )")
                else:
                    body = ",\n        ".join("xp.stack([" + ", ".join(x) + "], -1)" for x in rows)
                    returns.append("xp.stack([\n        " + body + ",\n    ], -2)")
        if uses_zero:
            lines.append("    zero = q[..., 0] * 0")
        lines.append("    return " + ", ".join(returns))
        return "\n".join(lines) + "\n"



def one_source(fname: str, doc: str, args: Sequence[str], outputs: Sequence[_Output]) -> str:
    """``name_one(*states, k)``: ``name_floats`` on one state of shape (n,), its results as new float64 arrays
    (a tuple of them for several outputs; a float for a scalar)."""
    results = ["r"] if len(outputs) == 1 else [f"r{i}" for i in range(len(outputs))]
    lines = ["@jit", f"def {fname}_one({', '.join([*args, 'k'])}):",
             f'    """{doc} One state (n,): new arrays out."""',
             f"    {', '.join(results)} = {fname}_floats({', '.join(args)}, k)"]
    outs = []
    for i, (res, o) in enumerate(zip(results, outputs, strict=True)):
        if o.shape == ():
            outs.append(res)
            continue
        out = f"out{i}"
        outs.append(out)
        lines.append(f"    {out} = np.empty({o.shape!r})")
        if len(o.shape) == 1:
            lines += [f"    for i in range({o.shape[0]}):", f"        {out}[i] = {res}[i]"]
        else:
            lines += [f"    for i in range({o.shape[0]}):", f"        row = {res}[i]",
                      f"        for j in range({o.shape[1]}):", f"            {out}[i, j] = row[j]"]
    lines.append(f"    return {', '.join(outs)}")
    return "\n".join(lines) + "\n"


def batch_source(fname: str, doc: str, args: Sequence[str], outputs: Sequence[_Output]) -> str:
    """``name_batch(*states, k, *outs)``: ``name_floats`` on each row of states of shape (B, n), its results
    written into ``outs`` (one preallocated float64 array per output, shape (B, *output shape))."""
    outs = ["out"] if len(outputs) == 1 else [f"out{i}" for i in range(len(outputs))]
    results = ["r"] if len(outputs) == 1 else [f"r{i}" for i in range(len(outputs))]
    lines = ["@jit", f"def {fname}_batch({', '.join([*args, 'k', *outs])}):",
             f'    """{doc} Batch of states (B, n): written into {", ".join(outs)} of shape (B, ...)."""',
             f"    for b in range({args[0]}.shape[0]):",
             f"        {', '.join(results)} = {fname}_floats({', '.join(f'{a}[b]' for a in args)}, k)"]
    for out, res, o in zip(outs, results, outputs, strict=True):
        if o.shape == ():
            lines.append(f"        {out}[b] = {res}")
        elif len(o.shape) == 1:
            lines += [f"        for i in range({o.shape[0]}):", f"            {out}[b, i] = {res}[i]"]
        else:
            lines += [f"        for i in range({o.shape[0]}):", f"            row = {res}[i]",
                      f"            for j in range({o.shape[1]}):", f"                {out}[b, i, j] = row[j]"]
    return "\n".join(lines) + "\n"


#: the fused integrator kernels printed after the functions (one step of a batch of arms, in place)
STEP_KERNELS = ("rk4_step_batch", "semi_implicit_euler_step_batch")


def step_kernel_source(name: str, n: int) -> str:
    """``name(q, qd, tau, h, k, vmax, alive)``: one integrator step of every live arm of a batch, in place, with the
    operations in the order of :func:`armbench.envs.backends.base.rk4_step` (``"rk4_step_batch"``) or
    :func:`~armbench.envs.backends.base.semi_implicit_euler_step` (``"semi_implicit_euler_step_batch"``) and the
    forward dynamics of ``forward_dynamics_floats``, so each arm gets the bits of the one-arm analytic backend."""
    if name not in STEP_KERNELS:
        raise ValueError(f"unknown step kernel {name!r}; accepted: {list(STEP_KERNELS)}")
    idx = range(n)

    def tup(fmt: str) -> str:
        return "(" + ", ".join(fmt.format(i=i) for i in idx) + ("," if n == 1 else "") + ")"

    scheme = "classical Runge-Kutta (4 stages)" if name == "rk4_step_batch" else "semi-implicit Euler"
    lines = [
        "@jit",
        f"def {name}(q, qd, tau, h, k, vmax, alive):",
        f'    """One {scheme} step of h s, torque tau (B, n) held, of every arm b with alive[b], in place on q and qd '
        "(B, n); k = constants_floats(p) of shape (1, K) (every arm) or (B, K) (one per arm). An arm whose new "
        "state is not finite or has |qd_i| > vmax_i keeps its state and gets alive[b] = False; returns how many "
        'did."""',
        "    shared = k.shape[0] == 1",
        *(["    h2 = 0.5 * h", "    h6 = h / 6.0"] if name == "rk4_step_batch" else []),
        "    dead = 0",
        "    for b in range(q.shape[0]):",
        "        if not alive[b]:",
        "            continue",
        "        kb = k[0] if shared else k[b]",
        f"        x0 = {tup('q[b, {i}]')}",
        f"        v0 = {tup('qd[b, {i}]')}",
        f"        t = {tup('tau[b, {i}]')}",
    ]
    if name == "rk4_step_batch":
        lines += [
            "        a1 = forward_dynamics_floats(x0, v0, t, kb)",
            f"        v2 = {tup('v0[{i}] + h2 * a1[{i}]')}",
            f"        a2 = forward_dynamics_floats({tup('x0[{i}] + h2 * v0[{i}]')}, v2, t, kb)",
            f"        v3 = {tup('v0[{i}] + h2 * a2[{i}]')}",
            f"        a3 = forward_dynamics_floats({tup('x0[{i}] + h2 * v2[{i}]')}, v3, t, kb)",
            f"        v4 = {tup('v0[{i}] + h * a3[{i}]')}",
            f"        a4 = forward_dynamics_floats({tup('x0[{i}] + h * v3[{i}]')}, v4, t, kb)",
            f"        x1 = {tup('x0[{i}] + h6 * (v0[{i}] + 2.0 * v2[{i}] + 2.0 * v3[{i}] + v4[{i}])')}",
            f"        v1 = {tup('v0[{i}] + h6 * (a1[{i}] + 2.0 * a2[{i}] + 2.0 * a3[{i}] + a4[{i}])')}",
        ]
    else:
        lines += [
            "        a = forward_dynamics_floats(x0, v0, t, kb)",
            f"        v1 = {tup('v0[{i}] + h * a[{i}]')}",
            f"        x1 = {tup('x0[{i}] + h * v1[{i}]')}",
        ]
    lines += [
        "        fine = True",
        f"        for i in range({n}):",
        "            if not (math.isfinite(x1[i]) and math.isfinite(v1[i]) and abs(v1[i]) <= vmax[i]):",
        "                fine = False",
        "        if not fine:",
        "            alive[b] = False",
        "            dead += 1",
        "            continue",
        f"        for i in range({n}):",
        "            q[b, i] = x1[i]",
        "            qd[b, i] = v1[i]",
        "    return dead",
    ]
    return "\n".join(lines) + "\n"


def constants_source(constants: ConstantRegistry) -> str:
    """``constants_floats(p)``: the ``k`` list of the ``_floats`` functions for a parameter vector."""
    printer = _Printer("")
    lines = ["def constants_floats(p):",
             '    """The constants k that the _floats functions take (the parameters, then numbers derived from them: '
             'per-body inertia for the mass scales), from the parameter vector p (floats)."""',
             f"    {', '.join(str(s) for s in constants.scale + constants.rotor)} = p"]
    lines += [f"    {k} = {printer.doprint(e)}" for k, e in constants.defs.items()]
    lines.append(f"    return [{_constants_unpack(constants)}]")
    return "\n".join(lines) + "\n"


def _constants_unpack(constants: ConstantRegistry) -> str:
    return ", ".join(str(s) for s in constants.scale + constants.rotor + list(constants.defs))


# -- modules ----------------------------------------------------------------------------------------------------
def urdf_fingerprint(robot: str) -> str:
    """sha256 (first 16 hex digits) of the robot's packaged URDF and yaml: what the generated code derives from."""
    path, _ = resolve_robot(robot)
    digest = hashlib.sha256(path.read_bytes())
    meta = path.with_suffix(".yaml")
    if meta.is_file():
        digest.update(meta.read_bytes())
    return digest.hexdigest()[:16]


def _forward(d: ChainDynamics) -> list[_Output]:
    M = d.mass_matrix()
    h = d.newton_euler(qdd=False)
    rhs = [d.prog.let(d.prog.tau[i] - h[i]) for i in range(d.n)]
    return [_Output(d.ldlt_solve(M, rhs), (d.n,))]


def _flat(rows: list[list[sp.Expr]]) -> list[sp.Expr]:
    return [e for row in rows for e in row]


#: the generated functions, in module order (cheapest first): name -> (docstring, state arguments, outputs)
FUNCTIONS = {
    "mass_matrix": ("M(q) = M_rb(q) + diag(rotor), kg·m², shape (..., n, n).", ["q"],
                    lambda d: [_Output(_flat(d.mass_matrix()), (d.n, d.n))]),
    "gravity": ("G(q) = dV/dq, N·m, shape (..., n).", ["q"], lambda d: [_Output(d.gravity_vector(), (d.n,))]),
    "potential": ("V(q) = g sum m z over the non-base links, J, shape (...,).", ["q"],
                  lambda d: [_Output([d.potential()], ())]),
    "bias": ("C(q, qd) qd + G(q) (Newton-Euler with qdd = 0), N·m, shape (..., n).", ["q", "qd"],
             lambda d: [_Output(d.newton_euler(qdd=False), (d.n,))]),
    "inverse_dynamics": ("tau = M(q) qdd + C(q, qd) qd + G(q) (Newton-Euler, plus rotor qdd), N·m, shape (..., n).",
                         ["q", "qd", "qdd"], lambda d: [_Output(d.newton_euler(), (d.n,))]),
    "mass_matrix_and_bias": ("(M(q), C(q, qd) qd + G(q)) in one pass, shapes (..., n, n) and (..., n).",
                             ["q", "qd"], lambda d: [_Output(_flat(d.mass_matrix()), (d.n, d.n)),
                                                     _Output(d.newton_euler(qdd=False), (d.n,))]),
    "forward_dynamics": ("qdd = M(q)^-1 (tau - C(q, qd) qd - G(q)) (unrolled LDL^T solve), rad/s², shape (..., n).",
                         ["q", "qd", "tau"], _forward),
    "coriolis": ("C(q, qd) (Christoffel symbols of M), N·m·s, shape (..., n, n).", ["q", "qd"],
                 lambda d: [_Output(_flat(d.coriolis()), (d.n, d.n))]),
}


def function_sources(robot: str, names: Sequence[str] | None = None) -> tuple[dict[str, str], ConstantRegistry]:
    """The printed functions (``xp``, ``_floats``, ``_one`` and ``_batch`` variants, name -> source, the
    ``_floats`` unpacking of k left as :data:`CONSTANTS_UNPACK`) of ``robot``, for :data:`FUNCTIONS` in order up
    to the last of ``names`` (default all), and the constants they use."""
    chain = serial_chain(robot)
    constants = ConstantRegistry(chain.n_dof)
    order = list(FUNCTIONS)
    if names is not None:
        unknown = sorted(set(names) - set(order))
        if unknown:
            raise ValueError(f"unknown generated function(s) {unknown}; accepted: {order}")
        order = order[: max(order.index(nm) for nm in names) + 1]
    out = {}
    for fname in order:
        doc, args, outputs = FUNCTIONS[fname]
        dyn = ChainDynamics(chain, constants)  # a fresh program per function (shared constants)
        results = outputs(dyn)
        xp_src, float_src = FunctionPrinter(dyn).function(fname, doc, args, results)
        out[fname], out[fname + "_floats"] = xp_src, float_src
        out[fname + "_one"] = one_source(fname, doc, args, results)
        out[fname + "_batch"] = batch_source(fname, doc, args, results)
    return out, constants


def generate_module(robot: str) -> str:
    """Python source of ``_generated_urdf_<robot>.py``."""
    chain = serial_chain(robot)
    n = chain.n_dof
    sources, constants = function_sources(robot)
    unpack = _constants_unpack(constants)
    funcs = [src.replace(CONSTANTS_UNPACK, unpack) for src in sources.values()]
    funcs.append(constants_source(constants))
    funcs += [step_kernel_source(name, n) for name in STEP_KERNELS]
    header = textwrap.dedent(
        f'''\
        """Generated by armbench.envs.dynamics.urdf_symbolic ({robot}): do not edit by hand; re-run the generator.

        Rigid-body dynamics of {robot}.urdf plus rotor inertia (method: armbench.envs.dynamics.urdf_symbolic).
        ``name(..., p, xp)``: array namespace ``xp`` (numpy or torch), state arrays of shape (..., {n}), parameter
        vector p of shape ({len(PARAM_NAMES)},) or (..., {len(PARAM_NAMES)}) in the order of PARAMS.
        ``name_floats(..., k)``: one state as float sequences, k = constants_floats(p); returns (nested) tuples.
        ``name_one(..., k)``: name_floats on one state of shape ({n},), new arrays out.
        ``name_batch(..., k, out)``: name_floats over states of shape (B, {n}), written into out (B, ...).
        ``rk4_step_batch`` and ``semi_implicit_euler_step_batch``: one integrator step of a batch of arms, in place.
        The _floats, _one, _batch and _step_batch functions are compiled by numba (armbench.envs.dynamics.jit).
        SI units, radians; gravity GRAVITY m/s² along -z of the base frame.
        """

        import math
        from math import cos, sin

        import numpy as np

        from armbench.envs.dynamics.jit import jit

        N_DOF = {n}
        PARAMS = {PARAM_NAMES!r}
        GRAVITY = {chain.gravity!r}
        ROTOR_NOMINAL = {tuple(float(x) for x in chain.rotor)!r}
        URDF_FINGERPRINT = {urdf_fingerprint(robot)!r}
        '''
    )
    return header + "\n\n" + "\n\n".join(funcs)


def generated_path(robot: str) -> Path:
    """Where the generated module of ``robot`` is checked in."""
    return Path(__file__).with_name(f"_generated_urdf_{robot}.py")


def main(robots: Sequence[str] | None = None) -> None:
    from armbench.core.files import write_text_atomically

    for robot in robots or ROBOTS:
        if robot not in ROBOTS:
            raise SystemExit(f"unknown robot {robot!r}; accepted: {list(ROBOTS)}")
        t0 = time.perf_counter()
        source = generate_module(robot)
        path = generated_path(robot)
        write_text_atomically(path, source)
        print(f"wrote {path} ({len(source)} characters, derived in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:] or None)
