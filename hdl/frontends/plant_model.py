"""The plant's own model (``model="plant"``) lowered to Dag nodes: the URDF rigid-body model of the PyBullet plant
(:mod:`armbench.envs.dynamics.urdf_symbolic`, rotor inertia included), as the model-based front ends use it.

Entry points::

    plant_terms(dag, robot, q_nodes, qd_nodes) -> (M̂ lower triangle {(i, j): node}, ĥ = Ĉ q̇ + Ĝ nodes)
    plant_inverse_dynamics(dag, robot, q_nodes, qd_nodes, acc_nodes) -> M̂(q)·acc + Ĉ(q, q̇) q̇ + Ĝ(q) nodes
    plant_gravity(dag, robot, q_nodes) -> Ĝ(q) nodes
    plant_mass_pattern(robot) -> M̂'s lower-triangle entries: structural zero, constant (kg·m²) or varying

The URDF model is no closed form but a straight-line program (the unrolled composite rigid body algorithm for M̂
and the recursive Newton–Euler algorithm for the torques; each intermediate a sympy symbol ``t<k>`` defined from
earlier ones, ``c<i>``/``s<i>`` = cos/sin q_i, parameter-only terms constants ``k<j>``). It is lowered as it
stands: the parameters at their nominal values (every ``mass_scale_i`` = 1, ``rotor_i`` the yaml's; the values
:func:`armbench.envs.dynamics.load_model` ``(robot, "urdf")`` holds), the constants folded into numbers, then each
definition of the program's closure becomes the nodes of its expression (:class:`~armbench.hdl.frontends.
smc_full._SharedDag` shares repeated operations): a product by a shared constant factor once, 2·x as x + x, each
sum and product joined shallowest operands first (a Huffman code on the operands' depths in operations, so that
the long recursions stay short), and signs carried to the users of a value instead of a negation of their own
(an operation fewer on a chain; a negation is built only where a negative value itself is needed, as an output),
cos/sin q_i one table node each. The torques of the laws come from Newton–Euler with q̈ = the law's acceleration
command (one pass, cheaper than M̂·a + ĥ); dob-ismc, which factorises M̂, takes M̂ and ĥ (Newton–Euler with q̈ = 0)
from one program. q̇ is narrowed (``cast``, label ``qd{i}_n``) before it enters the program, as the paper model's
lowering narrows it for the multipliers.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp
from armbench.hdl.dag import Dag

from .shift_add import join_lowest, signed_sum
from .smc_full import _SharedDag, constant_factor_groups, unit_factors

#: what each program computes: (mass matrix, Newton–Euler with q̇, with q̈)
KINDS = {"terms": (True, True, False), "inverse": (False, True, True), "gravity": (False, False, False)}


@dataclasses.dataclass(frozen=True)
class PlantProgram:
    """One straight-line program of the plant model, numeric: ``defs`` (symbol → expression of earlier symbols,
    ``q``-trig symbols ``cos``/``sin``, ``qd``, ``qdd`` and numbers, in definition order), ``mass`` (n × n entries;
    empty for programs without M̂) and ``torque`` (n entries: ĥ for "terms", the inverse dynamics for "inverse",
    Ĝ for "gravity")."""

    n: int
    cos: tuple[sp.Symbol, ...]
    sin: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]
    defs: tuple[tuple[sp.Symbol, sp.Expr], ...]
    mass: tuple[tuple[sp.Expr, ...], ...]
    torque: tuple[sp.Expr, ...]


@functools.lru_cache(maxsize=8)
def plant_program(robot: str, kind: str) -> PlantProgram:
    """``robot``'s plant model as the numeric straight-line program ``kind`` (:data:`KINDS`), the closure of its
    outputs only."""
    from armbench.envs.dynamics import load_model
    from armbench.envs.dynamics.urdf_symbolic import ChainDynamics, serial_chain

    if kind not in KINDS:
        raise ValueError(f"unknown plant program {kind!r}; accepted: {list(KINDS)}")
    with_mass, with_qd, with_qdd = KINDS[kind]
    dyn = ChainDynamics(serial_chain(robot))
    prog, reg = dyn.prog, dyn.prog.constants
    mass = dyn.mass_matrix() if with_mass else []
    torque = dyn.newton_euler(qd=with_qd, qdd=with_qdd)
    params = np.asarray(load_model(robot, "urdf").params.array, dtype=np.float64)
    n = dyn.n
    values: dict[sp.Symbol, sp.Expr] = {s: sp.Float(float(v)) for s, v in
                                        zip([*reg.scale, *reg.rotor], params, strict=True)}
    for k, expr in reg.defs.items():  # definition order: each constant only uses earlier ones
        values[k] = sp.Float(float(expr.xreplace(values)))
    outputs = [e for row in mass for e in row] + list(torque)
    defs = tuple((s, prog.defs[s].xreplace(values)) for s in prog.closure(outputs))
    fold = [sp.sympify(e).xreplace(values) for e in outputs]
    return PlantProgram(n, tuple(prog.cos), tuple(prog.sin), tuple(prog.qd), tuple(prog.qdd), defs,
                        tuple(tuple(fold[i * n:(i + 1) * n]) for i in range(len(mass))), tuple(fold[n * len(mass):]))


class _SignedLowering:
    """The program's expressions (sums, products with a numeric coefficient, integer powers, numbers, symbols) →
    (node, sign) pairs: the value is sign·node, so a negation rides on the users (an add becomes a sub) instead of
    being an operation of its own."""

    def __init__(self, dag: Dag, env: Mapping[sp.Symbol, int]):
        self.dag = _SharedDag(dag)
        self.values: dict[sp.Expr, tuple[int, int]] = {s: (n, 1) for s, n in env.items()}
        self._depth: dict[int, int] = {}

    def depth(self, node: int) -> int:
        """Operations on the longest path from an input, constant or register to ``node`` (built bottom-up, so
        every argument's depth is known)."""
        if node not in self._depth:
            args = self.dag.base.nodes[node].args
            self._depth[node] = 1 + max(self.depth(a) for a in args) if args else 0
        return self._depth[node]

    def node(self, e: sp.Expr) -> int:
        """A node holding the value of ``e`` (a negation built if its sign is negative)."""
        n, sign = self.value(e)
        return n if sign > 0 else self.dag.neg(n)

    def value(self, e: sp.Expr) -> tuple[int, int]:
        e = sp.sympify(e)
        if e not in self.values:
            self.values[e] = self._lower(e)
        return self.values[e]

    def _lower(self, e: sp.Expr) -> tuple[int, int]:
        d = self.dag
        if e.is_Number:
            v = float(e)
            return d.const(abs(v)), (-1 if v < 0 else 1)
        if e.is_Symbol:
            raise ValueError(f"free symbol {e} has no node")
        if e.is_Add:
            terms: list[tuple[int, int]] = []
            for c, members in constant_factor_groups(e).items():
                if c == 1.0 or len(members) == 1:
                    terms += [self.value(m * sp.Float(c) if c != 1.0 else m) for m in members]
                else:
                    n, sign = self._sum([self.value(m) for m in members])
                    terms.append((self._scale(n, c), sign))
            return self._sum(terms)
        if e.is_Mul or e.is_Pow:
            c, rest = e.as_coeff_Mul()
            n, sign = self._product([self.value(f) for f in unit_factors(rest)])
            return self._scale(n, abs(float(c))), sign * (-1 if c < 0 else 1)
        raise ValueError(f"cannot lower {type(e).__name__} {e} (the plant program has sums, products and powers)")

    def _scale(self, n: int, c: float) -> int:
        """c·n for c ≥ 0: none for 1, an add for 2, else a product by the constant."""
        if c == 1.0:
            return n
        if c == 2.0:
            return self.dag.add(n, n)
        return self.dag.mul(n, self.dag.const(c))

    def _join(self, items: list[tuple[int, int]], combine) -> tuple[int, int]:
        """(node, sign) items joined two shallowest first (:func:`~armbench.hdl.frontends.shift_add.join_lowest`)."""
        _, sign, node = join_lowest([(self.depth(n), s, n) for n, s in items], combine)
        return node, sign

    def _sum(self, items: list[tuple[int, int]]) -> tuple[int, int]:
        return self._join(items, signed_sum(self.dag))

    def _product(self, items: list[tuple[int, int]]) -> tuple[int, int]:
        return self._join(items, lambda a, sa, b, sb: (self.dag.mul(a, b), sa * sb))


def _lower(dag: Dag, program: PlantProgram, q_nodes: Sequence[int], qd_nodes: Sequence[int] | None,
           acc_nodes: Sequence[int] | None) -> tuple[_SignedLowering, list[int], list[list[int | None]]]:
    """(the lowering, torque nodes, M̂ nodes or None for a structural zero) of ``program`` on ``dag``."""
    n = program.n
    if len(q_nodes) != n or (qd_nodes is not None and len(qd_nodes) != n) or (
            acc_nodes is not None and len(acc_nodes) != n):
        raise ValueError(f"the plant model has {n} joints: give {n} nodes per joint signal")
    used: set[sp.Symbol] = set()
    for _, e in program.defs:
        used |= e.free_symbols
    for e in [*program.torque, *(x for row in program.mass for x in row)]:
        used |= sp.sympify(e).free_symbols
    env: dict[sp.Symbol, int] = {}
    for i in range(n):
        if program.cos[i] in used:
            env[program.cos[i]] = dag.cos(q_nodes[i])
        if program.sin[i] in used:
            env[program.sin[i]] = dag.sin(q_nodes[i])
        if program.qd[i] in used:
            if qd_nodes is None:  # pragma: no cover - the programs without q̇ never use it
                raise AssertionError("plant program uses q̇")
            env[program.qd[i]] = dag.set_label(dag.cast(qd_nodes[i]), f"qd{i + 1}_n")
        if program.qdd[i] in used:
            if acc_nodes is None:  # pragma: no cover - the programs without q̈ never use it
                raise AssertionError("plant program uses q̈")
            env[program.qdd[i]] = acc_nodes[i]
    low = _SignedLowering(dag, env)
    for s, e in program.defs:
        low.values[s] = low.value(e)
    torque = [low.node(e) for e in program.torque]
    mass = [[None if sp.sympify(e) == 0 else low.node(e) for e in row] for row in program.mass]
    return low, torque, mass


def plant_terms(dag: Dag, robot: str, q_nodes: Sequence[int], qd_nodes: Sequence[int]
                ) -> tuple[dict[tuple[int, int], int], list[int]]:
    """(M̂(q)'s lower triangle (i ≥ j, structural zeros absent) → node in kg·m², ĥ = Ĉ(q, q̇) q̇ + Ĝ(q) per joint in
    N·m) of ``robot``'s plant model, from one program."""
    _, h, mass = _lower(dag, plant_program(robot, "terms"), q_nodes, qd_nodes, None)
    m = {(i, j): mass[i][j] for i in range(len(mass)) for j in range(i + 1) if mass[i][j] is not None}
    return m, h


def plant_inverse_dynamics(dag: Dag, robot: str, q_nodes: Sequence[int], qd_nodes: Sequence[int],
                           acc_nodes: Sequence[int]) -> list[int]:
    """Nodes of M̂(q)·acc + Ĉ(q, q̇) q̇ + Ĝ(q) (N·m), one per joint, by the plant model's Newton–Euler pass."""
    return _lower(dag, plant_program(robot, "inverse"), q_nodes, qd_nodes, acc_nodes)[1]


def plant_gravity(dag: Dag, robot: str, q_nodes: Sequence[int]) -> list[int]:
    """Nodes of Ĝ(q) (N·m), one per joint, of the plant model."""
    return _lower(dag, plant_program(robot, "gravity"), q_nodes, None, None)[1]


def plant_mass_pattern(robot: str) -> Mapping[tuple[int, int], float | None]:
    """M̂'s lower triangle (i ≥ j) in the plant model: (i, j) → its value (kg·m²) if it is a constant, None if it
    varies with q; structural zeros absent."""
    program = plant_program(robot, "terms")
    out: dict[tuple[int, int], float | None] = {}
    for i in range(program.n):
        for j in range(i + 1):
            e = sp.sympify(program.mass[i][j])
            if e != 0:
                out[(i, j)] = float(e) if e.is_Number else None
    return out


__all__ = ["KINDS", "PlantProgram", "plant_gravity", "plant_inverse_dynamics", "plant_mass_pattern",
           "plant_program", "plant_terms"]
