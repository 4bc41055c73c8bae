"""A time-multiplexed ("sequential") VHDL datapath for a :class:`~armbench.hdl.golden.QuantisedDag`: fewest resources
within a latency budget.

A 1 kHz control loop has 1 ms per sample, so the nanoseconds of a fully parallel pipeline (:mod:`armbench.hdl.vhdl`)
buy nothing while its area (one adder or multiplier per node) is large. Here the graph is a *program* run on
``units`` shared ALUs, one operation per ALU per clock cycle, with the same entity interface (ports, ``strobe``,
``valid``, synchronous ``rst``) as the pipeline, so the same testbenches drive it.

Micro-operations
    Every node becomes one ALU operation (a clamp two: ``max`` with its lower bound, then ``min`` with its upper
    bound and the re-alignment), computing exactly what the golden model computes::

        pre  = A op (B << l)        op: ADD, SUB, RSUB (B<<l − A), MAX, MIN; or MUL (A·B); or TAB;
                                    or GATE (A where B ≥ 0, else 0)
        r    = round(pre · 2^−s)    the golden model's rounding ("nearest": add 2^(s−1), shift; "truncate": floor)
        out  = saturate(r, w bits)  or, for TAB, ROM[table, r]

    A and B are read from the register file, the held inputs, the delay and state registers, or the port's constant
    table
    (0, 1, clamp bounds, graph constants; indexed by the operand's address field). add/sub align their operands by
    shifting one of them (``l``); a product by a constant with at most two non-zero signed digits (2^p ± 2^q, a
    power of two) is ``x ± (x << (p−q))`` with the rest of the constant folded into ``s``, so it takes no
    multiplier (smc-cf's and pd's shift-add gains need none at all); every other product goes to the unit's
    multiplier. A table node (sin, cos, tanh, a fuzzy membership) adds 2^(w−1) (the constant 1 shifted)
    to its argument and shifts it right by the golden model's table shift (no rounding): that is the address in the
    node's table; all tables are one ROM (block RAM), read only by unit 0.

Feedback and switching (the cheapest lowerings: no read port, register or comparator of their own)
    ``sign(a)`` = max(min(a, 1), −1) on a's integer: two compare-selects (MIN with the constant 1 into a temporary,
    MAX with −1 and the re-alignment from frac 0). ``select(c, a, b)`` uses the one extra op code, GATE: A where B
    (here c) is ≥ 0, else 0 (c's sign bit zeroes A after the carry chain; only ALUs that run a GATE have it). With
    F the larger fraction of a and b: b the constant 0 → GATE(a, c) (pid's ``select(first, e·Ts, 0)``: one op);
    a = 0 → b − GATE(b, c); otherwise d = a − b at F (exact), then b + GATE(d, c), re-aligned from F as the golden
    model does; a constant c picks its branch when the program is built. A third operand port or a compare flag
    would cost a multiplexer per operand source or pin two ops to consecutive cycles on one ALU.
    ``state``: a register like a delay's (the same move, issued after every reader of the old value), loading the
    state's next value (``dag.state_next``, the same format) and reset to its init integer (``init_ints``); a state
    whose next value is a register (a delay, a state, itself) moves a copy taken into the register file first, so
    two states loading each other never wait for each other's move.

ALU pipeline (every operation, ``UNIT_LATENCY`` = 6 cycles from issue to the result's first use)
    cycle t: operands read (LUT-RAM register file, asynchronous) and registered; t+1: B shifted by ``l`` (and the
    product registered); t+2: the add/sub/compare-select (one carry chain: x + (y xor sub) + sub); t+3: the
    rescale shift (pre·2^(1−s), one barrel shifter for both directions); t+4: the rounding add (and the ROM read);
    t+5: saturation (a mask of w from the microcode: no comparators; left out of an ALU whose results the formats
    prove to fit, as in smc-cf's exact shift-add sums) into the register-file write, a delay or state register or
    an output's staging register.

Microcode
    A ROM (block RAM, at least :data:`UCODE_MIN_DEPTH` words so that Yosys maps it to DP16KD) with one word per
    cycle of the program: per unit, the operand selects and addresses, op, shifts, saturation mask, table,
    destination. A counter, started by ``strobe``, addresses it; the words after the program are no-ops. The
    block RAM's output is copied into a fabric register before use (its clock-to-out is 5.6 ns). Outputs are
    written to staging registers and copied to the output ports with ``valid``, ``LATENCY`` cycles after the strobe
    edge; the delay and state registers are written by one move each, issued after every reader of the old value
    (so the next sample sees the new one, as in the golden model); ``rst`` sets delays to 0 and states to their
    init.

Schedule and registers
    List scheduling (:func:`schedule`) on the micro-operations' dependencies (a result is usable ``UNIT_LATENCY``
    cycles after its issue; a delay's move not before its last reader), at most ``units`` per cycle, tables on
    unit 0. Candidates: every unit count up to ``units``, two priorities (program order; longest path to the end),
    with and without a register-pressure limit (:data:`SLOT_LIMIT` = 16 live values per bank, one LUT RAM deep:
    an op that would exceed it waits). Without a budget the shortest wins, so the latency never grows with
    ``units``; with a latency budget the cheapest within it (fewest units, then fewest 16-word RAMs). Each unit
    writes its own register-file bank (one write port per LUT RAM); a value's slot is free again after its last
    read (interval colouring: as many slots as values live at once).

Timing: strobe at edge E0; the op of program cycle t is issued in clock cycle t + FETCH_CYCLES; LATENCY = last
issue + FETCH_CYCLES + UNIT_LATENCY + 1 (the copy of the staged outputs to the ports, with ``valid``).

Strobe, reset and status (the ports of :func:`~armbench.hdl.vhdl.entity_declaration`)
    A strobe is accepted only when no program runs: one fewer than LATENCY + 1 cycles after the last accepted
    strobe (up to and including the edge where ``valid`` rises) is ignored (the inputs are not sampled, the
    program goes on) and counted in ``missed_count``. ``rst`` stops the program: the microcode address is the
    no-op word and the fetched word's copy is cleared, so that no word of the interrupted program reaches the
    ALUs; delays, states, outputs, ``valid`` and the counters take their reset values. Saturation is the mask of
    w and a bit from the microcode (both 0 for an operation whose result the formats prove to fit), and the same
    test gives the ALU's saturation flag at t+5; a sticky bit ORs the flags of a sample's operations (cleared by
    its strobe) into ``overflow``, latched with ``valid`` (the golden model's ``overflow_per_sample``: each node's
    last operation is its re-alignment, exactly the golden model's).

New ops slot in through :data:`_LOWER` (op name → lowering function returning micro-ops); registers are the ops of
:data:`STATE_OPS`, each written by a move. An op with no lowering is refused with a ValueError naming it.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import re
import weakref
from collections.abc import Callable, Mapping

from .dag import node_label
from .golden import TABLE_OPS, QuantisedDag
from .vhdl import (
    VhdlDesign,
    architecture_end,
    bit_string,
    dsp_blocks,
    entity_declaration,
    handshake_header_lines,
    port_names,
    status_reset_lines,
    status_signal_lines,
    status_update_lines,
    vhdl_name,
)

GENERATOR = "armbench.hdl.sequential"
GENERATOR_VERSION = "2"
# the microcode ROM has at least this many words (no-ops after the program): Yosys maps a ROM this deep to block RAM
# (DP16KD, 512 words of 36 bits) rather than to LUTs
UCODE_MIN_DEPTH = 512
FETCH_CYCLES = 1  # the microcode word is copied from the block RAM's output into a fabric register before use
SLOT_LIMIT = 16  # live values per bank the pressure-limited schedules keep to: one LUT RAM (16 words) deep
UNIT_LATENCY = 6  # cycles from an operation's issue to the first cycle its result can be read
OPS = ("ADD", "SUB", "RSUB", "MAX", "MIN", "MUL", "TAB", "GATE")  # ALU op codes, in encoding order
SOURCE_OPS = ("input", "const")  # nodes that are operands, never operations
STATE_OPS = ("delay", "state")  # registers written once per sample, by a move, from their argument / next value
PRIORITIES = ("order", "critical")

# an operand or result: ("n", node) a node's value, ("t", node) a clamp's intermediate max(a, lo) or a sign's
# min(a, 1) (a's width), ("x", node, tag, width) another intermediate of a node's lowering (a select's difference
# and gated difference, a state's copied next value), ("zero",), ("one",), ("c", value, width) a constant integer
# of that width (a clamp bound, sign's −1)
Value = tuple


@dataclasses.dataclass
class MicroOp:
    """One ALU operation: ``pre = a op (b << l)`` (or a·b, or a table address), ``round(pre·2^-s)`` saturated to
    ``w`` bits. ``dest``: ("rf", value) a register-file value, ("delay", node) or ("out", node)."""

    op: str
    a: Value
    b: Value
    l: int  # noqa: E741 - the shift of B, as in the module docstring
    s: int
    w: int
    dest: tuple
    node: int
    pre_width: int  # bits of ``pre`` (exact for any operands in their formats)
    table: int | None = None
    saturates: bool = True  # False where the formats prove that the result fits w bits (no saturation logic)
    after: tuple[int, ...] = ()  # micro-ops this one must not issue before (same cycle allowed): a move's readers

    @property
    def result_width(self) -> int:
        """Bits of round(pre·2^-s) before saturation (a rounding carry included)."""
        return self.pre_width + max(-self.s, 0) + 1


@dataclasses.dataclass
class Schedule:
    """The program: micro-ops, their issue cycles and units, register-file slots, latency (clock cycles)."""

    ops: list[MicroOp]
    issue: list[int]
    unit: list[int]
    units: int  # ALUs the design has (≤ the number asked for)
    slots: dict[Value, tuple[int, int]]  # register-file value → (bank = unit, slot)
    bank_sizes: list[int]  # slots used per bank
    preds: list[list[tuple[int, int]]]  # per op: (op, minimum issue distance in cycles)
    priority: str

    @property
    def length(self) -> int:
        """Cycles of the program: last issue + 1."""
        return max(self.issue, default=-1) + 1

    @property
    def latency(self) -> int:
        """Clock cycles from the strobe edge to ``valid``."""
        return max((t + UNIT_LATENCY for t in self.issue), default=0) + 1 + FETCH_CYCLES

    def live_interval(self, value: Value) -> tuple[int, int] | None:
        """(first, last) cycle in which ``value`` must be in its slot: from its write to its last read."""
        producer = next(k for k, op in enumerate(self.ops) if op.dest == ("rf", value))
        reads = [self.issue[k] for k, op in enumerate(self.ops) if value in (op.a, op.b)]
        if not reads:
            return None
        return self.issue[producer] + UNIT_LATENCY, max(reads)


# -- lowering: nodes → micro-ops -------------------------------------------------------------------------------------
def _value_width(qdag: QuantisedDag, v: Value) -> int:
    if v[0] == "x":
        return v[3]
    if v[0] in ("n", "t"):
        node = qdag.dag.nodes[v[1]]
        return qdag.formats[node.args[0] if v[0] == "t" else v[1]].width
    if v[0] == "c":
        return v[2]
    return 2  # zero, one


def two_digits(v: int) -> list[tuple[int, int]] | None:
    """The non-adjacent form of the integer ``v`` as [(sign, exponent)], largest first, when it has at most two
    non-zero digits (a product by ``v`` is then one shift-add); None otherwise."""
    digits, e, k = [], 0, v
    while k:
        if k & 1:
            d = 2 - (k & 3)  # ±1: the NAF digit
            digits.append((d, e))
            k -= d
        k >>= 1
        e += 1
    return list(reversed(digits)) if len(digits) <= 2 else None


def _op(qdag: QuantisedDag, op: str, a: Value, b: Value, l: int, s: int, w: int, dest: tuple, node: int,  # noqa: E741
        table: int | None = None) -> MicroOp:
    wa, wb = _value_width(qdag, a), _value_width(qdag, b)
    if op in ("ADD", "SUB", "RSUB"):
        pre = max(wa, wb + l) + 1
    elif op in ("MAX", "MIN"):
        pre = max(wa, wb) + 1
    elif op == "MUL":
        pre = wa + wb
    elif op == "GATE":  # A or 0
        pre = wa + 1
    else:  # TAB: a + 2^(wa-1), in [0, 2^wa)
        pre = wa + 1
    return MicroOp(op, a, b, l, s, w, dest, node, pre, table, saturates=bool(qdag.saturates[node]) and op != "TAB")


def _lower_sum(qdag, i, node, dest):
    a, b = node.args
    fa, fb = qdag.formats[a].frac, qdag.formats[b].frac
    frac = max(fa, fb)
    s = frac - qdag.formats[i].frac
    w = qdag.formats[i].width
    if fa >= fb:  # b has fewer fraction bits: shift it
        return [_op(qdag, "ADD" if node.op == "add" else "SUB", ("n", a), ("n", b), frac - fb, s, w, dest, i)]
    # shift a: a·2^l + b, or a·2^l − b = RSUB
    return [_op(qdag, "ADD" if node.op == "add" else "RSUB", ("n", b), ("n", a), frac - fa, s, w, dest, i)]


def _lower_mul(qdag, i, node, dest):
    f = qdag.formats[i]
    a, b = node.args
    s = qdag.formats[a].frac + qdag.formats[b].frac - f.frac
    for c, x in ((b, a), (a, b)):
        if qdag.dag.nodes[c].op != "const":
            continue
        v = qdag.const_ints[c]
        if v == 0:
            return [_op(qdag, "ADD", ("zero",), ("zero",), 0, 0, f.width, dest, i)]
        digits = two_digits(v)
        if digits is None:
            continue
        xv = ("n", x)
        if len(digits) == 1:
            (sign, p), = digits
            if sign > 0:
                return [_op(qdag, "ADD", xv, ("zero",), 0, s - p, f.width, dest, i)]
            return [_op(qdag, "SUB", ("zero",), xv, 0, s - p, f.width, dest, i)]
        (s1, p), (s2, q) = digits
        d = p - q
        if s1 > 0 and s2 > 0:  # x·2^d + x
            return [_op(qdag, "ADD", xv, xv, d, s - q, f.width, dest, i)]
        if s1 > 0:  # x·2^d − x
            return [_op(qdag, "RSUB", xv, xv, d, s - q, f.width, dest, i)]
        if s2 > 0:  # x − x·2^d
            return [_op(qdag, "SUB", xv, xv, d, s - q, f.width, dest, i)]
    # a multiplier; the wider operand on A (the unit's multiplier is as wide as its widest operands)
    if qdag.formats[b].width > qdag.formats[a].width:
        a, b = b, a
    return [_op(qdag, "MUL", ("n", a), ("n", b), 0, s, f.width, dest, i)]


def _lower_unary(qdag, i, node, dest):
    a = node.args[0]
    fa, f = qdag.formats[a], qdag.formats[i]
    s = fa.frac - f.frac
    if node.op == "neg":
        return [_op(qdag, "SUB", ("zero",), ("n", a), 0, s, f.width, dest, i)]
    if node.op == "relu":
        return [_op(qdag, "MAX", ("n", a), ("zero",), 0, s, f.width, dest, i)]
    if node.op == "clamp":
        lo, hi = qdag.clamp_ints[i]
        tmp = ("t", i)
        first = _op(qdag, "MAX", ("n", a), ("c", lo, fa.width), 0, 0, fa.width, ("rf", tmp), i)
        first.saturates = False  # max(a, lo) is in a's format
        return [first, _op(qdag, "MIN", tmp, ("c", hi, fa.width), 0, s, f.width, dest, i)]
    # cast, output: re-alignment only
    return [_op(qdag, "ADD", ("n", a), ("zero",), 0, s, f.width, dest, i)]


def _lower_table(qdag, i, node, dest, tables):
    a = node.args[0]
    wa = qdag.formats[a].width
    key = tuple(int(v) for v in qdag.tables[i])
    t = tables.setdefault(key, len(tables))
    return [_op(qdag, "TAB", ("n", a), ("one",), wa - 1, qdag.table_shift[i], qdag.formats[i].width, dest, i, t)]


def _lower_sign(qdag, i, node, dest):
    """sign(a) = max(min(a, 1), −1) on a's integer (two compare-selects, no op code of its own), re-aligned from
    frac 0 to the node's format."""
    a = node.args[0]
    fa, f = qdag.formats[a], qdag.formats[i]
    tmp = ("t", i)
    first = _op(qdag, "MIN", ("n", a), ("one",), 0, 0, fa.width, ("rf", tmp), i)
    first.saturates = False  # min(a, 1) is in a's format
    return [first, _op(qdag, "MAX", tmp, ("c", -1, 2), 0, -f.frac, f.width, dest, i)]


def _lower_select(qdag, i, node, dest):
    """select(c, a, b): GATE(x, c) = x where c ≥ 0, else 0 (c's sign bit zeroes the ALU's A operand). With F the
    larger fraction of a and b: b = 0 → GATE(a, c); a = 0 → b − GATE(b, c); else d = a − b (at F, exact),
    b + GATE(d, c); a constant c picks its branch statically. Then the re-alignment from F, as the golden model."""
    c, a, b = node.args
    fa, fb, f = qdag.formats[a].frac, qdag.formats[b].frac, qdag.formats[i]
    frac = max(fa, fb)
    s = frac - f.frac

    def zero(j: int) -> bool:
        return qdag.dag.nodes[j].op == "const" and qdag.const_ints[j] == 0

    if qdag.dag.nodes[c].op == "const":  # the branch is known: a re-alignment of it
        x, fx = (a, fa) if qdag.const_ints[c] >= 0 else (b, fb)
        return [_op(qdag, "ADD", ("n", x), ("zero",), 0, fx - f.frac, f.width, dest, i)]
    if zero(b):  # a where c ≥ 0, else 0: one GATE (a·2^(F−fa) re-aligned from F = a re-aligned from fa)
        return [_op(qdag, "GATE", ("n", a), ("n", c), 0, fa - f.frac, f.width, dest, i)]
    if zero(a):  # b − (b where c ≥ 0, else 0)
        wb = qdag.formats[b].width
        g = _op(qdag, "GATE", ("n", b), ("n", c), 0, 0, wb, ("rf", ("x", i, "gate", wb)), i)
        g.saturates = False
        return [g, _op(qdag, "SUB", ("n", b), g.dest[1], 0, fb - f.frac, f.width, dest, i)]
    if fa >= fb:  # d = a − b·2^(F−fb)
        d = _op(qdag, "SUB", ("n", a), ("n", b), frac - fb, 0, 0, ("rf", None), i)
    else:  # d = a·2^(F−fa) − b
        d = _op(qdag, "RSUB", ("n", b), ("n", a), frac - fa, 0, 0, ("rf", None), i)
    wd = d.pre_width
    d.w, d.dest, d.saturates = wd, ("rf", ("x", i, "diff", wd)), False
    g = _op(qdag, "GATE", d.dest[1], ("n", c), 0, 0, wd, ("rf", ("x", i, "gate", wd)), i)
    g.saturates = False
    # b·2^(F−fb) + (d where c ≥ 0, else 0): a or b at F
    return [d, g, _op(qdag, "ADD", g.dest[1], ("n", b), frac - fb, s, f.width, dest, i)]


_LOWER: dict[str, Callable] = {"add": _lower_sum, "sub": _lower_sum, "mul": _lower_mul, "neg": _lower_unary,
                               "relu": _lower_unary, "clamp": _lower_unary, "cast": _lower_unary,
                               "output": _lower_unary, "sign": _lower_sign, "select": _lower_select}


def lower(qdag: QuantisedDag) -> tuple[list[MicroOp], list[tuple[int, ...]]]:
    """(micro-ops in program order, the ROM tables by index): every node that an output or a register (delay,
    state) needs, as ALU operations, plus one move per register (see the module docstring).

    :raises ValueError: a node whose op the sequential datapath does not map (naming the op)."""
    dag = qdag.dag
    nexts = dag.state_next
    needed = dag.live_nodes()  # dead nodes (read by nothing that reaches an output or a register): no operation
    consumers: dict[int, int] = {}
    for n in dag.nodes:
        for j in n.args:
            consumers[j] = consumers.get(j, 0) + 1
    ops: list[MicroOp] = []
    tables: dict[tuple[int, ...], int] = {}
    for i, node in enumerate(dag.nodes):
        if i not in needed or node.op in SOURCE_OPS or node.op in STATE_OPS:
            continue
        dest = ("out", i) if node.op == "output" else ("rf", ("n", i))
        if node.op in TABLE_OPS:
            ops += _lower_table(qdag, i, node, dest, tables)
        elif node.op in _LOWER:
            ops += _LOWER[node.op](qdag, i, node, dest)
        else:
            raise ValueError(f"node {node_label(dag, i)}: op {node.op!r} has no mapping in the sequential datapath; "
                             f"mapped: {' '.join([*SOURCE_OPS, *STATE_OPS, *_LOWER, *TABLE_OPS])}")
    # a state whose next value is itself a register (delay or state) moves a copy of it, taken before any move
    # (two states loading each other would otherwise each wait for the other's move)
    source: dict[int, Value] = {}
    for i, node in enumerate(dag.nodes):
        if node.op == "state":
            x = nexts[i]
            source[i] = ("n", x)
            if dag.nodes[x].op in STATE_OPS:
                w = qdag.formats[i].width
                copy = _op(qdag, "ADD", ("n", x), ("zero",), 0, 0, w, ("rf", ("x", i, "next", w)), i)
                copy.saturates = False
                ops.append(copy)
                source[i] = copy.dest[1]
    # the registers' moves: the new value, after every read of the old one (a later delay's move may read an
    # earlier register: reverse order keeps the list topological). A state and its next value share one format.
    for i in reversed(range(len(dag.nodes))):
        node = dag.nodes[i]
        if node.op in STATE_OPS:
            new = source[i] if node.op == "state" else ("n", node.args[0])
            move = _op(qdag, "ADD", new, ("zero",), 0, 0, qdag.formats[i].width, ("delay", i), i)
            move.saturates = False
            ops.append(move)
    for op in ops:
        if op.dest[0] == "delay":
            op.after = tuple(k for k, other in enumerate(ops) if ("n", op.dest[1]) in (other.a, other.b))
    return ops, [k for k, _ in sorted(tables.items(), key=lambda kv: kv[1])]


# -- scheduling ------------------------------------------------------------------------------------------------------
def _dependencies(ops: list[MicroOp]) -> list[list[tuple[int, int]]]:
    producer = {op.dest[1]: k for k, op in enumerate(ops) if op.dest[0] == "rf"}
    preds = []
    for op in ops:
        p = [(producer[v], UNIT_LATENCY) for v in {op.a, op.b} if v in producer]
        p += [(r, 0) for r in op.after]
        preds.append(p)
    return preds


def _list_schedule(ops: list[MicroOp], preds: list[list[tuple[int, int]]], units: int,
                   priority: str, limit: int | None = None) -> tuple[list[int], list[int]]:
    """(issue cycle, unit) per op. With ``limit``, an op that would make more than ``limit`` × ``units`` values
    live waits, unless nothing has issued for a whole unit latency (waiting would not free any)."""
    n = len(ops)
    reads: dict[Value, int] = {}  # register-file value → ops still to read it
    produced = {op.dest[1] for op in ops if op.dest[0] == "rf"}
    for op in ops:
        for v in {op.a, op.b} & produced:
            reads[v] = reads.get(v, 0) + 1
    live, last_issue = 0, -UNIT_LATENCY - 1

    def delta(op: MicroOp) -> int:
        freed = sum(1 for v in {op.a, op.b} & produced if reads[v] == 1)
        return int(op.dest[0] == "rf" and reads.get(op.dest[1], 0) > 0) - freed

    succs: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for k, p in enumerate(preds):
        for j, lat in p:
            succs[j].append((k, lat))
    if priority == "critical":  # longest path to the end (cycles), then program order
        height = [0] * n
        for k in reversed(range(n)):  # program order is topological
            height[k] = max((lat + height[c] for c, lat in succs[k]), default=UNIT_LATENCY)
        key = [(-height[k], k) for k in range(n)]
    else:
        key = [(k,) for k in range(n)]
    waiting = [len(p) for p in preds]
    earliest = [0] * n
    issue, unit = [-1] * n, [-1] * n
    # ops whose predecessors have all issued: ``ready`` (by priority) once their operands arrive, ``pending`` (by
    # arrival cycle) before; each cycle pops in priority order only what can issue then
    ready = [key[k] + (k,) for k in range(n) if waiting[k] == 0]
    heapq.heapify(ready)
    pending: list[tuple[int, tuple]] = []
    done, cycle = 0, 0
    while done < n:
        while pending and pending[0][0] <= cycle:
            heapq.heappush(ready, heapq.heappop(pending)[1])
        used, tab_used, deferred = 0, False, []
        while ready and used < units:
            item = heapq.heappop(ready)
            k = item[-1]
            d = delta(ops[k])
            blocked = limit is not None and live + d > limit * units and d > 0 and cycle - last_issue <= UNIT_LATENCY
            if (ops[k].op == "TAB" and tab_used) or blocked:
                deferred.append(item)
                continue
            live += d
            for v in {ops[k].a, ops[k].b} & produced:
                reads[v] -= 1
            last_issue = cycle
            issue[k], done = cycle, done + 1
            tab_used |= ops[k].op == "TAB"
            used += 1
            for c, lat in succs[k]:
                earliest[c] = max(earliest[c], cycle + lat)
                waiting[c] -= 1
                if waiting[c] == 0:
                    if earliest[c] <= cycle:
                        heapq.heappush(ready, key[c] + (c,))
                    else:
                        heapq.heappush(pending, (earliest[c], key[c] + (c,)))
        for item in deferred:
            heapq.heappush(ready, item)
        cycle += 1
    # units within a cycle: a table on unit 0, the others on the rest in order
    by_cycle: dict[int, list[int]] = {}
    for k in range(n):
        by_cycle.setdefault(issue[k], []).append(k)
    for ks in by_cycle.values():
        ks.sort(key=lambda k: (ops[k].op != "TAB", k))
        for u, k in enumerate(ks):
            unit[k] = u
    return issue, unit


def _allocate(ops: list[MicroOp], issue: list[int], unit: list[int], units: int
              ) -> tuple[dict[Value, tuple[int, int]], list[int]]:
    """Register-file slots per bank by interval colouring of the values' live cycles."""
    last_read: dict[Value, int] = {}
    for k, op in enumerate(ops):
        for v in (op.a, op.b):
            last_read[v] = max(last_read.get(v, -1), issue[k])
    intervals = []
    for k, op in enumerate(ops):
        if op.dest[0] == "rf" and op.dest[1] in last_read:
            intervals.append((issue[k] + UNIT_LATENCY, last_read[op.dest[1]], unit[k], op.dest[1]))
    intervals.sort(key=lambda x: (x[0], x[1]))
    free: list[list[int]] = [[] for _ in range(units)]
    busy: list[list[tuple[int, int]]] = [[] for _ in range(units)]  # heaps of (last read, slot)
    sizes = [0] * units
    slots: dict[Value, tuple[int, int]] = {}
    for start, end, u, v in intervals:
        while busy[u] and busy[u][0][0] < start:
            heapq.heappush(free[u], heapq.heappop(busy[u])[1])
        slot = heapq.heappop(free[u]) if free[u] else sizes[u]
        sizes[u] = max(sizes[u], slot + 1)
        heapq.heappush(busy[u], (end, slot))
        slots[v] = (u, slot)
    return slots, sizes


def _check_units(units: int) -> None:
    if not (isinstance(units, int) and not isinstance(units, bool) and units >= 1):
        raise ValueError(f"units must be an int ≥ 1, got {units!r}")


def _ram_blocks(sch: Schedule) -> int:
    """LUT RAMs (16 words deep) of the register file: the area the schedules differ in."""
    return sum(-(-size // SLOT_LIMIT) for size in sch.bank_sizes)


#: per golden model: its micro-ops, their dependencies and the list schedules made so far (choosing the units and
#: building the design schedule one graph many times over)
_PROGRAMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _program(qdag: QuantisedDag) -> tuple[list[MicroOp], list[list[tuple[int, int]]], dict[tuple, tuple]]:
    """(micro-ops, dependencies, list schedules by (units, priority, limit)) of ``qdag``, kept while it lives."""
    if qdag not in _PROGRAMS:
        ops, _ = lower(qdag)
        _PROGRAMS[qdag] = (ops, _dependencies(ops), {})
    return _PROGRAMS[qdag]


def schedule(qdag: QuantisedDag, units: int = 1, max_cycles: int | None = None) -> Schedule:
    """The program of ``qdag`` on at most ``units`` ALUs (see the module docstring).

    Candidates: list schedules for every unit count ≤ ``units``, both priorities, with and without the register
    pressure limit (:data:`SLOT_LIMIT` live values per bank). Without ``max_cycles``: the shortest (fewer units,
    then fewer register-file RAMs on a tie), so the latency never grows with ``units``. With ``max_cycles``: the
    cheapest (fewest units, then fewest RAMs, then shortest) whose latency is at most that many cycles, or the
    shortest when none is.

    :raises ValueError: ``units`` not an int ≥ 1; an op the datapath does not map."""
    _check_units(units)
    ops, preds, done = _program(qdag)
    candidates = []
    for k in range(1, units + 1):
        for priority in PRIORITIES:
            for limit in (None, SLOT_LIMIT):
                if (k, priority, limit) not in done:
                    done[k, priority, limit] = _list_schedule(ops, preds, k, priority, limit)
                issue, unit = done[k, priority, limit]
                used = max(unit, default=0) + 1
                slots, sizes = _allocate(ops, issue, unit, used)
                name = priority + ("" if limit is None else f", at most {limit} live values per bank")
                candidates.append(Schedule(ops, issue, unit, used, slots, sizes, preds, name))
    shortest = min(candidates, key=lambda c: (c.latency, c.units, _ram_blocks(c), sum(c.bank_sizes)))
    if max_cycles is None:
        return shortest
    fitting = [c for c in candidates if c.latency <= max_cycles]
    if not fitting:
        return shortest
    return min(fitting, key=lambda c: (c.units, _ram_blocks(c), c.latency, sum(c.bank_sizes)))


def _budget_cycles(latency_budget_us: float | None, clock_mhz: float) -> int | None:
    for name, v in (("latency_budget_us", latency_budget_us), ("clock_mhz", clock_mhz)):
        if v is None and name == "latency_budget_us":
            continue
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return None if latency_budget_us is None else math.floor(latency_budget_us * clock_mhz + 1e-9)


def sequential_latency(qdag: QuantisedDag, units: int = 1, *, latency_budget_us: float | None = None,
                       clock_mhz: float = 100.0) -> int:
    """Clock cycles from the strobe edge to ``valid`` of the sequential design on ``units`` ALUs (no VHDL built).

    :param latency_budget_us: None: the shortest schedule's latency; a budget (µs, at ``clock_mhz``): the latency
        of the cheapest schedule within it, the one :func:`generate_sequential_vhdl` builds with that budget."""
    return schedule(qdag, units, _budget_cycles(latency_budget_us, clock_mhz)).latency


def choose_units(qdag: QuantisedDag, latency_budget_us: float = 10.0, clock_mhz: float = 100.0) -> int:
    """The fewest ALUs whose latency (cycles / ``clock_mhz``) is within ``latency_budget_us`` µs.

    :raises ValueError: a non-positive budget or clock; a budget that even the most useful number of units (the
        one where more stops shortening the schedule) cannot meet."""
    if latency_budget_us is None:
        raise ValueError("latency_budget_us must be a finite number > 0, got None")
    budget = _budget_cycles(latency_budget_us, clock_mhz)
    ops = _program(qdag)[0]
    units, previous = 1, None
    while True:
        lat = sequential_latency(qdag, units)
        if lat <= budget:
            return units
        if lat == previous or units >= max(len(ops), 1):
            raise ValueError(f"graph {qdag.dag.name!r}: {lat} cycles = {lat / clock_mhz:.3g} µs at {clock_mhz:g} MHz "
                             f"with {units} units and no fewer with more; the budget {latency_budget_us:g} µs "
                             f"({budget} cycles) cannot be met: raise the budget or the clock")
        previous, units = lat, units + 1


# -- VHDL ------------------------------------------------------------------------------------------------------------
def _bits(n: int) -> int:
    """Bits of an unsigned field holding 0..n-1 (at least 1)."""
    return max(1, (n - 1).bit_length())


@dataclasses.dataclass
class _Unit:
    """One ALU's facts for the VHDL: operand sources per port, field layout, widths."""

    index: int
    sources: dict[str, list[Value]]  # "a"/"b" → the values that port reads (its select field indexes this)
    consts: dict[str, list[int]]  # "a"/"b" → the port's constant table (indexed by its address field)
    fields: dict[str, tuple[int, int]]  # field → (low bit in the word, width)
    has_mul: bool
    has_tab: bool
    has_rsub: bool
    has_minmax: bool
    has_sat: bool
    has_gate: bool


class _Plan:
    """Widths and encodings of the whole design, from a :class:`Schedule`."""

    def __init__(self, qdag: QuantisedDag, sch: Schedule, tables: list[tuple[int, ...]]):
        self.qdag, self.sch, self.tables = qdag, sch, tables
        ops = sch.ops
        dag = qdag.dag
        self.delays = [i for i, n in enumerate(dag.nodes) if n.op in STATE_OPS]
        self.outputs = list(dag.outputs.values())
        self.targets = {("delay", i): k + 1 for k, i in enumerate(self.delays)}
        self.targets.update({("out", i): len(self.delays) + k + 1 for k, i in enumerate(self.outputs)})
        self.width = max([2, *(_value_width(qdag, v) for op in ops for v in (op.a, op.b)), *(op.w for op in ops)])
        self.lmax = max((op.l for op in ops), default=0)
        self.pre = max((op.pre_width for op in ops), default=2)
        self.res = max([self.width, *(op.result_width for op in ops)])
        ks = [1 - op.s for op in ops] or [1]
        self.kmax = max(max(ks), 0)
        self.rsh_max = self.kmax - min(ks)
        muls = [op for op in ops if op.op == "MUL"]
        self.mul_a = max((_value_width(qdag, op.a) for op in muls), default=0)
        self.mul_b = max((_value_width(qdag, op.b) for op in muls), default=0)
        self.table_bits = max((min(qdag.table_bits, qdag.formats[dag.nodes[op.node].args[0]].width)
                               for op in ops if op.op == "TAB"), default=0)
        self.table_width = max((qdag.formats[op.node].width for op in ops if op.op == "TAB"), default=0)
        self.abits = [_bits(n) for n in sch.bank_sizes]
        self.addr_bits = max(self.abits, default=1)
        self.units: list[_Unit] = []
        offset = 0
        for u in range(sch.units):
            mine = [op for k, op in enumerate(ops) if sch.unit[k] == u]
            sources: dict[str, list[Value]] = {}
            consts: dict[str, list[int]] = {}
            for port in ("a", "b"):
                seen: list[Value] = []
                consts[port] = []
                for op in mine:
                    v = self._source(getattr(op, port))
                    if v not in seen:
                        seen.append(v)
                    c = self._constant(getattr(op, port))
                    if c is not None and c not in consts[port]:
                        consts[port].append(c)
                sources[port] = seen or [("k",)]
                consts[port] = consts[port] or [0]
            kinds = {op.op for op in mine}
            has_sat = any(op.saturates for op in mine)
            widths = {"asel": _bits(len(sources["a"])),
                      "aaddr": max(self.addr_bits, _bits(len(consts["a"]))), "bsel": _bits(len(sources["b"])),
                      "baddr": max(self.addr_bits, _bits(len(consts["b"]))), "op": _bits(len(OPS)),
                      "l": _bits(self.lmax + 1),
                      "rsh": _bits(self.rsh_max + 1), **({"sat": 1, "mask": self.width - 1} if has_sat else {}),
                      "tab": _bits(max(len(tables), 1)),
                      "wr": 1, "waddr": self.addr_bits, "dsel": _bits(len(self.targets) + 1)}
            fields = {}
            for name, w in widths.items():
                fields[name] = (offset, w)
                offset += w
            self.units.append(_Unit(u, sources, consts, fields, "MUL" in kinds, "TAB" in kinds, "RSUB" in kinds,
                                    bool(kinds & {"MAX", "MIN"}), has_sat, "GATE" in kinds))
        self.word = offset

    def _constant(self, v: Value) -> int | None:
        """The integer of a constant operand (zero, one, a clamp bound, a graph constant); None for a variable."""
        if v[0] in ("zero", "one"):
            return int(v[0] == "one")
        if v[0] == "c":
            return v[1]
        if v[0] == "n" and self.qdag.dag.nodes[v[1]].op == "const":
            return self.qdag.const_ints[v[1]]
        return None

    def _source(self, v: Value) -> Value:
        """The mux input a value is read from: its register-file bank, ("k",) the port's constant table (indexed by
        the address field), or the value itself (an input or a delay register)."""
        if v in self.sch.slots:
            return ("bank", self.sch.slots[v][0])
        if self._constant(v) is not None:
            return ("k",)
        return v

    def _address(self, v: Value, u: _Unit, port: str) -> int:
        """The address field of an operand: its register-file slot, or its index in the port's constant table."""
        if v in self.sch.slots:
            return self.sch.slots[v][1]
        c = self._constant(v)
        return u.consts[port].index(c) if c is not None else 0

    def encode(self, k: int) -> int:
        """The microcode fields of op ``k`` on its unit, as an integer (bits at their positions in the word)."""
        op, u = self.sch.ops[k], self.units[self.sch.unit[k]]
        values = {"asel": u.sources["a"].index(self._source(op.a)), "bsel": u.sources["b"].index(self._source(op.b)),
                  "aaddr": self._address(op.a, u, "a"), "baddr": self._address(op.b, u, "b"),
                  "op": OPS.index(op.op), "l": op.l, "rsh": self.kmax - (1 - op.s),
                  # no saturation (and no flag) where the formats prove that the result fits
                  **({"sat": int(op.saturates),
                      "mask": ((1 << (self.width - 1)) - 1) & ~((1 << (op.w - 1)) - 1) if op.saturates else 0}
                     if u.has_sat else {}),
                  "tab": op.table or 0}
        if op.dest[0] == "rf":
            if op.dest[1] in self.sch.slots:
                values.update(wr=1, waddr=self.sch.slots[op.dest[1]][1])
        else:
            values["dsel"] = self.targets[op.dest]
        word = 0
        for name, value in values.items():
            low, width = u.fields[name]
            if not 0 <= value < (1 << width):
                raise AssertionError(f"microcode field {name}={value} does not fit {width} bits")
            word |= value << low
        return word


def _reset_value(qdag: QuantisedDag, i: int) -> str:
    """The VHDL value a register (delay or state) takes on reset: 0, or the state's init integer."""
    v = qdag.init_ints.get(i, 0)
    if v == 0:
        return "(others => '0')"
    return f"signed'(\"{bit_string(v, qdag.formats[i].width)}\")"


def _field(sig: str, u: _Unit, name: str) -> str:
    low, width = u.fields[name]
    return f"{sig}({low + width - 1} downto {low})"


def _uint(sig: str, u: _Unit, name: str) -> str:
    return f"to_integer(unsigned({_field(sig, u, name)}))"


def _source_expr(p: _Plan, v: Value, u: _Unit, port: str, sig: dict[int, str]) -> str:
    """The VHDL of one operand source: a bank's read port, an input or delay register, the constant table."""
    if v[0] == "bank":
        return f"u{u.index}_r{port}_b{v[1]}"
    if v[0] == "n":
        return f"resize({sig[v[1]]}, {p.width})"
    low = u.fields[port + "addr"][0]
    kb = _bits(len(u.consts[port]))
    return f"U{u.index}_{port.upper()}K(to_integer(unsigned(u{u.index}_c0({low + kb - 1} downto {low}))))"


_INTERNAL = re.compile(r"(uc_r|uc_f|uc_addr|cnt|run|valid_r|ovf_acc|ucode|ucode_t|trom|trom_t|program|latency"
                       r"|u\d+_.*|rf\d+(_t)?|src\d+_t|in_.*|out_.*|stage_.*|d\d+_.*)", re.IGNORECASE)


def _check_port_names(ports: Mapping[str, str]) -> None:
    """Refuse graph names whose VHDL ports would collide with the architecture's own names."""
    clash = sorted(p for p in ports.values() if _INTERNAL.fullmatch(p))
    if clash:
        raise ValueError(f"port names {clash} collide with the sequential architecture's signals; rename those "
                         "inputs/outputs of the graph")


def _unit_lines(p: _Plan, u: _Unit, sig: dict[int, str]) -> tuple[list[str], list[str], list[str], list[str]]:
    """(signal declarations, concurrent statements, clocked statements, reset statements) of one ALU."""
    k, W = u.index, p.width
    n = f"u{k}"
    decl = [f"  -- ALU {k}: operand sources a: {len(u.sources['a'])}, b: {len(u.sources['b'])}"
            f"{'; multiplier' if u.has_mul else ''}{'; table ROM' if u.has_tab else ''}",
            f"  signal {n}_c0, {n}_c1, {n}_c2, {n}_c3, {n}_c4, {n}_c5 : std_logic_vector({p.word - 1} downto 0);",
            f"  signal {n}_a, {n}_b, {n}_a1, {n}_b1, {n}_a2, {n}_wdata : signed({W - 1} downto 0);",
            f"  signal {n}_bs2 : signed({W + p.lmax - 1} downto 0);",
            f"  signal {n}_p3 : signed({p.pre - 1} downto 0);",
            f"  signal {n}_t4 : signed({p.res + 1} downto 0);",
            f"  signal {n}_r5 : signed({p.res - 1} downto 0);",
            *([f"  signal {n}_m5 : signed({p.res - 1} downto 0);  -- saturation mask: ones from bit w-1 up"]
              if u.has_sat else [])]
    conc = [f"  {n}_c0 <= uc_f;"]
    for port in ("a", "b"):
        consts = u.consts[port]
        size = 1 << _bits(len(consts))
        values = [f"signed'(\"{bit_string(c, W)}\")" for c in consts] + ["(others => '0')"] * (size - len(consts))
        decl += [f"  type {n}_{port}k_t is array (0 to {size - 1}) of signed({W - 1} downto 0);",
                 f"  constant U{k}_{port.upper()}K : {n}_{port}k_t := (  -- port {port}'s constants",
                 *[f"    {v}," for v in values[:-1]], f"    {values[-1]}", "  );"]
    for port in ("a", "b"):
        for v in u.sources[port]:
            if v[0] == "bank":
                b = v[1]
                decl.append(f"  signal {n}_r{port}_b{b} : signed({W - 1} downto 0);")
                conc.append(f"  {n}_r{port}_b{b} <= rf{b}(to_integer(unsigned("
                            f"{n}_c0({u.fields[port + 'addr'][0] + p.abits[b] - 1} downto "
                            f"{u.fields[port + 'addr'][0]}))));")
        # the operand mux: an array of the port's sources (padded with zeros to the select's range), indexed
        size = 1 << u.fields[port + "sel"][1]
        decl.append(f"  signal {n}_{port}src : src{size}_t;")
        conc += [f"  {n}_{port}src({j}) <= {_source_expr(p, v, u, port, sig)};" for j, v in enumerate(u.sources[port])]
        conc += [f"  {n}_{port}src({j}) <= (others => '0');" for j in range(len(u.sources[port]), size)]
        conc.append(f"  {n}_{port} <= {n}_{port}src({_uint(n + '_c0', u, port + 'sel')});  -- operand {port}")
    if u.has_mul:
        decl.append(f"  signal {n}_m2 : signed({p.mul_a + p.mul_b - 1} downto 0);")
    if u.has_tab:
        decl.append(f"  signal {n}_q5 : signed({p.table_width - 1} downto 0);")
    op2 = _uint(f"{n}_c2", u, "op")
    alu = [f"  process (all)  -- ALU {k}, cycle t+2: add/sub (one carry chain), compare-select, product",
           f"    variable alu_x, alu_y : signed({p.pre - 1} downto 0);",
           f"    variable alu_z : signed({p.pre} downto 0);",
           "    variable sb : std_logic;",
           "  begin",
           f"    alu_x := resize({n}_a2, {p.pre});",
           f"    alu_y := resize({n}_bs2, {p.pre});"]
    if u.has_rsub:
        alu += [f"    if {op2} = {OPS.index('RSUB')} then", f"      alu_x := resize({n}_bs2, {p.pre});",
                f"      alu_y := resize({n}_a2, {p.pre});", "    end if;"]
    alu += ["    sb := '1';", f"    if {op2} = {OPS.index('ADD')} or {op2} = {OPS.index('TAB')} then",
            "      sb := '0';", "    end if;",
            "    alu_z := (alu_x & '1') + ((alu_y xor (alu_y'range => sb)) & sb);  -- x + y, or x - y (carry in)",
            f"    {n}_p3_d <= alu_z({p.pre} downto 1);"]
    if u.has_minmax:
        alu += [f"    if {op2} = {OPS.index('MAX')} then",
                f"      if alu_z({p.pre}) = '1' then {n}_p3_d <= alu_y; else {n}_p3_d <= alu_x; end if;",
                f"    elsif {op2} = {OPS.index('MIN')} then",
                f"      if alu_z({p.pre}) = '1' then {n}_p3_d <= alu_x; else {n}_p3_d <= alu_y; end if;",
                "    end if;"]
    if u.has_mul:
        alu += [f"    if {op2} = {OPS.index('MUL')} then", f"      {n}_p3_d <= resize({n}_m2, {p.pre});", "    end if;"]
    if u.has_gate:
        alu += [f"    if {op2} = {OPS.index('GATE')} then  -- A where B >= 0 (B's sign bit clear), else 0",
                f"      if {n}_bs2({W + p.lmax - 1}) = '1' then {n}_p3_d <= (others => '0'); else {n}_p3_d <= alu_x; "
                "end if;",
                "    end if;"]
    alu += ["  end process;"]
    decl.append(f"  signal {n}_p3_d : signed({p.pre - 1} downto 0);")
    conc += alu
    # cycle t+5: saturation, the write data
    conc += [f"  process (all)  -- ALU {k}, cycle t+5: saturate to w bits (or the table value)",
             f"    variable sgn : signed({p.res - 1} downto 0);",
             f"    variable v : signed({W - 1} downto 0);",
             "  begin",
             f"    sgn := (others => {n}_r5({p.res - 1}));",
             f"    v := resize({n}_r5, {W});"]
    if u.has_sat:
        decl.append(f"  signal {n}_ov5 : std_logic;  -- this cycle's result saturated")
        conc += [f"    {n}_ov5 <= '0';",
                 f"    if (({n}_r5 xor sgn) and {n}_m5) /= 0 then  -- bits above w-1 not all the sign: saturate",
                 f"      {n}_ov5 <= '1';",
                 f"      if {n}_r5({p.res - 1}) = '1' then v := resize({n}_m5, {W}); else v := resize(not {n}_m5, "
                 f"{W}); end if;",
                 "    end if;"]
    else:
        conc.append("    -- no saturation: the formats prove that every result of this ALU fits its width")
    if u.has_tab:
        conc += [f"    if {_uint(n + '_c5', u, 'op')} = {OPS.index('TAB')} then",
                 f"      v := resize({n}_q5, {W});", "    end if;"]
    conc += [f"    {n}_wdata <= v;", "  end process;"]
    rnd = " + 1" if p.qdag.rounding == "nearest" else ""  # round half up: add 2^(s-1) = half of t4's LSB
    clk = [f"        -- ALU {k}",
           f"        {n}_a1 <= {n}_a;", f"        {n}_b1 <= {n}_b;",
           f"        {n}_a2 <= {n}_a1;",
           f"        {n}_bs2 <= shift_left(resize({n}_b1, {W + p.lmax}), {_uint(n + '_c1', u, 'l')});"]
    if u.has_mul:
        clk.append(f"        {n}_m2 <= {n}_a1({p.mul_a - 1} downto 0) * {n}_b1({p.mul_b - 1} downto 0);")
    clk += [f"        {n}_p3 <= {n}_p3_d;",
            f"        {n}_t4 <= resize(shift_right(shift_left(resize({n}_p3, {p.pre + p.kmax}), {p.kmax}), "
            f"{_uint(n + '_c3', u, 'rsh')}), {p.res + 2});  -- p·2^(1-s)"]
    if u.has_tab:
        clk += [f"        if {_uint(n + '_c4', u, 'op')} = {OPS.index('TAB')} then  -- a table address: floor",
                f"          {n}_r5 <= resize(shift_right({n}_t4, 1), {p.res});",
                "        else",
                f"          {n}_r5 <= resize(shift_right({n}_t4{rnd}, 1), {p.res});",
                "        end if;"]
    else:
        clk.append(f"        {n}_r5 <= resize(shift_right({n}_t4{rnd}, 1), {p.res});")
    if u.has_sat:
        clk.append(f"        {n}_m5 <= signed(std_logic_vector'(std_logic_vector'({p.res - 1} downto {W - 1} => "
                   f"{n}_c4({u.fields['sat'][0]}))"
                   f" & {_field(n + '_c4', u, 'mask')}));")
    if u.has_tab:
        tb = p.table_bits
        clk.append(f"        {n}_q5 <= TROM(to_integer(unsigned(std_logic_vector'({_field(n + '_c4', u, 'tab')} & "
                   f"std_logic_vector({n}_t4({tb} downto 1))))));")
    ctl = [f"        {n}_c1 <= {n}_c0;", f"        {n}_c2 <= {n}_c1;", f"        {n}_c3 <= {n}_c2;",
           f"        {n}_c4 <= {n}_c3;", f"        {n}_c5 <= {n}_c4;"]
    reset = [f"        {n}_c{j} <= (others => '0');" for j in range(1, 6)]
    return decl, conc, clk + ctl, reset


def generate_sequential_vhdl(qdag: QuantisedDag, entity: str | None = None, *, clock_mhz: float = 100.0,
                             units: int = 1, parameters: Mapping[str, object] | None = None,
                             latency_budget_us: float | None = 10.0) -> VhdlDesign:
    """The sequential VHDL-2008 entity of ``qdag`` on at most ``units`` ALUs (see the module docstring).

    :param clock_mhz: the target clock, MHz (header and the latency in µs only; the structure does not depend on it).
    :param units: ALUs; the design may use fewer (:func:`schedule`).
    :param latency_budget_us: the budget, µs at ``clock_mhz``: the design takes the cheapest schedule within it
        (fewest units, then fewest register-file RAMs); None: the shortest schedule.
    :param parameters: extra generation parameters written into the header.
    :returns: a :class:`~armbench.hdl.vhdl.VhdlDesign`; ``latency`` in cycles, ``stages`` node → issue cycle of its
        (last) operation, ``multipliers`` the units with a multiplier.
    :raises ValueError: bad ``units`` or ``clock_mhz``; an unmapped op; names that collide in VHDL.
    """
    _check_units(units)
    budget = _budget_cycles(latency_budget_us, clock_mhz)
    dag = qdag.dag
    entity = vhdl_name(entity or dag.name)
    ports_in, ports_out = port_names(qdag)
    _check_port_names({**ports_in, **ports_out})
    sch = schedule(qdag, units, budget)
    _, tables = lower(qdag)
    p = _Plan(qdag, sch, tables)
    sig = {i: (f"in_{ports_in[n.param]}" if n.op == "input" else f"d{i}_{vhdl_name(node_label(dag, i))}")
           for i, n in enumerate(dag.nodes) if n.op == "input" or n.op in STATE_OPS}
    stage_of = {op.node: sch.issue[k] for k, op in enumerate(sch.ops) if op.dest[0] != "delay"}
    n_prog = sch.length
    cbits = _bits(sch.latency + 2)
    depth = max(n_prog + 1, UCODE_MIN_DEPTH)  # no-op words after the program
    abits = _bits(depth)
    words = [0] * depth
    for k in range(len(sch.ops)):
        words[sch.issue[k]] |= p.encode(k)
    mul_units = [u for u in p.units if u.has_mul]
    dsp = sum(dsp_blocks(p.mul_a, p.mul_b) for _ in mul_units)
    lines = [f"-- {entity}: generated by {GENERATOR} v{GENERATOR_VERSION} (armbench) from the graph {dag.name!r}.",
             "-- Do not edit: regenerate with `armbench export-hdl`. VHDL-2008, ieee.numeric_std only.",
             "--",
             f"-- Sequential datapath: {len(sch.ops)} operations on {sch.units} ALU(s) (asked for {units}), a "
             f"{n_prog}-cycle program ({sch.priority} priority); LATENCY = {sch.latency} clock cycles",
             f"-- from the strobe edge to valid ({sch.latency / clock_mhz:.3f} us at {clock_mhz:g} MHz).",
             *handshake_header_lines(sch.latency),
             "-- Inputs are registered on strobe and held; outputs are staged and change only with valid; delays are",
             "-- written by one move each after their last reader.",
             f"-- Register file: {' + '.join(str(s) for s in sch.bank_sizes) or '0'} slots of {p.width} bits "
             f"(one bank per ALU); microcode {n_prog + 1} words of {p.word} bits;",
             f"-- ALU widths: operand {p.width}, B shift 0..{p.lmax}, sum {p.pre}, rescale right shift 0..{p.rsh_max}, "
             f"result {p.res}; multipliers {len(mul_units)} ({p.mul_a} x {p.mul_b} bits, about {dsp} MULT18X18D);",
             f"-- tables {len(tables)} in one ROM of {len(tables) << p.table_bits if tables else 0} words.",
             f"-- Fixed point: two's complement; rounding {qdag.rounding!r}; every re-alignment saturates.",
             *[f"-- {k}: {v}" for k, v in dict(parameters or {}).items()],
             *entity_declaration(qdag, entity, ports_in, ports_out),
             f"architecture rtl of {entity} is",
             f"  constant LATENCY : positive := {sch.latency};",
             f"  constant PROGRAM : positive := {n_prog};  -- cycles; word PROGRAM is the no-op",
             f"  type ucode_t is array (0 to {depth - 1}) of std_logic_vector({p.word - 1} downto 0);",
             "  constant UCODE : ucode_t := ("]
    lines += [f"    \"{bit_string(wv, p.word)}\",  -- cycle {t}" for t, wv in enumerate(words[:n_prog])]
    lines.append("    others => (others => '0')  -- no-op")
    lines += ["  );"]
    if tables:
        depth = len(tables) << p.table_bits
        lines += [f"  type trom_t is array (0 to {depth - 1}) of signed({p.table_width - 1} downto 0);",
                  "  constant TROM : trom_t := (  -- the tables, 2^" + str(p.table_bits) + " words each"]
        entries = [f"\"{bit_string(int(v), p.table_width)}\"" for t in tables
                   for v in (*t, *([0] * ((1 << p.table_bits) - len(t))))]
        lines += ["    " + ", ".join(entries[j:j + 8]) + ("," if j + 8 < len(entries) else "")
                  for j in range(0, len(entries), 8)]
        lines.append("  );")
    for b, size in enumerate(sch.bank_sizes):
        if size:
            lines += [f"  type rf{b}_t is array (0 to {(1 << p.abits[b]) - 1}) of signed({p.width - 1} downto 0);",
                      f"  signal rf{b} : rf{b}_t;  -- register file bank {b} ({size} slots used): LUT RAM"]
    lines += [f"  signal uc_r, uc_f : std_logic_vector({p.word - 1} downto 0);  -- microcode: ROM output, its copy",
              f"  signal uc_addr : unsigned({abits - 1} downto 0);",
              f"  signal cnt : unsigned({cbits - 1} downto 0);",
              "  signal run, valid_r : std_logic;",
              "  signal ovf_acc : std_logic;  -- some result of the sample in flight saturated so far",
              *status_signal_lines()]
    for name in ports_in:
        lines.append(f"  signal {sig[dag.inputs[name]]} : signed({qdag.formats[dag.inputs[name]].width - 1} downto 0);")
    for i in p.delays:
        kind = "delay register" if dag.nodes[i].op == "delay" else f"state register, init {qdag.init_ints[i]}"
        lines.append(f"  signal {sig[i]} : signed({qdag.formats[i].width - 1} downto 0);  -- {kind}")
    for name, port in ports_out.items():
        w = qdag.formats[dag.outputs[name]].width
        lines.append(f"  signal out_{port}, stage_{port} : signed({w - 1} downto 0);")
    sizes = sorted({1 << u.fields[port + "sel"][1] for u in p.units for port in ("a", "b")})
    lines += [f"  type src{size}_t is array (0 to {size - 1}) of signed({p.width - 1} downto 0);" for size in sizes]
    parts = [_unit_lines(p, u, sig) for u in p.units]
    for decl, _, _, _ in parts:
        lines += decl
    lines += ["begin",
              "  -- the microcode address: 0 on an accepted strobe, the cycle while running, else (and in reset) the",
              "  -- no-op word",
              f"  uc_addr <= to_unsigned(0, {abits}) when strobe = '1' and run = '0' and rst = '0' else "
              f"resize(cnt, {abits}) when run = '1' and rst = '0' and cnt < PROGRAM else "
              f"to_unsigned(PROGRAM, {abits});",
              "  process (clk) begin  -- the microcode ROM (block RAM, registered read)",
              "    if rising_edge(clk) then", "      uc_r <= UCODE(to_integer(uc_addr));",
              "      if rst = '1' then  -- the no-op: no word of an interrupted program reaches the ALUs",
              "        uc_f <= (others => '0');", "      else",
              "        uc_f <= uc_r;  -- a fabric copy: the block RAM's clock-to-out is slow", "      end if;",
              "    end if;", "  end process;"]
    for b, size in enumerate(sch.bank_sizes):
        if size:
            u = p.units[b]
            lines += [f"  process (clk) begin  -- register file bank {b}: written by ALU {b} only",
                      "    if rising_edge(clk) then",
                      f"      if u{b}_c5({u.fields['wr'][0]}) = '1' then",
                      f"        rf{b}(to_integer(unsigned(u{b}_c5({u.fields['waddr'][0] + p.abits[b] - 1} downto "
                      f"{u.fields['waddr'][0]})))) <= u{b}_wdata;",
                      "      end if;", "    end if;", "  end process;"]
    for _, conc, _, _ in parts:
        lines += conc
    writes = []
    for dest, code in p.targets.items():
        k = next(k for k, op in enumerate(sch.ops) if op.dest == dest)
        u = p.units[sch.unit[k]]
        i = dest[1]
        target = sig[i] if dest[0] == "delay" else f"stage_{ports_out[dag.nodes[i].param]}"
        writes += [f"        if {_uint(f'u{u.index}_c5', u, 'dsel')} = {code} then",
                   f"          {target} <= resize(u{u.index}_wdata, {qdag.formats[i].width});", "        end if;"]
    lines += ["  process (clk) begin", "    if rising_edge(clk) then", "      if rst = '1' then",
              "        run <= '0';", "        valid_r <= '0';", "        cnt <= (others => '0');",
              "        ovf_acc <= '0';", *status_reset_lines(),
              *[f"        {sig[i]} <= {_reset_value(qdag, i)};" for i in p.delays],
              *[f"        out_{port} <= (others => '0');" for port in ports_out.values()],
              *[r for _, _, _, reset in parts for r in reset],
              "      else"]
    flags = [f"u{u.index}_ov5" for u in p.units if u.has_sat]
    lines += ["        if strobe = '1' and run = '0' then  -- sample the inputs, start the program"]
    lines += [f"          {sig[dag.inputs[name]]} <= {port};" for name, port in ports_in.items()]
    lines += ["          run <= '1';", "          cnt <= to_unsigned(1, cnt'length);", "          ovf_acc <= '0';",
              "        elsif run = '1' then", "          cnt <= cnt + 1;",
              *([f"          ovf_acc <= {' or '.join(['ovf_acc', *flags])};  -- sticky: a result saturated"]
                if flags else []),
              "        end if;",
              *status_update_lines("strobe = '1' and run = '1'", "run = '1' and cnt = LATENCY", "ovf_acc"),
              "        valid_r <= '0';",
              "        if run = '1' and cnt = LATENCY then  -- the program is through: outputs and valid",
              "          run <= '0';", "          valid_r <= '1';",
              *[f"          out_{port} <= stage_{port};" for port in ports_out.values()],
              "        end if;",
              *[c for _, _, clk, _ in parts for c in clk],
              "        -- results into the delay and state registers and the outputs' staging registers",
              *writes,
              "      end if;", "    end if;", "  end process;", "",
              *architecture_end(ports_out)]
    text = "\n".join(lines) + "\n"
    return VhdlDesign(entity, text, sch.latency, stage_of, ports_in, ports_out, float(clock_mhz), len(mul_units), dsp)


__all__ = ["GENERATOR", "OPS", "UNIT_LATENCY", "MicroOp", "Schedule", "choose_units", "generate_sequential_vhdl",
           "lower", "schedule", "sequential_latency", "two_digits"]
