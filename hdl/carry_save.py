"""Carry-save VHDL for laws τ = clamp(L + clamp(A, a_lo, a_hi), t_lo, t_hi) with L and A linear: 4 clock cycles.

smc-cf's shift-add form is such a law for every joint (:mod:`armbench.hdl.frontends.smc_cf`): with e = q_d − q,
L = Kb·λ·e + (Kb/Ts)·Δe and A = (Ka·λ/φ)·e + (Ka/(φ·Ts))·Δe, gains that are sums of signed powers of two. Written
on the inputs, L = (Kb·λ + Kb/Ts)·(q_d − q) − (Kb/Ts)·e_prev exactly, and likewise A and T = L + A. So each is a
sum of shifted copies of q_d and q (the signed digits of its integer coefficients, :func:`naf`) plus one register
P that holds the e_prev part, computed from the sample before (known a sample early). The pipeline has no carry
chain until its third stage:

0. L, A and T (three times: P holding the output rounding's constant, −t_hi − 1 and −t_lo) as trees of 3:2
   compressors (three LUT levels, no carry chain), down to ≤ 4 vectors each; the copies of T share every
   compressor before P. A negative digit is the inverted vector, its +1 folded into P's constant;
1. each down to a carry-save pair; L and A once more per constant they are offset by or compared with
   (L + a_hi, L + a_lo, A − a_hi − 1, A − a_lo, and the four L + a − t bounds);
2. carry chains, in parallel and each straight from a register pair: the candidates T, L + a_hi, L + a_lo and the
   eight bound compares (a compare is the sign bit of its chain, registered as it is);
3. the output select from the flags, into the output register.

The arithmetic is exact and modulo 2^W (W, 45–47 bits for the defaults, holds every value a chain computes for any
inputs in their formats), so the sign bit of a chain is the sign of the true value. It computes exactly what the
golden model (:class:`~armbench.hdl.golden.QuantisedDag`) computes when every node up to the law's clamps is exact
(:func:`plan_joints` checks that, and the smc-cf front end's ``format_overrides(..., carry_save=True)`` asks for it):
the clamps and the output rounding are the only narrowing.

P is computed in the background from the held inputs: ¬q, d = q_d + ¬q + 1, the L and A parts as compressor trees
of d, T's three copies from those two pairs; it loads one cycle after ``valid`` and is first read by the next
sample's stage 0. So one sample is in flight at a time (as in :mod:`armbench.hdl.vhdl`): a strobe fewer than
LATENCY + 1 cycles after the last accepted one (up to and including the edge where ``valid`` rises) is ignored (the
inputs are not sampled, P is not disturbed) and counted in ``missed_count``. ``rst`` sets P to its value after
reset (the previous sample 0), the outputs, ``valid`` and the counters to 0 and drops the sample in flight; the
compressor and chain registers are overwritten by every sample before they are read. Nothing saturates (the sums
are exact, :func:`plan_joints`), so ``overflow`` is the constant '0' and ``overflow_count`` stays 0: the status
ports are there for the interface every generated design shares.

Three choices are for the placer and router, not the arithmetic (each measured, docs/hdl.md): the inputs are
registered three times (one copy per tree, kept apart by different reset values: fewer loads per register); no
adder reads the bits a compressor reads (Yosys would share the adder's A xor B, putting a carry cell before the
compressors); and a flag's register takes its chain's sign bit directly (an inverter LUT between them was placed
far from the chain).

Ports, reset, strobe and valid are those of :func:`armbench.hdl.vhdl.generate_vhdl`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from fractions import Fraction

import numpy as np

from .dag import node_label
from .fixed import FixedFormat, rescale
from .golden import QuantisedDag
from .vhdl import (
    VhdlDesign,
    architecture_end,
    bit_string,
    entity_declaration,
    handshake_header_lines,
    port_names,
    status_reset_lines,
    status_signal_lines,
    status_update_lines,
    vhdl_name,
)

GENERATOR = "armbench.hdl.carry_save"
LATENCY = 4  # stages 0-3 above: strobe edge to valid
INPUT_COPIES = ("l", "a", "t")  # the input registers, one copy per stage-0 tree (L with P, A, T's copies)
STAGE0_LEVELS = 3  # compressor levels in stage 0 (and per stage of the P registers' pipeline)


def naf(k: int) -> list[tuple[int, int]]:
    """The non-adjacent form of the integer ``k``: k = Σ sign·2^exponent, [(sign ±1, exponent)], largest first
    (the fewest signed digits of any signed-binary form; no two adjacent exponents)."""
    out, e = [], 0
    while k:
        if k & 1:
            d = 2 - (k & 3)  # +1 when k ≡ 1 (mod 4), −1 when k ≡ 3
            out.append((d, e))
            k -= d
        k >>= 1
        e += 1
    return out[::-1]


@dataclasses.dataclass(frozen=True)
class LinearSum:
    """value · 2^F = Σ now[x] · x + Σ prev[x] · x_prev over input names x: integer coefficients on the inputs'
    integers at this sample (now) and at the sample before (prev, 0 after reset)."""

    now: dict[str, int]
    prev: dict[str, int]

    def __add__(self, other: LinearSum) -> LinearSum:
        def merge(a: dict[str, int], b: dict[str, int]) -> dict[str, int]:
            return {k: a.get(k, 0) + b.get(k, 0) for k in {**a, **b} if a.get(k, 0) + b.get(k, 0)}

        return LinearSum(merge(self.now, other.now), merge(self.prev, other.prev))

    def bound(self, peaks: Mapping[str, int]) -> int:
        """The largest |value · 2^F| for input integers within ±``peaks``."""
        return sum(abs(k) * peaks[x] for part in (self.now, self.prev) for x, k in part.items())


@dataclasses.dataclass(frozen=True)
class JointPlan:
    """One output τ = clamp(L + clamp(A, a_lo, a_hi), t_lo, t_hi) in integers at F fraction bits, W bits wide."""

    output: str
    frac: int
    width: int
    l_sum: LinearSum
    a_sum: LinearSum
    a_lo: int
    a_hi: int
    t_lo: int
    t_hi: int
    out_lo: int         # the output integers of t_lo and t_hi (rounded, in the output format)
    out_hi: int
    out_shift: int      # output integer = (candidate + rounding) >> out_shift
    rounding_add: int   # 2^(out_shift − 1) for "nearest", 0 for "truncate"
    out_format: FixedFormat
    input_width: int    # the widest input the sums read, bits


def _require_exact(qdag: QuantisedDag, i: int) -> None:
    """Raise unless node ``i`` keeps its raw value: no fraction bit dropped, no saturation possible."""
    f = qdag.formats[i]
    if f.frac < qdag.raw[i].frac or qdag.saturates[i]:
        raise ValueError(f"carry-save: {node_label(qdag.dag, i)} ({qdag.dag.nodes[i].op}, {f}) rounds or saturates; "
                         "every node before the clamps must be exact (smc_cf.format_overrides(..., carry_save=True))")


def _linear(qdag: QuantisedDag, i: int, memo: dict[int, dict[tuple[str, str], Fraction]]
            ) -> dict[tuple[str, str], Fraction]:
    """Node ``i``'s value as Σ coefficient · input integer, keys ("now"|"prev", input name); checks that every node
    on the way is exact (no rounding, no saturation)."""
    if i in memo:
        return memo[i]
    dag = qdag.dag
    node, f = dag.nodes[i], qdag.formats[i]
    if node.op not in ("input", "const", "delay"):
        _require_exact(qdag, i)
    args = [] if node.op == "delay" else [_linear(qdag, j, memo) for j in node.args]
    if node.op == "input":
        form = {("now", node.param): Fraction(1, 2**f.frac) if f.frac >= 0 else Fraction(2**-f.frac)}
    elif node.op == "const":
        form = {("1", ""): Fraction(qdag.const_ints[i]) / Fraction(2) ** f.frac}
    elif node.op in ("add", "sub"):
        sign = 1 if node.op == "add" else -1
        form = dict(args[0])
        for k, v in args[1].items():
            form[k] = form.get(k, Fraction(0)) + sign * v
    elif node.op == "neg":
        form = {k: -v for k, v in args[0].items()}
    elif node.op in ("cast", "output"):
        form = args[0]
    elif node.op == "mul":
        const = [a for a in args if set(a) <= {("1", "")}]
        if not const:
            raise ValueError(f"carry-save: {node_label(dag, i)} multiplies two signals; only products by constants "
                             "are linear")
        c = const[0].get(("1", ""), Fraction(0))
        other = args[1] if const[0] is args[0] else args[0]
        form = {k: c * v for k, v in other.items()}
    elif node.op == "delay":
        inner = _linear(qdag, node.args[0], memo)
        if any(k[0] == "prev" for k in inner):
            raise ValueError(f"carry-save: {node_label(dag, i)} delays a signal that has a delay itself; only one "
                             "sample of history is mapped")
        form = {(("prev" if k[0] == "now" else k[0]), k[1]): v for k, v in inner.items()}
    else:
        raise ValueError(f"carry-save: {node_label(dag, i)} (op {node.op}) is not linear; L and A may only add, "
                         "subtract, negate, delay and multiply by constants")
    memo[i] = {k: v for k, v in form.items() if v != 0}
    return memo[i]


def _exact_frac(coefficients: list[Fraction]) -> int:
    """The fraction bits F at which every coefficient · 2^F is an integer (the coefficients are dyadic)."""
    frac = 0
    for c in coefficients:
        d = c.denominator
        if d & (d - 1):
            raise ValueError(f"carry-save: coefficient {c} is not a multiple of a power of two")
        frac = max(frac, d.bit_length() - 1)
    return frac


def plan_joints(qdag: QuantisedDag, max_width: int | None = None) -> list[JointPlan]:
    """A :class:`JointPlan` per output of ``qdag``.

    :param max_width: the widest carry-save vector allowed (bits); None = no limit.
    :raises ValueError: an output that is not clamp(L + clamp(A)), a node before the clamps that rounds or
        saturates, an output rounding that can saturate, vectors wider than ``max_width``; each names the node.
    """
    dag = qdag.dag
    plans = []
    memo: dict[int, dict[tuple[str, str], Fraction]] = {}
    peaks = {name: max(-qdag.input_format(name).min_int, qdag.input_format(name).max_int) for name in dag.inputs}
    for name, o in dag.outputs.items():
        c = dag.nodes[o].args[0]
        s = dag.nodes[c].args[0] if dag.nodes[c].op == "clamp" else None
        if s is None or dag.nodes[s].op != "add" or not any(dag.nodes[x].op == "clamp" for x in dag.nodes[s].args):
            raise ValueError(f"carry-save: output {name!r} is not clamp(L + clamp(A)) (the smc-cf law's shape)")
        sw = next(x for x in dag.nodes[s].args if dag.nodes[x].op == "clamp")
        l_node = next(x for x in dag.nodes[s].args if x != sw) if dag.nodes[s].args.count(sw) == 1 else sw
        a_node = dag.nodes[sw].args[0]
        for i in (sw, s):
            _require_exact(qdag, i)
        if qdag.formats[o] != qdag.formats[c]:
            raise ValueError(f"carry-save: output {name!r} re-aligns its clamp ({qdag.formats[c]} → "
                             f"{qdag.formats[o]}); give them one format")
        if qdag.saturates[c]:
            raise ValueError(f"carry-save: {node_label(dag, c)}'s bounds do not fit its format {qdag.formats[c]}")
        forms = [_linear(qdag, x, memo) for x in (l_node, a_node)]
        if any(k[0] == "1" for form in forms for k in form):
            raise ValueError(f"carry-save: output {name!r}: L and A must have no constant term")
        fa, fs, out_fmt = qdag.formats[a_node].frac, qdag.formats[s].frac, qdag.formats[c]
        frac = max(_exact_frac([v for form in forms for v in form.values()]), fa, fs, qdag.formats[l_node].frac)
        l_sum, a_sum = (LinearSum({k[1]: int(v * 2**frac) for k, v in form.items() if k[0] == "now"},
                                  {k[1]: int(v * 2**frac) for k, v in form.items() if k[0] == "prev"})
                        for form in forms)
        a_lo, a_hi = (v << (frac - fa) for v in qdag.clamp_ints[sw])
        t_lo_s, t_hi_s = qdag.clamp_ints[c]
        t_lo, t_hi = (v << (frac - fs) for v in (t_lo_s, t_hi_s))
        shift = fs - out_fmt.frac
        if shift < 0:
            raise ValueError(f"carry-save: output {name!r} has more fraction bits ({out_fmt}) than its sum ({fs})")
        ints, over = rescale(np.array([t_lo_s, t_hi_s], dtype=object), fs, out_fmt, qdag.rounding)
        if over:
            raise ValueError(f"carry-save: output {name!r}: the clamp bounds do not fit {out_fmt} after rounding")
        out_shift = frac - out_fmt.frac
        rnd = 1 << (out_shift - 1) if qdag.rounding == "nearest" and shift > 0 else 0
        # every value a carry chain of stage 2 computes: the candidates and the flags' differences
        offsets = {"l": [a + rnd for a in (a_lo, a_hi)] + [a - t for a in (a_lo, a_hi) for t in (t_lo, t_hi + 1)],
                   "a": [-a_lo, -a_hi - 1], "t": [rnd, -t_lo, -t_hi - 1]}
        sums = {"l": l_sum, "a": a_sum, "t": l_sum + a_sum}
        peak = max(sums[k].bound(peaks) + abs(off) for k, offs in offsets.items() for off in offs)
        width = max(peak.bit_length() + 1, out_shift + out_fmt.width + 1)
        if max_width is not None and width > max_width:
            raise ValueError(f"carry-save: output {name!r} needs {width}-bit vectors (sums at {frac} fraction bits), "
                             f"more than max_width = {max_width}; allow more bits or narrow the inputs")
        in_width = max(qdag.input_format(x).width for s in (l_sum, a_sum) for part in (s.now, s.prev) for x in part)
        plans.append(JointPlan(name, frac, width, l_sum, a_sum, a_lo, a_hi, t_lo, t_hi, int(ints[0]), int(ints[1]),
                               out_shift, rnd, out_fmt, in_width))
    return plans


class _Compressors:
    """3:2 compressors (full adders on whole vectors) of one pipeline stage; each distinct (a, b, c) is built once.

    ``code`` holds the VHDL variable assignments, ``names`` the variables."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.code: list[str] = []
        self.names: list[str] = []
        self.memo: dict[tuple[str, str, str], list[str]] = {}

    def reduce(self, ops: list[str], target: int, levels: int = 99) -> list[str]:
        """Compressor levels until ``target`` vectors are left or after ``levels`` levels; the vectors left."""
        cur = list(ops)
        while len(cur) > target and levels > 0:
            levels -= 1
            nxt: list[str] = []
            while len(cur) >= 3 and len(cur) + len(nxt) > target:
                key = (cur.pop(0), cur.pop(0), cur.pop(0))
                if key not in self.memo:
                    s, c = f"{self.prefix}s{len(self.memo)}", f"{self.prefix}c{len(self.memo)}"
                    args = ", ".join(key)
                    self.code.append(f"      {s} := fa_s({args}); {c} := fa_c({args});")
                    self.names += [s, c]
                    self.memo[key] = [s, c]
                nxt += self.memo[key]
            cur = cur + nxt
        return cur


class _Joint:
    """The VHDL of one joint: declarations, constants and its process."""

    def __init__(self, j: int, plan: JointPlan):
        self.j, self.plan = j, plan
        self.consts: dict[int, str] = {}
        self.decl: list[str] = []
        self.body: list[str] = []

    def const(self, value: int) -> str:
        """The name of a W-bit constant (value mod 2^W)."""
        value &= (1 << self.plan.width) - 1
        if value not in self.consts:
            self.consts[value] = f"k{self.j}_{len(self.consts)}"
        return self.consts[value]

    def operands(self, terms: list[tuple[str, int]]) -> tuple[list[str], int]:
        """(vectors whose sum mod 2^W is Σ k·register minus the count, the count) for [(register, k)]: one shifted
        register per signed digit, largest first (ties in the order of ``terms``); a negative digit is the inverted
        vector (−v − 1), its +1 is returned in the count."""
        digits = sorted((-e, n, sign, reg) for n, (reg, k) in enumerate(terms) for sign, e in naf(k))
        ops = [f"{'' if sign > 0 else 'not '}sh({reg}, {-e}, {self.plan.width})" for e, _, sign, reg in digits]
        return ops, sum(sign < 0 for _, _, sign, _ in digits)


def _prev_difference(plan: JointPlan, inputs: list[str]) -> tuple[tuple[str, str], dict[str, int]]:
    """((x, y), {"l": k_L, "a": k_A}): the previous-sample parts of L and A as k·(x − y), x before y in
    ``inputs``.

    :raises ValueError: when a part is not a multiple of one difference of two inputs (smc-cf's e_prev is)."""
    keys = sorted({*plan.l_sum.prev, *plan.a_sum.prev}, key=inputs.index)
    parts = {"l": plan.l_sum.prev, "a": plan.a_sum.prev}
    if len(keys) != 2 or any(part.get(keys[0], 0) != -part.get(keys[1], 0) for part in parts.values()):
        raise ValueError(f"carry-save: output {plan.output!r}: the previous sample's part of L and A must be "
                         f"k·(x − y) for two inputs x, y (smc-cf's e_prev); got L {plan.l_sum.prev}, "
                         f"A {plan.a_sum.prev}")
    return (keys[0], keys[1]), {p: part.get(keys[0], 0) for p, part in parts.items()}


def generate_carry_save_vhdl(qdag: QuantisedDag, entity: str | None = None, *, clock_mhz: float = 150.0,
                             parameters: Mapping[str, object] | None = None, max_width: int | None = None
                             ) -> VhdlDesign:
    """The carry-save VHDL-2008 entity of ``qdag`` (see the module docstring); LATENCY = 4 cycles.

    :param clock_mhz: the target clock, for the header only (the structure is fixed).
    :param max_width: see :func:`plan_joints`.

    :raises ValueError: see :func:`plan_joints`; a node that an output or a register needs and that can saturate
        (the form has no saturation, its ``overflow`` is the constant '0'); the P registers' pipeline longer than
        LATENCY stages.
    """
    dag = qdag.dag
    entity = vhdl_name(entity or dag.name)
    plans = plan_joints(qdag, max_width)
    unproven = [node_label(dag, i) for i in sorted(dag.live_nodes()) if qdag.saturates[i]]
    if unproven:
        raise ValueError(f"carry-save: {', '.join(unproven)} can saturate, and the carry-save form has no saturation "
                         "(its overflow flag is constant '0'); give them formats that hold every value")
    ports_in, ports_out = port_names(qdag)
    joints = [_emit_joint(j, plan, ports_in, ports_out[plan.output]) for j, plan in enumerate(plans, start=1)]
    used = sorted({x for plan in plans for s in (plan.l_sum, plan.a_sum) for part in (s.now, s.prev) for x in part})
    lines: list[str] = []
    w = lines.append
    w(f"-- {entity}: generated by {GENERATOR} (armbench) from the graph {dag.name!r}.")
    w("-- Do not edit: regenerate with `armbench export-hdl`. VHDL-2008, ieee.numeric_std only.")
    w("--")
    w(f"-- Carry-save pipeline: LATENCY = {LATENCY} clock cycles from the strobe edge to valid outputs (target "
      f"{clock_mhz:g} MHz).")
    w("-- Per output: tau = clamp(L + clamp(A, a_lo, a_hi), t_lo, t_hi), L and A exact sums of shifted inputs and of")
    w("-- a register P holding the previous sample's part. Stage 0: 3:2 compressor trees; 1: carry-save pairs,")
    w("-- offset by the clamp bounds; 2: carry chains (candidates and the sign bits of the bound compares);")
    w("-- 3: the output select. Arithmetic modulo 2^W with W wide enough for every value: no overflow.")
    w("-- Inputs are registered on strobe and held.")
    lines += handshake_header_lines(LATENCY)
    w("-- Nothing saturates (exact sums, the clamps are the law): overflow is the constant '0'.")
    w(f"-- Fixed point: two's complement; every sum exact up to the clamps; output rounding {qdag.rounding!r}.")
    for k, v in dict(parameters or {}).items():
        w(f"-- {k}: {v}")
    for plan in plans:
        w(f"--   {plan.output}: sums at {plan.frac} fraction bits, {plan.width} bits; L digits "
          f"{sum(len(naf(k)) for k in plan.l_sum.now.values())}, A digits "
          f"{sum(len(naf(k)) for k in plan.a_sum.now.values())}, T digits "
          f"{sum(len(naf(k)) for k in (plan.l_sum + plan.a_sum).now.values())}")
    lines += entity_declaration(qdag, entity, ports_in, ports_out)
    w(f"architecture rtl of {entity} is")
    w("  -- a 3:2 compressor on whole vectors: a + b + c = fa_s + fa_c (mod 2^width)")
    w("  function fa_s(a, b, c : std_logic_vector) return std_logic_vector is")
    w("  begin")
    w("    return a xor b xor c;")
    w("  end function;")
    w("  function fa_c(a, b, c : std_logic_vector) return std_logic_vector is")
    w("    variable m : std_logic_vector(a'length - 1 downto 0);")
    w("  begin")
    w("    m := (a and b) or (a and c) or (b and c);")
    w("    return m(a'length - 2 downto 0) & '0';")
    w("  end function;")
    w("  -- x * 2^k as a w-bit vector (a wire)")
    w("  function sh(x : signed; k : natural; w : positive) return std_logic_vector is")
    w("  begin")
    w("    return std_logic_vector(shift_left(resize(x, w), k));")
    w("  end function;")
    w("")
    w(f"  signal vpipe : std_logic_vector({LATENCY - 1} downto 0);")
    w("  signal valid_r : std_logic;")
    w("  signal busy, accept : std_logic;  -- a sample in flight; a strobe that starts one")
    lines += status_signal_lines()
    for name in used:
        w(f"  signal {', '.join(f'r_{ports_in[name]}_{c}' for c in INPUT_COPIES)} : "
          f"signed({qdag.formats[dag.inputs[name]].width - 1} downto 0);")
    for name, p in ports_out.items():
        w(f"  signal out_{p} : signed({qdag.formats[dag.outputs[name]].width - 1} downto 0);")
    for jt in joints:
        lines.extend(jt.decl)
    w("begin")
    w("  accept <= strobe and not busy;")
    w("  control : process (clk)")
    w("  begin")
    w("    if rising_edge(clk) then")
    w("      -- the inputs are sampled into three copies, one for L's tree (and P), one for A's, one for T's: fewer")
    w("      -- loads per register. Their reset values differ (they are never read before a strobe), so that")
    w("      -- synthesis keeps them apart")
    w("      if accept = '1' then")
    for name in used:
        w(f"        r_{ports_in[name]}_t <= {ports_in[name]};")
    w("      end if;")
    w("      if rst = '1' then")
    w("        vpipe <= (others => '0');")
    w("        valid_r <= '0';")
    w("        busy <= '0';")
    lines.extend(status_reset_lines())
    for name in used:
        w(f"        r_{ports_in[name]}_l <= (others => '0');")
        w(f"        r_{ports_in[name]}_a <= (others => '1');")
    w("      else")
    w("        if accept = '1' then  -- sample the inputs")
    for name in used:
        w(f"          r_{ports_in[name]}_l <= {ports_in[name]};")
        w(f"          r_{ports_in[name]}_a <= {ports_in[name]};")
    w("          busy <= '1';")
    w(f"        elsif vpipe({LATENCY - 1}) = '1' then")
    w("          busy <= '0';")
    w("        end if;")
    w(f"        vpipe <= vpipe({LATENCY - 2} downto 0) & accept;")
    w(f"        valid_r <= vpipe({LATENCY - 1});")
    lines.extend(status_update_lines("strobe = '1' and busy = '1'", f"vpipe({LATENCY - 1}) = '1'", "'0'"))
    w("      end if;")
    w("    end if;")
    w("  end process;")
    w("")
    for jt in joints:
        lines.extend(jt.body)
        w("")
    lines += architecture_end(ports_out)
    text = "\n".join(lines) + "\n"
    stages = {i: LATENCY - 1 for i in dag.outputs.values()}
    return VhdlDesign(entity, text, LATENCY, stages, ports_in, ports_out, clock_mhz, 0, 0)


def _emit_joint(j: int, plan: JointPlan, ports_in: Mapping[str, str], port_out: str) -> _Joint:
    """Declarations and the process of output ``j`` (stages 0–3 and the P registers' pipeline)."""
    jt = _Joint(j, plan)
    wd, t_sum = plan.width, plan.l_sum + plan.a_sum
    # the P registers: the previous sample's part of each sum, k·(x − y) (smc-cf's e_prev), plus every constant of
    # the sum's stage-0 tree. P stage 0: ¬y; 1: d = x + ¬y + 1; 2: the L and A parts as compressor trees of d; 3: T's
    # three copies from those two pairs; then all load (P is read again only by the next sample's stage 0, at least
    # LATENCY + 1 cycles after this strobe). ¬y is a register of its own: a subtractor reading y itself would share
    # its carry cells' x xor ¬y with the stage-0 compressors, which read the same bits (Yosys), a carry cell
    # before them.
    ops = {name: jt.operands([(f"r_{ports_in[x]}_{name}", k) for x, k in s.now.items()])
           for name, s in (("l", plan.l_sum), ("a", plan.a_sum), ("t", t_sum))}
    (x, y), k_prev = _prev_difference(plan, list(ports_in))
    dw = plan.input_width + 1
    p_const = {"l": ops["l"][1], "a": ops["a"][1], "t": ops["t"][1] + plan.rounding_add,
               "th": ops["t"][1] - plan.t_hi - 1, "tl": ops["t"][1] - plan.t_lo}
    pp = _Compressors("p")
    pairs_la = {}
    for p in ("l", "a"):
        p_ops, p_nots = jt.operands([(f"d_{j}", k_prev[p])])
        pairs_la[p] = pp.reduce(p_ops + [jt.const(p_const[p] + p_nots)], 2, STAGE0_LEVELS)
        if len(pairs_la[p]) > 2:
            raise ValueError(f"carry-save: output {plan.output!r}: the previous sample's part of {p.upper()} has "
                             f"{len(p_ops)} signed digits, more than one compressor stage reduces (5); use fewer "
                             "gain digits")
    pt = _Compressors("q")
    la_regs = [f"pp_{p}_{j}({i})" for p in ("l", "a") for i in range(2)]
    la_pair = pt.reduce(la_regs, 2)  # shared by the three copies, which differ only in their constant
    pairs_t = {p: pt.reduce(la_pair + [jt.const(p_const[p] - p_const["l"] - p_const["a"])], 2)
               for p in ("t", "th", "tl")}
    jt.decl += [f"  signal ny_{j}, d_{j} : signed({dw - 1} downto 0);",
                *(f"  signal pp_{p}_{j} : w{j}_vec(0 to 1);" for p in (*pairs_la, *pairs_t, "l2", "a2"))]
    pp_code = ["      -- the P registers' pipeline: the previous-sample part of the next sample's sums",
               f"      ny_{j} <= not resize(r_{ports_in[y]}_l, {dw});",
               f"      d_{j} <= resize(r_{ports_in[x]}_l, {dw}) + ny_{j} + 1;", *pp.code,
               *(f"      pp_{p}_{j}({i}) <= {v};" for p, vs in pairs_la.items() for i, v in enumerate(vs)), *pt.code,
               *(f"      pp_{p}_{j}({i}) <= {v};" for p, vs in pairs_t.items() for i, v in enumerate(vs)),
               # P_L and P_A add a copy of their pairs, a cycle later: an adder reading the pairs themselves would
               # share its A xor B with the compressors of T's copies, a carry cell before them
               f"      pp_l2_{j} <= pp_l_{j};", f"      pp_a2_{j} <= pp_a_{j};"]
    p_reset = {p: jt.const(c) for p, c in p_const.items()}
    # stage 0: L, A, and T three times (its copies differ only in P, the last operand)
    s0 = _Compressors("z")
    s0_out = {name: s0.reduce(ops[src][0] + [f"p_{name}_{j}"], 4, STAGE0_LEVELS) for name, src in
              (("l", "l"), ("a", "a"), ("t", "t"), ("th", "t"), ("tl", "t"))}
    # stage 1: pairs, and L and A once per constant
    s1 = _Compressors("y")
    s1_in = {name: [f"s0_{name}_{j}({i})" for i in range(len(vs))] for name, vs in s0_out.items()}
    l2, a2 = s1.reduce(s1_in["l"], 2), s1.reduce(s1_in["a"], 2)
    rnd = plan.rounding_add
    pairs = {"ta": s1.reduce(s1_in["t"], 2), "f2": s1.reduce(s1_in["th"], 2), "f3": s1.reduce(s1_in["tl"], 2)}
    for name, (src, k) in {"tb": (l2, plan.a_hi + rnd), "tc": (l2, plan.a_lo + rnd),
                           "f0": (a2, -plan.a_hi - 1), "f1": (a2, -plan.a_lo),
                           "f4": (l2, plan.a_hi - plan.t_hi - 1), "f5": (l2, plan.a_hi - plan.t_lo),
                           "f6": (l2, plan.a_lo - plan.t_hi - 1), "f7": (l2, plan.a_lo - plan.t_lo)}.items():
        pairs[name] = s1.reduce(src + [jt.const(k)], 2)
    ow, lo_bit = plan.out_format.width, plan.out_shift
    jt.decl = [f"  subtype w{j}_t is std_logic_vector({wd - 1} downto 0);",
               f"  type w{j}_vec is array (natural range <>) of w{j}_t;",
               *(f"  constant {n} : w{j}_t := \"{bit_string(v, wd)}\";" for v, n in jt.consts.items()),
               *jt.decl,
               f"  signal {', '.join(f'p_{p}_{j}' for p in p_const)} : w{j}_t;",
               *(f"  signal s0_{n}_{j} : w{j}_vec(0 to {len(vs) - 1});" for n, vs in s0_out.items()),
               *(f"  signal s1_{n}_{j} : w{j}_vec(0 to {len(vs) - 1});" for n, vs in pairs.items()),
               f"  signal ta_{j}, tb_{j}, tc_{j} : signed({ow - 1} downto 0);",
               f"  signal fl_{j} : std_logic_vector(0 to 7);"]
    b = jt.body
    b.append(f"  -- {plan.output}: F = {plan.frac}, W = {wd}; bounds a = [{plan.a_lo}, {plan.a_hi}], "
             f"t = [{plan.t_lo}, {plan.t_hi}] (integers at F)")
    b.append(f"  joint{j} : process (clk)")
    for comp in (pp, pt, s0, s1):
        b += [f"    variable {v} : w{j}_t;" for v in comp.names]
    b.append(f"    variable x : unsigned({wd - 1} downto 0);")
    b.append("  begin")
    b.append("    if rising_edge(clk) then")
    b += pp_code
    b.append("      if rst = '1' then")
    b += [f"        p_{p}_{j} <= {p_reset[p]};" for p in p_const]
    b.append(f"        out_{port_out} <= (others => '0');")
    b.append("      else")
    b.append("        if valid_r = '1' then  -- the cycle after the last stage")
    for p, pair in (("l", "l2"), ("a", "a2"), ("t", "t"), ("th", "th"), ("tl", "tl")):
        b.append(f"          p_{p}_{j} <= std_logic_vector(unsigned(pp_{pair}_{j}(0)) + unsigned(pp_{pair}_{j}(1)));")
    b.append("        end if;")
    b.append("      end if;")
    b.append("      -- stage 0: compressor trees")
    b += s0.code
    b += [f"      s0_{n}_{j}({i}) <= {v};" for n, vs in s0_out.items() for i, v in enumerate(vs)]
    b.append("      -- stage 1: carry-save pairs")
    b += s1.code
    b += [f"      s1_{n}_{j}({i}) <= {v};" for n, vs in pairs.items() for i, v in enumerate(vs)]
    b.append("      -- stage 2: the candidates and the flags, every carry chain in parallel")
    for name in ("ta", "tb", "tc"):
        b.append(f"      x := unsigned(s1_{name}_{j}(0)) + unsigned(s1_{name}_{j}(1));")
        b.append(f"      {name}_{j} <= signed(x({lo_bit + ow - 1} downto {lo_bit}));")
    # a flag is the sign bit of its chain, registered as it is (an inverter would be a LUT between the chain and
    # its register, which the placer then puts far from the chain): even flags hold value − bound − 1, so
    # value > bound when the flag is '0'; odd flags hold value − bound, so value < bound when it is '1'
    for i in range(8):
        b.append(f"      x := unsigned(s1_f{i}_{j}(0)) + unsigned(s1_f{i}_{j}(1));")
        b.append(f"      fl_{j}({i}) <= x({wd - 1});")
    hi, lo = bit_string(plan.out_hi, ow), bit_string(plan.out_lo, ow)

    def select(v: str, f_hi: int, f_lo: int) -> str:
        return (f"if fl_{j}({f_hi}) = '0' then out_{port_out} <= \"{hi}\"; elsif fl_{j}({f_lo}) = '1' then "
                f"out_{port_out} <= \"{lo}\"; else out_{port_out} <= {v}_{j}; end if;")

    b += ["      -- stage 3: the output select (A above a_hi: L + a_hi; below a_lo: L + a_lo; else T = L + A)",
          f"      if rst = '0' and vpipe({LATENCY - 1}) = '1' then",
          f"        if fl_{j}(0) = '0' then {select('tb', 4, 5)}",
          f"        elsif fl_{j}(1) = '1' then {select('tc', 6, 7)}",
          f"        else {select('ta', 2, 3)} end if;",
          "      end if;", "    end if;", "  end process;"]
    return jt


__all__ = ["GENERATOR", "LATENCY", "JointPlan", "LinearSum", "generate_carry_save_vhdl", "naf", "plan_joints"]
