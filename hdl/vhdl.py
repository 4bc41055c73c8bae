"""VHDL-2008 (numeric_std only) generation from a :class:`~armbench.hdl.golden.QuantisedDag`.

The generated entity computes exactly what the golden model computes (same raw widths, same rounding: add
2^(s−1) then shift right arithmetically, same saturation, same table contents):

- ports: ``clk``, ``rst`` (synchronous, active high), ``strobe`` (one-cycle pulse: a new sample on the inputs),
  one ``signed`` port per graph input and output, ``valid`` (one-cycle pulse: new outputs);
- the inputs are registered on ``strobe`` and held, outputs are registered and change only with ``valid``;
- a pipeline: each node is placed in a stage by a timing model (:func:`schedule`, budget from the target clock);
  stage k is computed in the k-th cycle after the strobe edge, and a value read later is taken from its register,
  loaded as the sample passes stage k. The outputs are valid ``LATENCY`` = (last stage + 1) clock cycles after
  the strobe edge; the ``delay`` registers (the previous sample) are updated on that same edge, so strobes must be
  at least ``LATENCY + 1`` cycles apart (the control period is 1 ms);
- a reuse factor R > 1 shares ⌈products / R⌉ multiplier units: each unit computes one product per stage, its
  operands selected by the stage the sample is in (the schedule puts at most that many products in a stage);
- no vendor primitives; multipliers are ``*`` of ``signed`` (synthesis maps them to DSP blocks).

The header says what generated the file and with which parameters, and carries no date (reproducible output).
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Mapping

from .golden import TABLE_OPS, QuantisedDag
from .ranges import node_label

GENERATOR = "armbench.hdl.vhdl"
GENERATOR_VERSION = "2"
STABLE_OPS = ("input", "const", "delay")  # held for the whole sample period: read directly, never re-registered
TABLE_READ_STAGES = 2  # a table value is read two stages after its own: the block RAM's register, then a fabric one
# a shared multiplier's result is ready this many stages after its issue: the operands are registered twice and the
# product twice, so that the registers next to a MULT18X18D are fed by registers (the routing into and out of the
# DSP column, 2–3.6 ns each way, then has a whole cycle)
SHARED_MUL_STAGES = 4
RESERVED = {
    "abs", "access", "after", "alias", "all", "and", "architecture", "array", "assert", "attribute", "begin",
    "block", "body", "buffer", "bus", "case", "component", "configuration", "constant", "disconnect", "downto",
    "else", "elsif", "end", "entity", "exit", "file", "for", "function", "generate", "generic", "group", "guarded",
    "if", "impure", "in", "inertial", "inout", "is", "label", "library", "linkage", "literal", "loop", "map", "mod",
    "nand", "new", "next", "nor", "not", "null", "of", "on", "open", "or", "others", "out", "package", "port",
    "postponed", "procedure", "process", "pure", "range", "record", "register", "reject", "rem", "report", "return",
    "rol", "ror", "select", "severity", "signal", "shared", "sla", "sll", "sra", "srl", "subtype", "then", "to",
    "transport", "type", "unaffected", "units", "until", "use", "variable", "wait", "when", "while", "with", "xnor",
    "xor", "context", "force", "parameter", "release", "default", "protected", "sequence", "property", "clk", "rst",
    "strobe", "valid", "std_logic", "signed", "unsigned", "integer", "rescale", "clampv", "selectv", "relu",
}


@dataclasses.dataclass(frozen=True)
class TimingModel:
    """Rough ECP5 combinational delays (ns) used to place pipeline registers; calibrated against nextpnr-ecp5.

    ``budget`` is the clock period minus ``overhead`` (clock-to-out, setup, clock skew)."""

    # calibrated on yosys 0.70 / nextpnr-ecp5 (LFE5U-45F, speed 6) critical paths: a carry chain costs ≈ 1.3 ns of
    # routing into it, 0.45 ns entry + 0.07 ns per 2 bits + 0.4 ns exit; a signed compare needs a LUT after the
    # chain and a clamp's select another, each with ≈ 1 ns of routing (a 38-bit clamp alone: 8.0 ns, 122 MHz;
    # two 37-bit adds in series: 8.4 ns, 119 MHz); clock-to-out 0.52 ns; a shared multiplier's result re-aligned
    # (rounding chain, saturation) and then selected as another one's operand (LUT, PFUMX, L6MUX): 10.5 ns.
    # Earlier points: a registered 18×18 product 143.8 MHz; a 27-bit subtract saturated to 18 bits 144.5 MHz
    route: float = 1.3          # per operation (a routing hop)
    carry_per_bit: float = 0.033  # a carry chain, per bit
    carry_base: float = 0.9     # its entry and exit
    mul18: float = 4.65         # one MULT18X18D (operands ≤ 18 bits), combinational (yosys packs no registers)
    mul_wide: float = 9.0       # a multiplier split over several DSPs plus the adders of the partial products
    table: float = 6.0          # a sin/cos/tanh ROM: yosys maps large ones to block RAM (5.6 ns clock-to-out)
    saturate: float = 2.8       # sign-extension check of the top bits (LUT tree) and the 18-bit output mux
    mux: float = 2.6            # a clamp's compare LUT and select LUT, with their routing
    operand_mux: float = 3.6    # the operand select of a shared multiplier (reuse > 1): LUT, PFUMX, L6MUX levels
    overhead: float = 1.0       # clock-to-out, setup, the register's input

    def adder(self, width: int) -> float:
        return self.carry_base + self.carry_per_bit * width

    def budget(self, clock_mhz: float) -> float:
        return 1000.0 / clock_mhz - self.overhead


def power_of_two_product(qdag: QuantisedDag, i: int) -> tuple[int, int] | None:
    """(operand node, k) when node ``i`` multiplies by a constant whose integer is 2^k (k ≥ 0): a shift, a wire in
    hardware (the shift-add trees of smc-cf's fast form); None otherwise."""
    node = qdag.dag.nodes[i]
    if node.op != "mul":
        return None
    for c, x in ((node.args[1], node.args[0]), (node.args[0], node.args[1])):
        v = qdag.const_ints.get(c)
        if qdag.dag.nodes[c].op == "const" and v is not None and v > 0 and v & (v - 1) == 0:
            return x, v.bit_length() - 1
    return None


def is_multiplier(qdag: QuantisedDag, i: int) -> bool:
    """True for a product that needs a multiplier (not a product by a power of two)."""
    return qdag.dag.nodes[i].op == "mul" and power_of_two_product(qdag, i) is None


def op_delay(qdag: QuantisedDag, i: int, tm: TimingModel) -> float:
    """Estimated combinational delay of node ``i`` including its re-alignment (rounding add, saturation), ns."""
    node = qdag.dag.nodes[i]
    if node.op in STABLE_OPS:
        return 0.0
    raw, f = qdag.raw[i], qdag.formats[i]
    a = [qdag.formats[j] for j in node.args]
    shift_product = power_of_two_product(qdag, i) is not None  # wires
    t = 0.0 if shift_product else tm.route
    if node.op in ("add", "sub", "neg"):
        t += tm.adder(raw.width)
    elif shift_product:
        pass
    elif node.op == "mul":
        t += tm.mul18 if _narrow_product(qdag, i) else tm.mul_wide
    elif node.op == "clamp":
        t += tm.adder(raw.width) + tm.mux
    elif node.op == "relu":
        t += 0.4
    elif node.op in TABLE_OPS:
        return t + tm.table
    shift = (a[0].frac if node.op in ("neg", "clamp", "relu", "cast", "output") else raw.frac) - f.frac
    if (node.op in ("cast", "output") or shift_product) and shift == 0 and not qdag.saturates[i]:
        return 0.0  # a wire
    if shift > 0 and qdag.rounding == "nearest":
        t += tm.adder(raw.width - shift + 1)
    if qdag.saturates[i]:  # saturation: a LUT tree on the top bits and a mux
        t += tm.saturate
    return t


def schedule(qdag: QuantisedDag, clock_mhz: float = 150.0, tm: TimingModel | None = None,
             max_muls: int | None = None) -> dict[int, int]:
    """Pipeline stage of every node: ASAP, a register inserted where the estimated path exceeds the budget, and
    at most ``max_muls`` multiplications per stage (the shared multiplier units, when a reuse factor is set)."""
    return schedule_split(qdag, clock_mhz, tm, max_muls)[0]


def _narrow_product(qdag: QuantisedDag, i: int) -> bool:
    return max(qdag.formats[j].width for j in qdag.dag.nodes[i].args) <= 18


def schedule_split(qdag: QuantisedDag, clock_mhz: float = 150.0, tm: TimingModel | None = None,
                   max_muls: int | None = None) -> tuple[dict[int, int], dict[int, int], dict[int, int]]:
    """:func:`schedule`, the clamps split over two stages (clamp node → the stage of its compare), and, with
    ``max_muls`` (shared multipliers), each product's issue stage (mul node → the stage its operands are selected
    in; the product node's own stage is ``SHARED_MUL_STAGES`` later).

    A clamp that does not fit after its argument is split when its compare does (the compare's result is
    registered and the select happens in the next stage), or when the whole clamp would not fit a stage even
    alone; the clamp node's own stage is then the select's."""
    tm = tm or TimingModel()
    budget = tm.budget(clock_mhz)
    if budget <= 0:
        raise ValueError(f"clock {clock_mhz} MHz leaves no time per stage (overhead {tm.overhead} ns)")
    stage: dict[int, int] = {}
    arrival: dict[int, float] = {}
    compare: dict[int, int] = {}
    issue: dict[int, int] = {}
    muls: dict[int, int] = {}
    ready: dict[int, int] = {}  # the stage from which a node can be read (a table: two stages after its own)
    for i, node in enumerate(qdag.dag.nodes):
        d = op_delay(qdag, i, tm)
        live = [j for j in node.args if qdag.dag.nodes[j].op not in STABLE_OPS]
        s = max((ready[j] for j in live), default=0)
        t0 = max((arrival[j] for j in live if ready[j] == s and stage[j] == s), default=0.0)
        t = t0 + d
        if node.op == "clamp" and t > budget:
            d_cmp = tm.route + tm.adder(qdag.raw[i].width) + tm.mux / 2  # compare chain and its flag LUT
            if t0 + d_cmp <= budget:
                compare[i], s, t = s, s + 1, d - d_cmp
            elif d > budget:
                compare[i], s, t = s + 1, s + 2, d - d_cmp
            else:
                s, t = s + 1, d
        elif max_muls is not None and is_multiplier(qdag, i):
            # a shared, pipelined multiplier: operands selected and registered in the issue stage, the result
            # re-aligned SHARED_MUL_STAGES later
            if t0 + tm.route + tm.operand_mux > budget and any(arrival[j] > 0 for j in live if stage[j] == s):
                s += 1
            while muls.get(s, 0) >= max_muls:
                s += 1
            muls[s] = muls.get(s, 0) + 1
            issue[i] = s
            s, t = s + SHARED_MUL_STAGES, d - tm.route - (tm.mul18 if _narrow_product(qdag, i) else tm.mul_wide)
        elif t > budget and any(arrival[j] > 0 for j in live if stage[j] == s):
            s, t = s + 1, d
        stage[i], arrival[i] = s, t
        # a table's register is the block RAM's own (slow clock-to-out): it is copied once more into a fabric
        # register before anything reads it
        ready[i] = s + TABLE_READ_STAGES if node.op in TABLE_OPS else s
    return stage, compare, issue


def vhdl_name(name: str) -> str:
    """A legal, readable VHDL identifier for ``name`` (graph input/output names, labels)."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    ident = re.sub(r"_+", "_", ident).strip("_") or "x"
    if not ident[0].isalpha():
        ident = "p_" + ident
    if ident.lower() in RESERVED:
        ident = "p_" + ident
    return ident


def bit_string(value: int, width: int) -> str:
    """``value`` as ``width`` two's-complement bits, the body of a VHDL bit-string literal."""
    return format(value & ((1 << width) - 1), f"0{width}b")


def port_names(qdag: QuantisedDag) -> tuple[dict[str, str], dict[str, str]]:
    """(graph input name → VHDL port, graph output name → VHDL port).

    :raises ValueError: names that collide as VHDL identifiers (VHDL is case-insensitive)."""
    dag = qdag.dag
    ports_in = {name: vhdl_name(name) for name in dag.inputs}
    ports_out = {name: vhdl_name(name) for name in dag.outputs}
    lowered = [p.lower() for p in (*ports_in.values(), *ports_out.values())]
    if len(set(lowered)) != len(lowered):
        raise ValueError(f"graph {dag.name!r}: input/output names collide as VHDL identifiers "
                         f"(case-insensitive): {sorted(lowered)}")
    return ports_in, ports_out


def entity_declaration(qdag: QuantisedDag, entity: str, ports_in: Mapping[str, str],
                       ports_out: Mapping[str, str]) -> list[str]:
    """The header's port list, the library clauses and the entity (clk, rst, strobe, the graph's ports as
    ``signed`` in their formats, valid): the interface every generated controller shares."""
    dag = qdag.dag
    lines = ["-- Ports:"]
    lines += [f"--   {p:<12} in   {qdag.formats[dag.inputs[name]]}" for name, p in ports_in.items()]
    lines += [f"--   {p:<12} out  {qdag.formats[dag.outputs[name]]}" for name, p in ports_out.items()]
    lines += ["", "library ieee;", "use ieee.std_logic_1164.all;", "use ieee.numeric_std.all;", "",
              f"entity {entity} is", "  port (", "    clk    : in  std_logic;", "    rst    : in  std_logic;",
              "    strobe : in  std_logic;"]
    lines += [f"    {p} : in  signed({qdag.formats[dag.inputs[name]].width - 1} downto 0);"
              for name, p in ports_in.items()]
    lines += [f"    {p} : out signed({qdag.formats[dag.outputs[name]].width - 1} downto 0);"
              for name, p in ports_out.items()]
    return lines + ["    valid  : out std_logic", "  );", f"end entity {entity};", ""]


def architecture_end(ports_out: Mapping[str, str]) -> list[str]:
    """The end of every generated architecture: each output port driven by its register ``out_<port>``, ``valid``
    by ``valid_r``."""
    return [f"  {p} <= out_{p};" for p in ports_out.values()] + ["  valid <= valid_r;", "end architecture rtl;"]


@dataclasses.dataclass
class VhdlDesign:
    """Generated VHDL and its facts (the entity name, pipeline latency in clock cycles, stages, ports)."""

    entity: str
    text: str
    latency: int
    stages: dict[int, int]
    ports_in: dict[str, str]
    ports_out: dict[str, str]
    clock_mhz: float
    multipliers: int
    dsp_estimate: int

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def dsp_blocks(wa: int, wb: int) -> int:
    """Estimated MULT18X18D blocks of a wa × wb signed product: ⌈(wa−1)/17⌉·⌈(wb−1)/17⌉ (1 up to 18 × 18)."""
    return -(-(wa - 1) // 17) * -(-(wb - 1) // 17) if max(wa, wb) > 18 else 1


def dsp_count(qdag: QuantisedDag) -> tuple[int, int]:
    """(number of multipliers, estimated MULT18X18D blocks, :func:`dsp_blocks` per multiplier)."""
    widths = [tuple(qdag.formats[j].width for j in node.args) for i, node in enumerate(qdag.dag.nodes)
              if is_multiplier(qdag, i)]
    return len(widths), sum(dsp_blocks(wa, wb) for wa, wb in widths)


def constant_products(qdag: QuantisedDag) -> bool:
    """True when the graph has products and every one has a constant operand (smc-cf's folded gains): synthesis
    can then build them from adders in LUTs (``synthesise(..., nodsp=True)``), the arithmetic unchanged."""
    muls = [n for i, n in enumerate(qdag.dag.nodes) if is_multiplier(qdag, i)]
    return bool(muls) and all(any(qdag.dag.nodes[j].op == "const" for j in n.args) for n in muls)


def generate_vhdl(qdag: QuantisedDag, entity: str | None = None, *, clock_mhz: float = 150.0, reuse: int = 1,
                  parameters: Mapping[str, object] | None = None, tm: TimingModel | None = None) -> VhdlDesign:
    """The VHDL-2008 entity of ``qdag`` (see the module docstring).

    :param reuse: multiplier reuse factor R: 1 = one multiplier per product; R > 1 = ⌈products / R⌉ shared units,
        each doing one product per pipeline stage (operands selected by the stage), so the pipeline gets longer.
    :param parameters: extra generation parameters written into the header (e.g. the controller's gains).
    :raises ValueError: a bad reuse factor, names that collide in VHDL (case-insensitive).
    """
    if not (isinstance(reuse, int) and reuse >= 1):
        raise ValueError(f"reuse factor must be an int ≥ 1, got {reuse!r}")
    dag = qdag.dag
    entity = vhdl_name(entity or dag.name)
    n_mul, n_dsp = dsp_count(qdag)
    n_units = -(-n_mul // reuse) if reuse > 1 and n_mul else None
    tm = tm or TimingModel()
    stages, compare, issue = schedule_split(qdag, clock_mhz, tm, max_muls=n_units)
    units: dict[int, int] = {}  # mul node → shared unit
    unit_muls: dict[int, list[int]] = {}
    if n_units is not None:
        per_stage: dict[int, int] = {}
        for i in range(len(dag.nodes)):
            if is_multiplier(qdag, i):
                u = per_stage.get(issue[i], 0)
                per_stage[issue[i]] = u + 1
                units[i] = u
                unit_muls.setdefault(u, []).append(i)
    # a shared unit is as wide as its widest operands
    unit_widths = {u: tuple(max(qdag.formats[dag.nodes[i].args[k]].width for i in members) for k in (0, 1))
                   for u, members in unit_muls.items()}
    if n_units is not None:
        n_dsp = sum(dsp_blocks(wa, wb) for wa, wb in unit_widths.values())
    ports_in, ports_out = port_names(qdag)
    sig = {}
    for i, node in enumerate(dag.nodes):
        label = node_label(dag, i)
        base = f"n{i}" if label == f"n{i}_{node.op}" else f"n{i}_{vhdl_name(label)}"
        sig[i] = {"input": f"in_{ports_in.get(node.param, '')}", "const": f"c{i}", "delay": f"d{i}_"
                  + vhdl_name(label)}.get(node.op, base)
    consumers: dict[int, list[int]] = {i: [] for i in range(len(dag.nodes))}
    for i, node in enumerate(dag.nodes):
        for j in node.args:
            consumers[j].append(i)
    ends = [i for i, n in enumerate(dag.nodes) if n.op == "output"] + [n.args[0] for n in dag.nodes if n.op == "delay"]
    last = max((stages[i] for i in ends), default=0)
    # a value is valid during its stage's cycle; a later reader (a later stage, or the outputs and delay registers
    # at the last stage) reads its register, loaded when the sample passes that stage
    registered = {j for j, cs in consumers.items()
                  if dag.nodes[j].op not in STABLE_OPS and any(stages[c] > stages[j] for c in cs)}
    registered |= {j for j in ends if dag.nodes[j].op not in STABLE_OPS and stages[j] < last}
    # tables read from stage + 2 on: their (block RAM) register, then a copy in a fabric register
    twice = {j for j in registered if dag.nodes[j].op in TABLE_OPS}
    latency = last + 1
    rnd = "true" if qdag.rounding == "nearest" else "false"

    def ref(j: int, user: int) -> str:
        return ref_at(j, stages[user])

    def ref_at(j: int, stage: int) -> str:
        """Node j read in pipeline stage ``stage``: its signal in its own stage, its register later (a table's
        fabric copy from two stages on)."""
        if dag.nodes[j].op in STABLE_OPS or stages[j] == stage:
            return sig[j]
        if j in twice and stage >= stages[j] + TABLE_READ_STAGES:
            return sig[j] + "_rr"
        return sig[j] + "_r"

    def end_ref(j: int) -> str:
        return ref_at(j, last)

    def fmt_of(i: int) -> str:
        f = qdag.formats[i]
        return f"signed({f.width - 1} downto 0)"

    lines: list[str] = []
    w = lines.append
    # -- header
    params = dict(parameters or {})
    w(f"-- {entity}: generated by {GENERATOR} v{GENERATOR_VERSION} (armbench) from the graph {dag.name!r}.")
    w("-- Do not edit: regenerate with `armbench export-hdl`. VHDL-2008, ieee.numeric_std only.")
    w("--")
    w(f"-- Pipeline: LATENCY = {latency} clock cycles from the strobe edge to valid outputs "
      f"(stages scheduled for {clock_mhz:g} MHz).")
    w("-- Inputs are registered on strobe and held; outputs and the delay registers (previous sample) update on")
    w(f"-- the edge where valid rises. Strobes must be >= {latency + 1} cycles apart. rst: synchronous, active high.")
    w(f"-- Fixed point: two's complement, sN.F = N bits with F fraction bits; rounding {qdag.rounding!r}"
      f"{' (add 2^(s-1), shift right)' if qdag.rounding == 'nearest' else ' (floor)'}; every narrowing saturates.")
    if n_units is None:
        w(f"-- Multipliers: {n_mul}, fully parallel (reuse factor 1; about {n_dsp} MULT18X18D).")
    else:
        w(f"-- Multipliers: {n_mul} on {len(unit_muls)} shared units (reuse factor {reuse}: at most {n_units} products"
          f" per stage; about {n_dsp} MULT18X18D), each pipelined: operands and product registered twice.")
    for k, v in params.items():
        w(f"-- {k}: {v}")
    lines += entity_declaration(qdag, entity, ports_in, ports_out)
    w(f"architecture rtl of {entity} is")
    w("  -- x (any width) * 2^-s re-aligned to w bits: round (add 2^(s-1)) when rnd, shift, saturate when sat")
    w("  -- (sat is false only where the formats prove that the value fits)")
    w("  function rescale(x : signed; s : integer; w : positive; rnd : boolean; sat : boolean := true)")
    w("    return signed is")
    w("    constant L : positive := maximum(x'length + 2 + maximum(-s, 0), w + 1);")
    w("    variable v : signed(L - 1 downto 0);")
    w("    variable r : signed(w - 1 downto 0);")
    w("  begin")
    w("    v := resize(x, L);")
    w("    if s > 0 then")
    w("      if rnd then")
    w("        v := v + shift_left(to_signed(1, L), s - 1);")
    w("      end if;")
    w("      v := shift_right(v, s);")
    w("    elsif s < 0 then")
    w("      v := shift_left(v, -s);")
    w("    end if;")
    w("    r := v(w - 1 downto 0);")
    w("    -- overflow when the bits above w-1 are not copies of the sign bit: saturate (no comparator chain)")
    w("    if sat and v(L - 1 downto w - 1) /= (L - 1 downto w - 1 => v(L - 1)) then")
    w("      r := (others => not v(L - 1));")
    w("      r(w - 1) := v(L - 1);")
    w("    end if;")
    w("    return r;")
    w("  end function;")
    w("")
    if compare:
        w("  -- the select of a clamp whose compare was registered in the stage before (lt: x < lo, gt: x > hi)")
        w("  function selectv(lt, gt : std_logic; x, lo, hi : signed) return signed is")
        w("  begin")
        w("    if lt = '1' then")
        w("      return lo;")
        w("    elsif gt = '1' then")
        w("      return hi;")
        w("    end if;")
        w("    return x;")
        w("  end function;")
        w("")
    w("  function clampv(x, lo, hi : signed) return signed is")
    w("  begin")
    w("    if x < lo then")
    w("      return lo;")
    w("    elsif x > hi then")
    w("      return hi;")
    w("    end if;")
    w("    return x;")
    w("  end function;")
    w("")
    w(f"  constant LATENCY : positive := {latency};")
    w("  signal vpipe : std_logic_vector(LATENCY - 1 downto 0);")
    table_types = []
    for i, node in enumerate(dag.nodes):
        f = qdag.formats[i]
        if node.op == "const":
            w(f"  constant {sig[i]} : {fmt_of(i)} := \"{bit_string(qdag.const_ints[i], f.width)}\";  "
              f"-- {node.param!r} as {f}")
        elif node.op == "clamp":
            fa = qdag.formats[node.args[0]]
            lo, hi = qdag.clamp_ints[i]
            w(f"  constant {sig[i]}_lo : signed({fa.width - 1} downto 0) := \"{bit_string(lo, fa.width)}\";"
              f"  -- {node.param[0]!r}")
            w(f"  constant {sig[i]}_hi : signed({fa.width - 1} downto 0) := \"{bit_string(hi, fa.width)}\";"
              f"  -- {node.param[1]!r}")
        elif node.op in TABLE_OPS:
            table = qdag.tables[i]
            tname = f"{sig[i]}_rom_t"
            table_types.append(i)
            w(f"  type {tname} is array (0 to {len(table) - 1}) of {fmt_of(i)};")
            w(f"  constant {sig[i]}_rom : {tname} := (  -- {node.op} over the argument's range, {f}")
            entries = [f"\"{bit_string(int(v), f.width)}\"" for v in table]
            for k in range(0, len(entries), 4):
                w("    " + ", ".join(entries[k:k + 4]) + ("," if k + 4 < len(entries) else ""))
            w("  );")
    for i, node in enumerate(dag.nodes):
        if node.op == "const":
            continue
        comment = f"  -- {node_label(dag, i)}: {node.op}, {qdag.formats[i]}, stage {stages[i]}"
        w(f"  signal {sig[i]} : {fmt_of(i)};{comment if node.op not in ('input',) else ''}")
        if i in registered:
            w(f"  signal {sig[i]}_r : {fmt_of(i)};")
        if i in twice:
            w(f"  signal {sig[i]}_rr : {fmt_of(i)};  -- the fabric copy of the table's register")
        if i in compare:
            w(f"  signal {sig[i]}_lt, {sig[i]}_gt, {sig[i]}_lt_r, {sig[i]}_gt_r : std_logic;  -- split clamp")
    for name, p in ports_out.items():
        w(f"  signal out_{p} : {fmt_of(dag.outputs[name])};")
    for u, members in unit_muls.items():
        wa, wb = unit_widths[u]
        w(f"  signal mu{u}_a, mu{u}_a_r, mu{u}_a_rr : signed({wa - 1} downto 0);  -- shared multiplier {u}: "
          f"{len(members)} products")
        w(f"  signal mu{u}_b, mu{u}_b_r, mu{u}_b_rr : signed({wb - 1} downto 0);")
        w(f"  signal mu{u}_p_r, mu{u}_p_rr : signed({wa + wb - 1} downto 0);")
    w("  signal valid_r : std_logic;")
    w("begin")
    for u, members in unit_muls.items():
        for k, width in enumerate(unit_widths[u]):
            choices = [(issue[i], ref_at(dag.nodes[i].args[k], issue[i])) for i in members]
            expr = " else ".join([f"resize({x}, {width}) when vpipe({st}) = '1'" for st, x in choices[:-1]]
                                 + [f"resize({choices[-1][1]}, {width})"])
            w(f"  mu{u}_{'ab'[k]} <= {expr};  -- operands by issue stage")
    w("  -- combinational datapath (stage by stage)")
    for i, node in enumerate(dag.nodes):
        op = node.op
        if op in STABLE_OPS:
            continue
        f = qdag.formats[i]
        raw = qdag.raw[i]
        a = [ref(j, i) for j in node.args]
        fa = [qdag.formats[j] for j in node.args]
        nosat = "" if qdag.saturates[i] else ", false"
        if op in ("add", "sub"):
            terms = [f"shift_left(resize({a[k]}, {raw.width}), {raw.frac - fa[k].frac})" for k in range(2)]
            sign = "+" if op == "add" else "-"
            expr = f"rescale({terms[0]} {sign} {terms[1]}, {raw.frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op == "mul" and (shift := power_of_two_product(qdag, i)) is not None:
            x, k = shift
            expr = (f"rescale(shift_left(resize({ref(x, i)}, {raw.width}), {k}), {raw.frac - f.frac}, {f.width}, "
                    f"{rnd}{nosat})")
        elif op == "mul" and i in units:
            expr = f"rescale(resize(mu{units[i]}_p_rr, {raw.width}), {raw.frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op == "mul":
            expr = f"rescale({a[0]} * {a[1]}, {raw.frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op == "neg":
            expr = f"rescale(-resize({a[0]}, {raw.width}), {fa[0].frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op == "clamp" and i in compare:
            x = ref_at(node.args[0], compare[i])
            w(f"  {sig[i]}_lt <= '1' when {x} < {sig[i]}_lo else '0';  -- compare in stage {compare[i]}")
            w(f"  {sig[i]}_gt <= '1' when {x} > {sig[i]}_hi else '0';")
            expr = (f"rescale(selectv({sig[i]}_lt_r, {sig[i]}_gt_r, {a[0]}, {sig[i]}_lo, {sig[i]}_hi), "
                    f"{fa[0].frac - f.frac}, {f.width}, {rnd}{nosat})")
        elif op == "clamp":
            expr = f"rescale(clampv({a[0]}, {sig[i]}_lo, {sig[i]}_hi), {fa[0].frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op == "relu":
            zero = f"to_signed(0, {fa[0].width})"
            expr = f"rescale(clampv({a[0]}, {zero}, {a[0]}), {fa[0].frac - f.frac}, {f.width}, {rnd}{nosat})"
        elif op in TABLE_OPS:
            bits = fa[0].width - qdag.table_shift[i]
            top = fa[0].width - 1
            addr = (f"(not {a[0]}({top})) & std_logic_vector({a[0]}({top - 1} downto {qdag.table_shift[i]}))"
                    if bits > 1 else f"(0 => not {a[0]}({top}))")
            expr = f"{sig[i]}_rom(to_integer(unsigned(std_logic_vector'({addr}))))"
        elif op in ("cast", "output"):
            expr = f"rescale({a[0]}, {fa[0].frac - f.frac}, {f.width}, {rnd}{nosat})"
        else:  # pragma: no cover - QuantisedDag rejects other ops
            raise AssertionError(op)
        w(f"  {sig[i]} <= {expr};")
    w("")
    w("  process (clk)")
    w("  begin")
    w("    if rising_edge(clk) then")
    w("      if rst = '1' then")
    w("        vpipe <= (others => '0');")
    w("        valid_r <= '0';")
    for i, node in enumerate(dag.nodes):
        if node.op in ("input", "delay") or i in registered:
            w(f"        {sig[i] + ('_r' if i in registered else '')} <= (others => '0');")
        if i in twice:
            w(f"        {sig[i]}_rr <= (others => '0');")
        if i in compare:
            w(f"        {sig[i]}_lt_r <= '0';")
            w(f"        {sig[i]}_gt_r <= '0';")
    for u in unit_muls:
        for reg in ("a_r", "b_r", "a_rr", "b_rr", "p_r", "p_rr"):
            w(f"        mu{u}_{reg} <= (others => '0');")
    for p in ports_out.values():
        w(f"        out_{p} <= (others => '0');")
    w("      else")
    w("        if strobe = '1' then  -- sample the inputs")
    for name, p in ports_in.items():
        w(f"          {sig[dag.inputs[name]]} <= {p};")
    w("        end if;")
    w("        vpipe <= vpipe(LATENCY - 2 downto 0) & strobe;" if latency > 1 else "        vpipe(0) <= strobe;")
    if registered:
        w("        -- pipeline registers")
    for i in sorted(registered):
        w(f"        if vpipe({stages[i]}) = '1' then")
        w(f"          {sig[i]}_r <= {sig[i]};")
        w("        end if;")
    for u in unit_muls:  # the shared multipliers' pipeline (one product per unit per stage, in flight)
        w(f"        mu{u}_a_r <= mu{u}_a;")
        w(f"        mu{u}_b_r <= mu{u}_b;")
        w(f"        mu{u}_a_rr <= mu{u}_a_r;")
        w(f"        mu{u}_b_rr <= mu{u}_b_r;")
        w(f"        mu{u}_p_r <= mu{u}_a_rr * mu{u}_b_rr;")
        w(f"        mu{u}_p_rr <= mu{u}_p_r;")
    for i in sorted(twice):
        w(f"        if vpipe({stages[i] + 1}) = '1' then")
        w(f"          {sig[i]}_rr <= {sig[i]}_r;")
        w("        end if;")
    for i in sorted(compare):
        w(f"        if vpipe({compare[i]}) = '1' then  -- the compare of a split clamp")
        w(f"          {sig[i]}_lt_r <= {sig[i]}_lt;")
        w(f"          {sig[i]}_gt_r <= {sig[i]}_gt;")
        w("        end if;")
    w("        valid_r <= vpipe(LATENCY - 1);")
    w("        if vpipe(LATENCY - 1) = '1' then  -- the sample is through: latch outputs, advance the delays")
    for name, p in ports_out.items():
        w(f"          out_{p} <= {end_ref(dag.outputs[name])};")
    for i, node in enumerate(dag.nodes):
        if node.op == "delay":
            w(f"          {sig[i]} <= {end_ref(node.args[0])};")
    w("        end if;")
    w("      end if;")
    w("    end if;")
    w("  end process;")
    w("")
    lines += architecture_end(ports_out)
    text = "\n".join(lines) + "\n"
    return VhdlDesign(entity, text, latency, stages, ports_in, ports_out, clock_mhz, n_mul, n_dsp)


__all__ = ["GENERATOR", "GENERATOR_VERSION", "TimingModel", "VhdlDesign", "bit_string", "constant_products",
           "architecture_end", "dsp_blocks", "entity_declaration", "port_names",
           "dsp_count",
           "generate_vhdl", "is_multiplier", "op_delay", "power_of_two_product", "schedule", "schedule_split",
           "vhdl_name"]
