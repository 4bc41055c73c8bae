"""The bit-accurate integer golden model of a quantised :class:`~armbench.hdl.dag.Dag` (what the VHDL computes).

Every node ``i`` stores an integer of its format ``formats[i]`` (:class:`~armbench.hdl.fixed.FixedFormat`). Each
operation is computed exactly in integers (its *raw* format, wide enough for any operand values), then re-aligned
to the node's format with the design's rounding and saturated (:func:`~armbench.hdl.fixed.rescale`):

| op | raw result (exact) |
|---|---|
| ``add``/``sub`` | operands left-shifted to the larger fraction F, added: frac F, width max(w + F − f) + 1 |
| ``mul`` | product: frac fa + fb, width wa + wb |
| ``neg`` | −a: frac fa, width wa + 1 |
| ``clamp`` | a clipped to the bounds quantised (nearest, saturating) in a's format |
| ``relu`` | max(a, 0) |
| ``cast``, ``output`` | a (re-aligned to the node's format) |
| a table op | a ROM of 2^A entries, A = min(table_bits, wa), addressed by the top A bits of |
| | a − min_int(a); entry k: f(centre of its bin) quantised to the node's format |
| ``delay`` | the argument's integer at the previous sample (0 after reset); its format is the argument's |
| ``state`` | its next value's integer at the previous sample (``init`` quantised, nearest, after reset); a state |
| | and its next value have one format (the next value's own re-alignment saturates, counted there) |
| ``select`` | a or b (as c's integer is ≥ 0 or not, i.e. its sign bit), left-shifted to the larger fraction F |
| ``sign`` | −1, 0 or +1: frac 0, width 2 |
| ``const`` | the value quantised (nearest) to its format; a constant that saturates is an error |
| ``input`` | the sample quantised to its format by :meth:`QuantisedDag.quantise_inputs` (saturating, counted) |

Integers are int64 when every raw width is ≤ 62 bits, otherwise Python ints (exact either way). With ``state``
nodes, the feedback core (:meth:`~armbench.hdl.dag.Dag.state_partition`) is evaluated sample by sample with the
same integer operations, everything else over all samples at once.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .dag import TABLE_FUNCTIONS, Dag, node_label
from .fixed import INT64_SAFE_BITS, FixedFormat, Rounding, as_ints, check_rounding, clip_ints, rescale_flags

TABLE_OPS = TABLE_FUNCTIONS
DEFAULT_TABLE_BITS = 10


@dataclasses.dataclass
class GoldenResult:
    """Integer value of every node (id → (T,) ints), saturations per node (samples whose re-alignment of that node
    saturated; a clamp's own clipping is the law, not a saturation), the final register state (delay or state node
    id → the integer it holds at the sample after the last), and per sample whether any node that an output or a
    register needs (:meth:`~armbench.hdl.dag.Dag.live_nodes`, what the hardware computes) saturated: the generated
    designs' ``overflow`` output."""

    values: dict[int, np.ndarray]
    overflows: dict[int, int]
    state: dict[int, int]
    overflow_per_sample: np.ndarray  # (T,) bool


class QuantisedDag:
    """A :class:`Dag` with a fixed-point format per node: the golden model of the generated hardware.

    :param dag: the float graph.
    :param formats: node id → format, for every node (``delay`` nodes: the argument's format; ``state`` nodes: their
        next value's format).
    :param rounding: the rounding of every re-alignment (``"nearest"`` = round half up, or ``"truncate"``).
    :param table_bits: address bits of the tables (sin, cos, tanh, the fuzzy memberships).
    :raises ValueError: a node without a format, a delay whose format differs from its argument's (a state: from its
        next value's), a state without a next value, a constant or state init that does not fit its format, an
        unknown op.
    """

    def __init__(self, dag: Dag, formats: Mapping[int, FixedFormat], *, rounding: Rounding = "nearest",
                 table_bits: int = DEFAULT_TABLE_BITS):
        check_rounding(rounding)
        if not (isinstance(table_bits, int) and 1 <= table_bits <= 16):
            raise ValueError(f"table_bits must be an int in 1..16, got {table_bits!r}")
        self.dag, self.rounding, self.table_bits = dag, rounding, table_bits
        self._partition = dag.state_partition()  # raises for a state without a next value
        self._core_function: tuple[Callable, list[int], list[int], list[int]] | None = None
        missing = [i for i in range(len(dag.nodes)) if i not in formats]
        if missing:
            raise ValueError(f"graph {dag.name!r}: no fixed-point format for nodes {missing[:10]}")
        self.formats: dict[int, FixedFormat] = {i: formats[i] for i in range(len(dag.nodes))}
        self.raw: dict[int, FixedFormat] = {}
        self.const_ints: dict[int, int] = {}
        self.clamp_ints: dict[int, tuple[int, int]] = {}
        self.tables: dict[int, np.ndarray] = {}
        self.table_shift: dict[int, int] = {}
        #: state node id → its init value as an integer of its format (the value after reset)
        self.init_ints: dict[int, int] = {}
        nexts = dag.state_next
        for i, node in enumerate(dag.nodes):
            f = self.formats[i]
            a = [self.formats[j] for j in node.args]
            if not f.signed or any(not x.signed for x in a):
                raise ValueError(f"node {node_label(dag, i)}: only signed formats are supported")
            if node.op in ("input", "output", "relu", "cast"):
                self.raw[i] = a[0] if a else f
            elif node.op == "const":
                ints, over = f.quantise(node.param)
                if over:
                    raise ValueError(f"constant {node.param!r} ({node_label(dag, i)}) does not fit its format {f}")
                self.const_ints[i] = int(ints)
                self.raw[i] = f
            elif node.op in ("add", "sub"):
                frac = max(a[0].frac, a[1].frac)
                width = max(x.width + frac - x.frac for x in a) + 1
                self.raw[i] = FixedFormat(width, frac)
            elif node.op == "mul":
                self.raw[i] = FixedFormat(a[0].width + a[1].width, a[0].frac + a[1].frac)
            elif node.op == "neg":
                self.raw[i] = FixedFormat(a[0].width + 1, a[0].frac)
            elif node.op == "clamp":
                lo, hi = (int(a[0].quantise(b)[0]) for b in node.param)
                self.clamp_ints[i] = (lo, hi)
                self.raw[i] = a[0]
            elif node.op == "delay":
                if f != a[0]:
                    raise ValueError(f"delay {node_label(dag, i)} must have its argument's format {a[0]}, got {f}")
                self.raw[i] = f
            elif node.op == "state":
                fx = self.formats[nexts[i]]
                if f != fx:
                    raise ValueError(f"state {node_label(dag, i)} must have its next value's format {fx} "
                                     f"({node_label(dag, nexts[i])}), got {f}")
                ints, over = f.quantise(node.param)
                if over:
                    raise ValueError(f"state {node_label(dag, i)}: init {node.param!r} does not fit its format {f}")
                self.init_ints[i] = int(ints)
                self.raw[i] = f
            elif node.op == "select":
                frac = max(a[1].frac, a[2].frac)
                self.raw[i] = FixedFormat(max(x.width + frac - x.frac for x in a[1:]), frac)
            elif node.op == "sign":
                self.raw[i] = FixedFormat(2, 0)
            elif node.op in TABLE_OPS:
                self._build_table(i, node.op, a[0], f)
                self.raw[i] = f
            else:
                raise ValueError(f"node {node_label(dag, i)}: op {node.op!r} has no fixed-point mapping; supported: "
                                 "input const add sub mul neg clamp relu cast delay state select sign output and the "
                                 f"tables {' '.join(TABLE_OPS)}")
        self.wide = max(r.width for r in self.raw.values()) > INT64_SAFE_BITS
        self.bounds, self.saturates = self._static_bounds()

    def _static_bounds(self) -> tuple[dict[int, tuple[float, float]], dict[int, bool]]:
        """Interval of every node's value implied by the formats (inputs anywhere in theirs) and, per node,
        whether its re-alignment can saturate at all (if not, the VHDL needs no saturation logic there)."""
        bounds: dict[int, tuple[float, float]] = {}
        sat: dict[int, bool] = {}
        for i, node in enumerate(self.dag.nodes):
            f = self.formats[i]
            b = [bounds[j] for j in node.args]
            if node.op == "input":
                raw = (f.min_value, f.max_value)
            elif node.op == "const":
                v = self.const_ints[i] * f.lsb
                raw = (v, v)
            elif node.op == "add":
                raw = (b[0][0] + b[1][0], b[0][1] + b[1][1])
            elif node.op == "sub":
                raw = (b[0][0] - b[1][1], b[0][1] - b[1][0])
            elif node.op == "mul":
                p = [x * y for x in b[0] for y in b[1]]
                raw = (min(p), max(p))
            elif node.op == "neg":
                raw = (-b[0][1], -b[0][0])
            elif node.op == "clamp":
                fa = self.formats[node.args[0]]
                lo, hi = (v * fa.lsb for v in self.clamp_ints[i])
                raw = (min(max(b[0][0], lo), hi), max(min(b[0][1], hi), lo))
            elif node.op == "relu":
                raw = (max(b[0][0], 0.0), max(b[0][1], 0.0))
            elif node.op == "state":  # its next value is built later: anything in its format
                raw = (f.min_value, f.max_value)
            elif node.op == "select":
                if b[0][0] >= 0:  # c never negative: a only
                    raw = b[1]
                elif b[0][1] < 0:
                    raw = b[2]
                else:
                    raw = (min(b[1][0], b[2][0]), max(b[1][1], b[2][1]))
            elif node.op == "sign":
                raw = (float(np.sign(b[0][0])), float(np.sign(b[0][1])))
            elif node.op in TABLE_OPS:
                raw = (float(np.min(self.tables[i])) * f.lsb, float(np.max(self.tables[i])) * f.lsb)
            else:  # delay, cast, output
                raw = b[0]
            # a right shift (rounding or truncating) moves a value by less than one LSB of the target
            src = self.raw[i].frac if node.op in ("add", "sub", "mul", "select", "sign") else (
                self.formats[node.args[0]].frac if node.args else f.frac)
            if src > f.frac and f.width <= 52:  # the bounds rounded like the values (monotonic), exact in float64
                half = 0.5 if self.rounding == "nearest" else 0.0
                q = [math.floor(math.ldexp(v, f.frac) + half) * f.lsb for v in raw]
                sat[i] = q[0] < f.min_value or q[1] > f.max_value
            else:
                slack = f.lsb if src > f.frac else 0.0
                sat[i] = raw[0] - slack < f.min_value or raw[1] + slack > f.max_value
            bounds[i] = (max(raw[0], f.min_value), min(raw[1], f.max_value))
        return bounds, sat

    # -- construction helpers ------------------------------------------------------------------------------------
    def _build_table(self, i: int, op: str, fa: FixedFormat, f: FixedFormat) -> None:
        bits = min(self.table_bits, fa.width)
        shift = fa.width - bits
        k = np.arange(1 << bits)
        centre = fa.min_int + k * (1 << shift) + ((1 << shift) - 1) / 2.0
        ints, _ = f.quantise(TABLE_OPS[op](np.ldexp(centre, -fa.frac)))
        self.tables[i] = ints.astype(object) if f.width > INT64_SAFE_BITS else ints
        self.table_shift[i] = shift

    # -- evaluation ----------------------------------------------------------------------------------------------
    def input_format(self, name: str) -> FixedFormat:
        return self.formats[self.dag.inputs[name]]

    def output_format(self, name: str) -> FixedFormat:
        return self.formats[self.dag.outputs[name]]

    def quantise_inputs(self, inputs: Mapping[str, object]) -> tuple[dict[str, np.ndarray], dict[str, int]]:
        """Float input samples → integers of the input formats (nearest, saturating); (ints, overflows per input)."""
        self._check_names(inputs)
        ints, over = {}, {}
        for name, i in self.dag.inputs.items():
            ints[name], over[name] = self.formats[i].quantise(np.atleast_1d(np.asarray(inputs[name], float)))
        return ints, over

    def _check_names(self, inputs: Mapping[str, object]) -> None:
        missing = [k for k in self.dag.inputs if k not in inputs]
        unknown = [k for k in inputs if k not in self.dag.inputs]
        if missing or unknown:
            raise ValueError(f"graph {self.dag.name!r}: missing inputs {missing}, unknown inputs {unknown}")

    def evaluate_int(self, input_ints: Mapping[str, object], state: Mapping[int, int] | None = None) -> GoldenResult:
        """Integer value of every node for integer input samples (T,) in time order.

        :param state: register (delay or state node) id → the integer it holds at the first sample (default: 0 for
            a delay, the quantised init for a state), i.e. a delay's argument at the sample before the first.
        :raises ValueError: an input integer outside its format.
        """
        self._check_names(input_ints)
        bits = INT64_SAFE_BITS + 1 if self.wide else INT64_SAFE_BITS
        arrays = {k: as_ints(np.atleast_1d(np.asarray(v)), bits) for k, v in input_ints.items()}
        length = max(a.shape[0] for a in arrays.values()) if arrays else 1
        values: dict[int, np.ndarray] = {}
        saturated: dict[int, np.ndarray] = {}  # node → (T,) bool: its re-alignment saturated at that sample
        state = dict(state or {})
        nexts = self.dag.state_next
        before, core, rest = self._partition

        def first(i: int) -> int:
            return int(state.get(i, self.init_ints.get(i, 0)))

        for i in before:
            values[i], saturated[i] = self._node_int(i, values, arrays, length, bits, first(i))
        if core:  # the feedback loop, one sample at a time: the same integer operations, compiled (_compile)
            sample, ext_ids, reg_ids, flag_ids = self._compiled_core()
            position = {i: k for k, i in enumerate(core)}
            ext_columns = [values[j].tolist() for j in ext_ids]
            # a register's first value, then each sample's from the previous one's source: inside the core from the
            # previous call's results, outside it from the source's column one sample back
            sources = [self.dag.loads(i) for i in reg_ids]
            inner = [position.get(x) for x in sources]
            outer = [values[x].tolist() if at is None else None for x, at in zip(sources, inner, strict=True)]
            regs = [first(i) for i in reg_ids]
            rows: list[tuple[int, ...]] = []
            flag_rows: list[tuple[bool, ...]] = []
            for k in range(length):
                if k:
                    last = rows[-1]
                    regs = [last[at] if at is not None else outer[m][k - 1] for m, at in enumerate(inner)]
                out, over = sample([col[k] for col in ext_columns], regs)
                rows.append(out)
                flag_rows.append(over)
            by_node = list(zip(*rows, strict=True))
            for i, col in zip(core, by_node, strict=True):
                values[i] = as_ints(np.array(col, dtype=object), bits)
                saturated[i] = np.zeros(length, dtype=bool)
            for i, col in zip(flag_ids, zip(*flag_rows, strict=True), strict=True):
                saturated[i] = np.array(col, dtype=bool)
        for i in rest:
            if self.dag.nodes[i].op == "state":
                head = as_ints(np.array([first(i)], dtype=object), bits)
                values[i] = as_ints(np.concatenate([head, values[nexts[i]][:-1]]), bits)
                saturated[i] = np.zeros(length, dtype=bool)
            else:
                values[i], saturated[i] = self._node_int(i, values, arrays, length, bits, first(i))
        new_state: dict[int, int] = {}
        for i, node in enumerate(self.dag.nodes):
            if node.op in ("delay", "state"):
                new_state[i] = int(values[self.dag.loads(i)][-1])
        per_sample = np.zeros(length, dtype=bool)
        for i in self.dag.live_nodes():
            per_sample |= saturated[i]
        return GoldenResult({i: values[i] for i in range(len(self.dag.nodes))},
                            {i: int(np.count_nonzero(saturated[i])) for i in range(len(self.dag.nodes))}, new_state,
                            per_sample)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the compiled core (a function made by ``exec``); it is rebuilt on first use."""
        return {**self.__dict__, "_core_function": None}

    def _compiled_core(self) -> tuple[Callable, list[int], list[int], list[int]]:
        """:meth:`_compile` of the feedback core, built once."""
        if self._core_function is None:
            self._core_function = self._compile(self._partition[1])
        return self._core_function

    def _compile(self, nodes: list[int]) -> tuple[Callable, list[int], list[int], list[int]]:
        """One sample of ``nodes`` (in build order) as straight-line Python on ints: the operations of
        :meth:`_node_int` on one sample, without numpy's per-call cost (the feedback core runs sample by sample).

        :returns: (``sample(ext, regs) -> (values of nodes, saturated flags)``, the ids whose values ``ext`` holds
            (the inputs among ``nodes`` and the arguments from outside them, constants excepted), the register
            (delay, state) ids among ``nodes`` whose values ``regs`` holds, the ids whose flags come back, in that
            order).
        """
        inside = set(nodes)
        ext_ids = sorted({j for i in nodes for j in self.dag.nodes[i].args
                          if j not in inside and self.dag.nodes[j].op != "const"}
                         | {i for i in nodes if self.dag.nodes[i].op == "input"})
        names = {j: f"e[{k}]" for k, j in enumerate(ext_ids)}
        reg_ids = [i for i in nodes if self.dag.nodes[i].op in ("delay", "state")]
        namespace: dict[str, Any] = {}
        lines = ["def sample(e, r):"]
        flag_ids = []
        for i in nodes:
            node, f = self.dag.nodes[i], self.formats[i]
            a = [names.get(j) or str(self.const_ints[j]) for j in node.args]
            fa = [self.formats[j] for j in node.args]
            if node.op in ("input", "const"):
                lines.append(f"    v{i} = {names[i] if node.op == 'input' else self.const_ints[i]}")
                names[i] = f"v{i}"
                continue
            names[i] = f"v{i}"
            if node.op in ("delay", "state"):
                lines.append(f"    v{i} = r[{reg_ids.index(i)}]")
                continue
            if node.op in TABLE_OPS:
                namespace[f"T{i}"] = [int(v) for v in self.tables[i]]
                lines.append(f"    v{i} = T{i}[({a[0]} - ({fa[0].min_int})) >> {self.table_shift[i]}]")
                continue
            if node.op in ("add", "sub", "select"):
                frac = self.raw[i].frac
                x, y = (f"({a[k]} << {frac - fa[k].frac})" for k in ((0, 1) if node.op != "select" else (1, 2)))
                raw = (f"{x} + {y}" if node.op == "add" else f"{x} - {y}" if node.op == "sub"
                       else f"{x} if {a[0]} >= 0 else {y}")
            elif node.op == "mul":
                frac, raw = self.raw[i].frac, f"{a[0]} * {a[1]}"
            elif node.op == "neg":
                frac, raw = fa[0].frac, f"-{a[0]}"
            elif node.op == "clamp":
                lo, hi = self.clamp_ints[i]
                frac, raw = fa[0].frac, f"({lo} if {a[0]} < {lo} else {hi} if {a[0]} > {hi} else {a[0]})"
            elif node.op == "relu":
                frac, raw = fa[0].frac, f"({a[0]} if {a[0]} > 0 else 0)"
            elif node.op == "sign":
                frac, raw = 0, f"(({a[0]} > 0) - ({a[0]} < 0))"
            elif node.op in ("output", "cast"):
                frac, raw = fa[0].frac, a[0]
            else:  # pragma: no cover - inputs and constants are never inside, other ops are rejected in __init__
                raise AssertionError(node.op)
            shift = frac - f.frac
            if shift > 0:
                half = f" + {1 << (shift - 1)}" if self.rounding == "nearest" else ""
                raw = f"(({raw}){half}) >> {shift}"
            elif shift < 0:
                raw = f"({raw}) << {-shift}"
            lo, hi = f.min_int, f.max_int
            lines += [f"    t = {raw}", f"    o{i} = t < {lo} or t > {hi}",
                      f"    v{i} = ({lo} if t < {lo} else {hi}) if o{i} else t"]
            flag_ids.append(i)
        lines.append(f"    return ({''.join(f'v{i}, ' for i in nodes)}), ({''.join(f'o{i}, ' for i in flag_ids)})")
        code = compile("\n".join(lines) + "\n", f"<golden {self.dag.name}: {len(nodes)} nodes>", "exec")
        exec(code, namespace)  # noqa: S102
        return namespace["sample"], ext_ids, reg_ids, flag_ids

    def _node_int(self, i: int, values: Mapping[int, np.ndarray], arrays: Mapping[str, np.ndarray], length: int,
                  bits: int, first: int) -> tuple[np.ndarray, np.ndarray]:
        """(integers, (``length``,) bool: saturated at that sample) of node ``i`` (not a state) over ``length``
        samples from its arguments' ``values``; ``first``: a delay's value at the first sample."""
        node = self.dag.nodes[i]
        f = self.formats[i]
        a = [values[j] for j in node.args]
        fa = [self.formats[j] for j in node.args]
        over = np.zeros(length, dtype=bool)
        if node.op == "input":
            v = np.broadcast_to(arrays[node.param], (length,)).copy()
            bad = (v < f.min_int) | (v > f.max_int)
            if np.any(bad):
                raise ValueError(f"input {node.param!r}: integers outside its format {f} "
                                 f"[{f.min_int}, {f.max_int}]")
        elif node.op == "const":
            v = as_ints(np.full(length, self.const_ints[i], dtype=object), bits)
        elif node.op in ("add", "sub"):
            frac = self.raw[i].frac
            x, y = (_shl(a[k], frac - fa[k].frac) for k in range(2))
            v, over = rescale_flags(x + y if node.op == "add" else x - y, frac, f, self.rounding)
        elif node.op == "mul":
            v, over = rescale_flags(a[0] * a[1], self.raw[i].frac, f, self.rounding)
        elif node.op == "neg":
            v, over = rescale_flags(-a[0], fa[0].frac, f, self.rounding)
        elif node.op == "clamp":
            lo, hi = self.clamp_ints[i]
            v, over = rescale_flags(clip_ints(a[0], lo, hi)[0], fa[0].frac, f, self.rounding)
        elif node.op == "relu":
            v, over = rescale_flags(clip_ints(a[0], 0, None)[0], fa[0].frac, f, self.rounding)
        elif node.op in TABLE_OPS:
            addr = (a[0] - fa[0].min_int) >> self.table_shift[i]
            v = self.tables[i][as_ints(addr, INT64_SAFE_BITS)]
        elif node.op == "delay":
            v = np.concatenate([as_ints(np.array([first], dtype=object), bits), a[0][:-1]])
        elif node.op == "select":
            frac = self.raw[i].frac
            x, y = (as_ints(_shl(a[k], frac - fa[k].frac), bits) for k in (1, 2))
            v, over = rescale_flags(np.where(a[0] >= 0, x, y), frac, f, self.rounding)
        elif node.op == "sign":
            v, over = rescale_flags(as_ints((a[0] > 0).astype(np.int64) - (a[0] < 0).astype(np.int64), bits), 0, f,
                                    self.rounding)
        elif node.op in ("output", "cast"):
            v, over = rescale_flags(a[0], fa[0].frac, f, self.rounding)
        else:  # pragma: no cover - rejected in __init__
            raise AssertionError(node.op)
        return as_ints(v, bits), over

    def evaluate(self, inputs: Mapping[str, object]) -> tuple[dict[str, np.ndarray], GoldenResult]:
        """Float inputs → float outputs of the quantised design (and the integer result of every node)."""
        ints, _ = self.quantise_inputs(inputs)
        res = self.evaluate_int(ints)
        out = {name: self.formats[i].to_float(res.values[i]) for name, i in self.dag.outputs.items()}
        return out, res

    def stepper(self) -> GoldenStepper:
        """A per-sample evaluator keeping the delay registers between calls (for closed-loop runs)."""
        return GoldenStepper(self)


class GoldenStepper:
    """One sample at a time through the golden model (registers kept; delays reset to 0, states to their init)."""

    def __init__(self, qdag: QuantisedDag):
        self.qdag = qdag
        #: register (delay, state) id → the integer it holds at the next sample (absent: its value after reset)
        self.state: dict[int, int] = {}
        self._compiled: tuple | None = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the compiled sample function; it is rebuilt on first use."""
        return {**self.__dict__, "_compiled": None}

    def step_int(self, input_ints: Mapping[str, int]) -> dict[str, int]:
        """Output integers for one sample of input integers (input name → int); the registers advance.

        The whole graph runs as one compiled function of the sample (:meth:`QuantisedDag._compile`), the same
        integer operations as :meth:`QuantisedDag.evaluate_int`.

        :raises ValueError: a missing or unknown input, or an integer outside its input's format."""
        qdag = self.qdag
        qdag._check_names(input_ints)
        if self._compiled is None:  # every node, so the values come back indexed by node id
            sample, ext_ids, reg_ids, _ = qdag._compile(list(range(len(qdag.dag.nodes))))
            sources = [qdag.dag.loads(i) for i in reg_ids]
            self._compiled = (sample, ext_ids, reg_ids, sources)
        sample, ext_ids, reg_ids, sources = self._compiled
        ext = []
        for j in ext_ids:
            name, f = qdag.dag.nodes[j].param, qdag.formats[j]
            v = int(input_ints[name])
            if not f.min_int <= v <= f.max_int:
                raise ValueError(f"input {name!r}: integers outside its format {f} [{f.min_int}, {f.max_int}]")
            ext.append(v)
        regs = [int(self.state[i]) if i in self.state else qdag.init_ints.get(i, 0) for i in reg_ids]
        out, _ = sample(ext, regs)
        self.state = {i: out[x] for i, x in zip(reg_ids, sources, strict=True)}
        return {name: out[i] for name, i in qdag.dag.outputs.items()}

    def step(self, inputs: Mapping[str, float]) -> dict[str, float]:
        """:meth:`step_int` on float samples: the inputs quantised to their formats (saturating), the output
        integers as floats (a drop-in for :meth:`FloatStepper.step`, e.g. in a closed loop)."""
        ints, _ = self.qdag.quantise_inputs({k: [v] for k, v in inputs.items()})
        out = self.step_int({k: int(v[0]) for k, v in ints.items()})
        return {k: float(self.qdag.output_format(k).to_float(np.array([v]))[0]) for k, v in out.items()}


class FloatStepper:
    """One sample at a time through the float graph (``Dag.evaluate`` semantics, delay and state registers kept)."""

    def __init__(self, dag: Dag):
        self.dag = dag
        self._split, self._state_inputs, self._state_outputs = split_delays(dag)
        self.reset()

    def reset(self) -> None:
        """Every register back to its value after reset: 0 for a delay, ``init`` for a state."""
        self.state = {d: (float(self.dag.nodes[d].param) if self.dag.nodes[d].op == "state" else 0.0)
                      for d in self._state_inputs}

    def step(self, inputs: Mapping[str, float]) -> dict[str, float]:
        feed = {**{k: float(v) for k, v in inputs.items()},
                **{name: self.state[d] for d, name in self._state_inputs.items()}}
        out = self._split.evaluate(feed)
        self.state = {d: float(out[self._state_outputs[d]][0]) for d in self._state_inputs}
        return {name: float(out[name][0]) for name in self.dag.outputs}


def split_delays(dag: Dag) -> tuple[Dag, dict[int, str], dict[int, str]]:
    """A copy of ``dag`` whose registers (delay and state nodes) are inputs and whose register loads (a delay's
    argument, a state's next value) are extra outputs: one sample of the copy is one sample of ``dag``.

    :returns: (the new graph, register id → its input name, register id → the output name of what it loads).
    :raises ValueError: a state without a next value.
    """
    dag.check_states()
    out = Dag(dag.name + "_split")
    ids: dict[int, int] = {}
    state_in, state_out = {}, {}
    for i, node in enumerate(dag.nodes):
        if node.op in ("delay", "state"):
            state_in[i] = f"__{node.op}{i}"
            ids[i] = out.input(state_in[i])
        elif node.op == "input":
            ids[i] = out.input(node.param)
        elif node.op == "const":
            ids[i] = out.const(node.param)
        elif node.op == "output":
            ids[i] = out.output(node.param, ids[node.args[0]])
        else:
            ids[i] = out._add(node.op, tuple(ids[a] for a in node.args), node.param)
    for i, node in enumerate(dag.nodes):
        if node.op in ("delay", "state"):
            state_out[i] = f"__{node.op}{i}_next"
            out.output(state_out[i], ids[dag.loads(i)])
    return out, state_in, state_out


def sqnr_db(reference: np.ndarray, quantised: np.ndarray) -> float:
    """Signal-to-quantisation-noise ratio 10·log10(Σ ref² / Σ (ref − q)²), dB (inf when identical)."""
    ref = np.asarray(reference, float)
    err = ref - np.asarray(quantised, float)
    p_err = float(np.sum(err * err))
    p_ref = float(np.sum(ref * ref))
    if p_err == 0.0:
        return math.inf
    if p_ref == 0.0:
        return -math.inf
    return 10.0 * math.log10(p_ref / p_err)


def _shl(x: np.ndarray, s: int) -> np.ndarray:
    if s == 0:
        return x
    return x * (1 << s) if x.dtype == object else x << s


__all__ = ["DEFAULT_TABLE_BITS", "TABLE_OPS", "FloatStepper", "GoldenResult", "GoldenStepper", "QuantisedDag",
           "split_delays", "sqnr_db"]
