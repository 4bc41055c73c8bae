"""VHDL-2008 (numeric_std only) generation from a :class:`~armbench.hdl.golden.QuantisedDag`.

The generated entity computes exactly what the golden model computes (same raw widths, same rounding: add
2^(s−1) then shift right arithmetically, same saturation, same table contents):

- ports: ``clk``, ``rst`` (synchronous, active high), ``strobe`` (one-cycle pulse: a new sample on the inputs),
  one ``signed`` port per graph input and output, ``valid`` (one-cycle pulse: new outputs), and the status ports
  every generated controller has (:func:`entity_declaration`): ``overflow``, ``overflow_count``, ``missed_count``;
- the inputs are registered on an accepted ``strobe`` and held, outputs are registered and change only with
  ``valid``;
- a pipeline: each node is placed in a stage by a timing model (:func:`schedule`, budget from the target clock);
  stage k is computed in the k-th cycle after the strobe edge, and a value read later is taken from its register,
  loaded as the sample passes stage k. The outputs are valid ``LATENCY`` = (last stage + 1) clock cycles after
  the strobe edge; the ``delay`` registers (the previous sample) and the ``state`` registers (each loads its next
  value) are updated on that same edge, once per sample; reset sets a delay to 0 and a state to its init;
- one sample in flight at a time: a strobe fewer than ``LATENCY + 1`` cycles after the last accepted one (up to
  and including the edge where ``valid`` rises) is ignored (inputs not sampled, no register of the sample in
  flight disturbed) and counted in ``missed_count``; the control period is 1 ms, far longer;
- ``overflow`` (with ``valid``): some re-alignment of that sample saturated, the golden model's
  ``overflow_per_sample``; each node's saturation flag (only where the formats do not prove that it fits) is
  registered where it is computed, and the flags of each stage are OR-ed in the next into a one-bit register per
  stage that follows the sample (the last stage's flags straight into ``overflow``);
- ``select`` is a mux on the sign bit of its condition, ``sign`` a zero test and the sign bit (a 2-bit result);
- a reuse factor R > 1 shares ⌈products / R⌉ multiplier units: each unit computes one product per stage, its
  operands selected by the stage the sample is in (the schedule puts at most that many products in a stage);
- no vendor primitives; multipliers are ``*`` of ``signed`` (synthesis maps them to DSP blocks).

The header says what generated the file and with which parameters, and carries no date (reproducible output).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping

from .dag import Dag, node_label
from .golden import TABLE_OPS, QuantisedDag

GENERATOR = "armbench.hdl.vhdl"
GENERATOR_VERSION = "3"
# held for the whole sample period: read directly, never re-registered
STABLE_OPS = ("input", "const", "delay", "state")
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
    "muxv", "signv", "realign", "overflows", "rescale_ov", "overflow", "overflow_count", "missed_count",
    "overflow_r", "overflow_cnt", "missed_cnt", "busy", "accept", "ovf_pipe",
}
#: bits of the ``overflow_count`` and ``missed_count`` ports (unsigned, saturating at all ones)
COUNTER_BITS = 16


@dataclasses.dataclass(frozen=True)
class TimingModel:
    """Rough ECP5 combinational delays (ns) used to place pipeline registers; calibrated against nextpnr-ecp5.

    ``budget`` is the clock period minus ``overhead`` (clock-to-out, setup, clock skew)."""

    # calibrated on yosys 0.70 / nextpnr-ecp5 (LFE5U-45F, speed 6) critical paths: a carry chain costs ≈ 1.3 ns of
    # routing into it, 0.45 ns entry + 0.07 ns per 2 bits + 0.4 ns exit; a signed compare needs a LUT after the
    # chain and a clamp's select another, each with ≈ 1 ns of routing (a 38-bit clamp alone: 8.0 ns, 122 MHz;
    # two 37-bit adds in series: 8.4 ns, 119 MHz); clock-to-out 0.52 ns; a shared multiplier's result re-aligned
    # (rounding chain, saturation) and then selected as another one's operand (LUT, PFUMX, L6MUX): 10.5 ns.
    # Other points: a registered 18×18 product 143.8 MHz; a 27-bit subtract saturated to 18 bits 144.5 MHz
    route: float = 1.3          # per operation (a routing hop)
    carry_per_bit: float = 0.033  # a carry chain, per bit
    carry_base: float = 0.9     # its entry and exit
    mul18: float = 4.65         # one MULT18X18D (operands ≤ 18 bits), combinational (yosys packs no registers)
    mul_wide: float = 9.0       # a multiplier split over several DSPs plus the adders of the partial products
    table: float = 6.0          # a table ROM: yosys maps large ones to block RAM (5.6 ns clock-to-out)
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
    elif node.op == "select":
        t += tm.mux / 2  # one LUT level: the condition's sign bit selects
    elif node.op == "sign":
        t += tm.mux  # a zero test (LUT tree) and the sign bit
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


def _narrow_product(qdag: QuantisedDag, i: int) -> bool:
    return max(qdag.formats[j].width for j in qdag.dag.nodes[i].args) <= 18


def schedule(qdag: QuantisedDag, clock_mhz: float = 150.0, tm: TimingModel | None = None,
             max_muls: int | None = None) -> tuple[dict[int, int], dict[int, int], dict[int, int]]:
    """(node → pipeline stage, split clamp → the stage of its compare, shared product → its issue stage).

    Stages are ASAP, with a register inserted where the estimated path exceeds the budget of ``clock_mhz``. With
    ``max_muls`` (shared multipliers, a reuse factor > 1) at most that many products are issued per stage: a
    product's operands are selected in its issue stage, and the product node's own stage is
    ``SHARED_MUL_STAGES`` later.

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
    ``signed`` in their formats, valid, the status ports): the interface every generated controller shares.

    Status ports: ``overflow`` (changes with ``valid``: '1' when some re-alignment of that sample saturated, the
    golden model's ``overflow_per_sample``; a clamp node's own clipping is the law, not an overflow),
    ``overflow_count`` (samples with ``overflow`` = '1' since reset) and ``missed_count`` (strobes ignored because
    a sample was in flight, since reset), unsigned :data:`COUNTER_BITS` bits saturating at all ones."""
    dag = qdag.dag
    lines = ["-- Ports:"]
    lines += [f"--   {p:<12} in   {qdag.formats[dag.inputs[name]]}" for name, p in ports_in.items()]
    lines += [f"--   {p:<12} out  {qdag.formats[dag.outputs[name]]}" for name, p in ports_out.items()]
    lines += ["-- Status: overflow (with valid: a re-alignment of that sample saturated), overflow_count (such samples",
              f"-- since reset) and missed_count (strobes ignored while a sample was in flight), {COUNTER_BITS} bits "
              "saturating.",
              "", "library ieee;", "use ieee.std_logic_1164.all;", "use ieee.numeric_std.all;", "",
              f"entity {entity} is", "  port (", "    clk    : in  std_logic;", "    rst    : in  std_logic;",
              "    strobe : in  std_logic;"]
    lines += [f"    {p} : in  signed({qdag.formats[dag.inputs[name]].width - 1} downto 0);"
              for name, p in ports_in.items()]
    lines += [f"    {p} : out signed({qdag.formats[dag.outputs[name]].width - 1} downto 0);"
              for name, p in ports_out.items()]
    return lines + ["    valid  : out std_logic;", "    overflow : out std_logic;",
                    f"    overflow_count : out unsigned({COUNTER_BITS - 1} downto 0);",
                    f"    missed_count : out unsigned({COUNTER_BITS - 1} downto 0)", "  );",
                    f"end entity {entity};", ""]


def handshake_header_lines(latency: int) -> list[str]:
    """The header's comment on strobe spacing, reset and the status ports, for a design of ``latency`` cycles."""
    return [f"-- One sample in flight at a time: a strobe fewer than {latency + 1} cycles after the last accepted one "
            "(up to and",
            "-- including the edge where valid rises) is ignored: the inputs are not sampled, no register of the "
            "sample in",
            "-- flight changes, and missed_count counts it. rst (synchronous, active high) returns every register "
            "(delays,",
            "-- states, outputs, valid, the status counters) to its reset value; the sample in flight is dropped.",
            "-- overflow (with valid): some re-alignment of the sample saturated (the golden model's "
            "overflow_per_sample)."]


def status_signal_lines() -> list[str]:
    """Declarations of the status registers behind the status ports (:func:`entity_declaration`)."""
    return ["  signal overflow_r : std_logic;  -- the status: see the header",
            f"  signal overflow_cnt, missed_cnt : unsigned({COUNTER_BITS - 1} downto 0);"]


def status_reset_lines(indent: str = "        ") -> list[str]:
    """The status registers' synchronous reset (inside the reset branch of a clocked process)."""
    return [f"{indent}overflow_r <= '0';", f"{indent}overflow_cnt <= (others => '0');",
            f"{indent}missed_cnt <= (others => '0');"]


def status_update_lines(missed: str, done: str, flag: str, indent: str = "        ") -> list[str]:
    """The status registers' updates (inside the non-reset branch of a clocked process).

    :param missed: VHDL condition: a strobe arrives while a sample is in flight (ignored, counted).
    :param done: VHDL condition: the edge where ``valid`` rises (the sample's outputs are latched).
    :param flag: VHDL ``std_logic`` expression, valid on that edge: the sample saturated somewhere (``'0'`` for
        a design that cannot saturate: ``overflow_count`` then stays 0)."""
    lines = [f"{indent}if {missed} then  -- a strobe while a sample is in flight: ignored, counted (saturating)",
             f"{indent}  if missed_cnt /= (missed_cnt'range => '1') then",
             f"{indent}    missed_cnt <= missed_cnt + 1;",
             f"{indent}  end if;",
             f"{indent}end if;",
             f"{indent}if {done} then  -- the sample's overflow flag, with valid",
             f"{indent}  overflow_r <= {flag};"]
    if flag != "'0'":
        lines += [f"{indent}  if ({flag}) = '1' and overflow_cnt /= (overflow_cnt'range => '1') then",
                  f"{indent}    overflow_cnt <= overflow_cnt + 1;",
                  f"{indent}  end if;"]
    return lines + [f"{indent}end if;"]


def architecture_end(ports_out: Mapping[str, str]) -> list[str]:
    """The end of every generated architecture: each output port driven by its register ``out_<port>``, ``valid``
    by ``valid_r``, the status ports by their registers (:func:`status_signal_lines`)."""
    return [f"  {p} <= out_{p};" for p in ports_out.values()] + [
        "  valid <= valid_r;", "  overflow <= overflow_r;", "  overflow_count <= overflow_cnt;",
        "  missed_count <= missed_cnt;", "end architecture rtl;"]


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


def dsp_blocks(wa: int, wb: int) -> int:
    """Estimated MULT18X18D blocks of a wa × wb signed product: ⌈(wa−1)/17⌉·⌈(wb−1)/17⌉ (1 up to 18 × 18)."""
    return -(-(wa - 1) // 17) * -(-(wb - 1) // 17) if max(wa, wb) > 18 else 1


def dsp_count(qdag: QuantisedDag) -> tuple[int, int]:
    """(number of multipliers, estimated MULT18X18D blocks: the sum of their :func:`dsp_blocks`)."""
    widths = [tuple(qdag.formats[j].width for j in node.args) for i, node in enumerate(qdag.dag.nodes)
              if is_multiplier(qdag, i)]
    return len(widths), sum(dsp_blocks(wa, wb) for wa, wb in widths)


def constant_products(qdag: QuantisedDag) -> bool:
    """True when the graph has products and every one has a constant operand (smc-cf's folded gains): synthesis
    can then build them from adders in LUTs (``synthesise(..., nodsp=True)``), the arithmetic unchanged."""
    muls = [n for i, n in enumerate(qdag.dag.nodes) if is_multiplier(qdag, i)]
    return bool(muls) and all(any(qdag.dag.nodes[j].op == "const" for j in n.args) for n in muls)


@dataclasses.dataclass
class _Pipeline:
    """The scheduled design :func:`generate_vhdl` writes out: stages, registers, shared multipliers, signal names.

    Stage k is computed in the k-th cycle after the strobe edge; a node read in a later stage (or at the last
    stage, by the outputs and delay registers) is read from its register, loaded as the sample passes its stage."""

    qdag: QuantisedDag
    stages: dict[int, int]  # node → its pipeline stage
    compare: dict[int, int]  # split clamp → the stage of its compare
    issue: dict[int, int]  # shared product → the stage its operands are selected in
    units: dict[int, int]  # shared product → its multiplier unit
    unit_muls: dict[int, list[int]]  # multiplier unit → its products
    unit_widths: dict[int, tuple[int, int]]  # multiplier unit → its operand widths (the widest of its products')
    sig: dict[int, str]  # node → its VHDL signal (or constant)
    registered: set[int]  # nodes read after their own stage: they have a register <sig>_r
    twice: set[int]  # tables among them: read through a second, fabric register <sig>_rr
    last: int  # the last stage
    flagged: dict[int, int]  # live nodes whose re-alignment can saturate → their stage: a flag <sig>_ov each

    @property
    def dag(self) -> Dag:
        return self.qdag.dag

    @property
    def latency(self) -> int:
        """Clock cycles from the strobe edge to valid outputs."""
        return self.last + 1

    @property
    def chain(self) -> range:
        """The stages k with a register ``ovf_pipe(k)``: the sample saturated in a stage before k (from the stage
        after the first flag's to the one before the last)."""
        return range(min(self.flagged.values(), default=self.last) + 1, self.last)

    def flag_registers(self) -> list[int]:
        """Flagged nodes before the last stage: each flag is registered where it is computed (``<sig>_ov_r``), so
        that the OR of a stage's flags has a cycle of its own and pulls no datapath together."""
        return [i for i, s in self.flagged.items() if s < self.last]

    def overflow_at(self, stage: int) -> str:
        """VHDL, in stage ``stage``'s cycle: '1' when the sample saturated in a stage before it (its ``ovf_pipe``
        and the registered flags of the stage before), or, at the last stage, in that stage itself."""
        terms = [f"ovf_pipe({stage - 1})"] if stage - 1 in self.chain else []
        terms += [f"{self.sig[i]}_ov_r" for i, s in self.flagged.items() if s == stage - 1]
        if stage == self.last:
            terms += [f"{self.sig[i]}_ov" for i, s in self.flagged.items() if s == stage]
        return " or ".join(terms) or "'0'"

    def ref_at(self, j: int, stage: int) -> str:
        """Node ``j`` read in pipeline stage ``stage``: its signal in its own stage, its register later (a table's
        fabric copy from two stages on)."""
        if self.dag.nodes[j].op in STABLE_OPS or self.stages[j] == stage:
            return self.sig[j]
        if j in self.twice and stage >= self.stages[j] + TABLE_READ_STAGES:
            return self.sig[j] + "_rr"
        return self.sig[j] + "_r"

    def ref(self, j: int, user: int) -> str:
        """Node ``j`` as node ``user`` reads it (in ``user``'s stage)."""
        return self.ref_at(j, self.stages[user])

    def end_ref(self, j: int) -> str:
        """Node ``j`` as the outputs and delay registers read it (at the last stage)."""
        return self.ref_at(j, self.last)

    def signal_type(self, i: int) -> str:
        """The VHDL type of node ``i``'s signal: ``signed`` of its format's width."""
        return f"signed({self.qdag.formats[i].width - 1} downto 0)"


def _shared_units(qdag: QuantisedDag, issue: Mapping[int, int]
                  ) -> tuple[dict[int, int], dict[int, list[int]], dict[int, tuple[int, int]]]:
    """(product → unit, unit → products, unit → operand widths) of the shared multipliers: the k-th product
    issued in a stage goes to unit k, and a unit is as wide as its widest operands."""
    units: dict[int, int] = {}
    unit_muls: dict[int, list[int]] = {}
    per_stage: dict[int, int] = {}
    for i in range(len(qdag.dag.nodes)):
        if is_multiplier(qdag, i):
            u = per_stage.get(issue[i], 0)
            per_stage[issue[i]] = u + 1
            units[i] = u
            unit_muls.setdefault(u, []).append(i)
    nodes = qdag.dag.nodes
    unit_widths = {u: (max(qdag.formats[nodes[i].args[0]].width for i in members),
                       max(qdag.formats[nodes[i].args[1]].width for i in members))
                   for u, members in unit_muls.items()}
    return units, unit_muls, unit_widths


def _signal_names(dag: Dag, ports_in: Mapping[str, str]) -> dict[int, str]:
    """Node → VHDL name: ``in_<port>`` for an input, ``c<i>`` for a constant, ``d<i>_<label>`` for a delay,
    ``s<i>_<label>`` for a state, ``n<i>[_<label>]`` otherwise."""
    sig = {}
    for i, node in enumerate(dag.nodes):
        label = node_label(dag, i)
        base = f"n{i}" if label == f"n{i}_{node.op}" else f"n{i}_{vhdl_name(label)}"
        sig[i] = {"input": f"in_{ports_in.get(node.param, '')}", "const": f"c{i}",
                  "delay": f"d{i}_" + vhdl_name(label), "state": f"s{i}_" + vhdl_name(label)}.get(node.op, base)
    return sig


def _plan_pipeline(qdag: QuantisedDag, clock_mhz: float, tm: TimingModel, n_units: int | None,
                   ports_in: Mapping[str, str]) -> _Pipeline:
    """Schedule ``qdag`` (at most ``n_units`` products per stage when multipliers are shared) and decide which
    nodes need pipeline registers."""
    dag = qdag.dag
    stages, compare, issue = schedule(qdag, clock_mhz, tm, max_muls=n_units)
    units, unit_muls, unit_widths = _shared_units(qdag, issue) if n_units is not None else ({}, {}, {})
    consumers: dict[int, list[int]] = {i: [] for i in range(len(dag.nodes))}
    for i, node in enumerate(dag.nodes):
        for j in node.args:
            consumers[j].append(i)
    ends = ([i for i, n in enumerate(dag.nodes) if n.op == "output"] + [n.args[0] for n in dag.nodes if n.op == "delay"]
            + list(dag.state_next.values()))
    last = max((stages[i] for i in ends), default=0)
    # a value is valid during its stage's cycle; a later reader (a later stage, or the outputs and delay registers
    # at the last stage) reads its register, loaded when the sample passes that stage
    registered = {j for j, cs in consumers.items()
                  if dag.nodes[j].op not in STABLE_OPS and any(stages[c] > stages[j] for c in cs)}
    registered |= {j for j in ends if dag.nodes[j].op not in STABLE_OPS and stages[j] < last}
    # tables read from stage + 2 on: their (block RAM) register, then a copy in a fabric register
    twice = {j for j in registered if dag.nodes[j].op in TABLE_OPS}
    # the saturation flags of what the outputs and registers need (the golden model's overflow_per_sample)
    flagged = {i: stages[i] for i in sorted(dag.live_nodes()) if qdag.saturates[i]
               and dag.nodes[i].op not in STABLE_OPS and dag.nodes[i].op not in TABLE_OPS}
    return _Pipeline(qdag, stages, compare, issue, units, unit_muls, unit_widths, _signal_names(dag, ports_in),
                     registered, twice, last, flagged)


def _header_lines(p: _Pipeline, entity: str, clock_mhz: float, reuse: int, n_units: int | None, n_mul: int,
                  n_dsp: int, parameters: Mapping[str, object]) -> list[str]:
    """The comment header: generator, latency and strobe spacing, fixed-point conventions, multipliers, the
    generation parameters."""
    rounding = p.qdag.rounding
    lines = [f"-- {entity}: generated by {GENERATOR} v{GENERATOR_VERSION} (armbench) from the graph {p.dag.name!r}.",
             "-- Do not edit: regenerate with `armbench export-hdl`. VHDL-2008, ieee.numeric_std only.",
             "--",
             f"-- Pipeline: LATENCY = {p.latency} clock cycles from the strobe edge to valid outputs "
             f"(stages scheduled for {clock_mhz:g} MHz).",
             "-- Inputs are registered on strobe and held; outputs and the delay registers (previous sample) update on",
             "-- the edge where valid rises.",
             *handshake_header_lines(p.latency),
             *(["-- State registers (feedback) load their next values on that edge too, once per sample; rst sets "
                "them to their init."] if p.dag.state_next else []),
             f"-- Fixed point: two's complement, sN.F = N bits with F fraction bits; rounding {rounding!r}"
             f"{' (add 2^(s-1), shift right)' if rounding == 'nearest' else ' (floor)'}; every narrowing saturates."]
    if n_units is None:
        lines.append(f"-- Multipliers: {n_mul}, fully parallel (reuse factor 1; about {n_dsp} MULT18X18D).")
    else:
        lines.append(f"-- Multipliers: {n_mul} on {len(p.unit_muls)} shared units (reuse factor {reuse}: at most "
                     f"{n_units} products per stage; about {n_dsp} MULT18X18D), each pipelined: operands and product "
                     "registered twice.")
    return lines + [f"-- {k}: {v}" for k, v in parameters.items()]


# the architecture's functions: re-alignment (rounding, saturation) and the clamps' selects
_RESCALE_FUNCTION = """\
  -- x (any width) * 2^-s re-aligned for w bits: round (add 2^(s-1)) when rnd, shift; wide enough to saturate
  function realign(x : signed; s : integer; w : positive; rnd : boolean) return signed is
    constant L : positive := maximum(x'length + 2 + maximum(-s, 0), w + 1);
    variable v : signed(L - 1 downto 0);
  begin
    v := resize(x, L);
    if s > 0 then
      if rnd then
        v := v + shift_left(to_signed(1, L), s - 1);
      end if;
      v := shift_right(v, s);
    elsif s < 0 then
      v := shift_left(v, -s);
    end if;
    return v;
  end function;

  -- '1' when v does not fit w bits: the bits above w-1 are not copies of the sign bit (no comparator chain)
  function overflows(v : signed; w : positive) return std_logic is
  begin
    if v(v'high downto v'low + w - 1) /= (v'high downto v'low + w - 1 => v(v'high)) then
      return '1';
    end if;
    return '0';
  end function;

  -- x re-aligned to w bits and saturated when sat (sat is false only where the formats prove that it fits)
  function rescale(x : signed; s : integer; w : positive; rnd : boolean; sat : boolean := true)
    return signed is
    constant v : signed := realign(x, s, w, rnd);
    variable r : signed(w - 1 downto 0);
  begin
    r := v(v'low + w - 1 downto v'low);
    if sat and overflows(v, w) = '1' then
      r := (others => not v(v'high));
      r(w - 1) := v(v'high);
    end if;
    return r;
  end function;

  -- the saturation flag of rescale(x, s, w, rnd): '1' when it saturates
  function rescale_ov(x : signed; s : integer; w : positive; rnd : boolean) return std_logic is
  begin
    return overflows(realign(x, s, w, rnd), w);
  end function;
"""
_SELECT_FUNCTION = """\
  -- the select of a clamp whose compare was registered in the stage before (lt: x < lo, gt: x > hi)
  function selectv(lt, gt : std_logic; x, lo, hi : signed) return signed is
  begin
    if lt = '1' then
      return lo;
    elsif gt = '1' then
      return hi;
    end if;
    return x;
  end function;
"""
_MUX_FUNCTION = """\
  -- a select: a when the condition's sign bit is 0 (c >= 0), else b
  function muxv(neg : std_logic; a, b : signed) return signed is
  begin
    if neg = '1' then
      return b;
    end if;
    return a;
  end function;
"""
_SIGN_FUNCTION = """\
  -- the sign of x as 2 bits: -1, 0 or +1
  function signv(x : signed) return signed is
  begin
    if x(x'left) = '1' then
      return to_signed(-1, 2);
    elsif x = 0 then
      return to_signed(0, 2);
    end if;
    return to_signed(1, 2);
  end function;
"""
_CLAMP_FUNCTION = """\
  function clampv(x, lo, hi : signed) return signed is
  begin
    if x < lo then
      return lo;
    elsif x > hi then
      return hi;
    end if;
    return x;
  end function;
"""


def _function_lines(split_clamps: bool, ops: frozenset[str] = frozenset()) -> list[str]:
    """The architecture's functions: ``rescale`` (with ``realign``, ``overflows`` and the flag ``rescale_ov``),
    ``selectv`` (only with split clamps), ``muxv`` and ``signv`` (only with select and sign nodes, ``ops``) and
    ``clampv``."""
    parts = [_RESCALE_FUNCTION, *([_SELECT_FUNCTION] if split_clamps else []),
             *([_MUX_FUNCTION] if "select" in ops else []), *([_SIGN_FUNCTION] if "sign" in ops else []),
             _CLAMP_FUNCTION]
    return [line for part in parts for line in (*part.splitlines(), "")]


def _constant_lines(p: _Pipeline) -> list[str]:
    """Constants: every const node, each clamp's bounds in its argument's format, each table's ROM."""
    qdag, sig = p.qdag, p.sig
    lines = []
    for i, node in enumerate(p.dag.nodes):
        f = qdag.formats[i]
        if node.op == "const":
            lines.append(f"  constant {sig[i]} : {p.signal_type(i)} := \"{bit_string(qdag.const_ints[i], f.width)}\";"
                         f"  -- {node.param!r} as {f}")
        elif node.op == "clamp":
            fa = qdag.formats[node.args[0]]
            for suffix, bound, value in zip(("lo", "hi"), qdag.clamp_ints[i], node.param, strict=True):
                lines.append(f"  constant {sig[i]}_{suffix} : signed({fa.width - 1} downto 0) := "
                             f"\"{bit_string(bound, fa.width)}\";  -- {value!r}")
        elif node.op in TABLE_OPS:
            table = qdag.tables[i]
            lines += [f"  type {sig[i]}_rom_t is array (0 to {len(table) - 1}) of {p.signal_type(i)};",
                      f"  constant {sig[i]}_rom : {sig[i]}_rom_t := (  -- {node.op} over the argument's range, {f}"]
            entries = [f"\"{bit_string(int(v), f.width)}\"" for v in table]
            lines += ["    " + ", ".join(entries[k:k + 4]) + ("," if k + 4 < len(entries) else "")
                      for k in range(0, len(entries), 4)]
            lines.append("  );")
    return lines


def _signal_lines(p: _Pipeline, ports_out: Mapping[str, str]) -> list[str]:
    """Signals: every node's (with its pipeline registers and a split clamp's flags), the output registers, the
    shared multipliers' operand and product registers, ``valid_r``."""
    qdag, sig = p.qdag, p.sig
    lines = []
    for i, node in enumerate(p.dag.nodes):
        if node.op == "const":
            continue
        comment = f"  -- {node_label(p.dag, i)}: {node.op}, {qdag.formats[i]}, stage {p.stages[i]}"
        lines.append(f"  signal {sig[i]} : {p.signal_type(i)};{comment if node.op != 'input' else ''}")
        if i in p.registered:
            lines.append(f"  signal {sig[i]}_r : {p.signal_type(i)};")
        if i in p.twice:
            lines.append(f"  signal {sig[i]}_rr : {p.signal_type(i)};  -- the fabric copy of the table's register")
        if i in p.compare:
            lines.append(f"  signal {sig[i]}_lt, {sig[i]}_gt, {sig[i]}_lt_r, {sig[i]}_gt_r : std_logic;"
                         "  -- split clamp")
    lines += [f"  signal {sig[i]}_ov{', ' + sig[i] + '_ov_r' if st < p.last else ''} : std_logic;  -- saturates "
              f"(stage {st})" for i, st in p.flagged.items()]
    if p.chain:
        lines.append(f"  signal ovf_pipe : std_logic_vector({p.chain[-1]} downto {p.chain[0]});  -- per stage: the "
                     "sample saturated before it")
    lines += [f"  signal out_{port} : {p.signal_type(p.dag.outputs[name])};" for name, port in ports_out.items()]
    for u, members in p.unit_muls.items():
        wa, wb = p.unit_widths[u]
        lines += [f"  signal mu{u}_a, mu{u}_a_r, mu{u}_a_rr : signed({wa - 1} downto 0);  -- shared multiplier {u}: "
                  f"{len(members)} products",
                  f"  signal mu{u}_b, mu{u}_b_r, mu{u}_b_rr : signed({wb - 1} downto 0);",
                  f"  signal mu{u}_p_r, mu{u}_p_rr : signed({wa + wb - 1} downto 0);"]
    return lines + ["  signal valid_r : std_logic;",
                    "  signal busy, accept : std_logic;  -- a sample in flight; a strobe that starts one",
                    *status_signal_lines()]


def _operand_select_lines(p: _Pipeline) -> list[str]:
    """Each shared multiplier's two operands, selected by the stage the sample is in (its products' issue
    stages)."""
    lines = []
    for u, members in p.unit_muls.items():
        for k, width in enumerate(p.unit_widths[u]):
            choices = [(p.issue[i], p.ref_at(p.dag.nodes[i].args[k], p.issue[i])) for i in members]
            expr = " else ".join([f"resize({x}, {width}) when vpipe({st}) = '1'" for st, x in choices[:-1]]
                                 + [f"resize({choices[-1][1]}, {width})"])
            lines.append(f"  mu{u}_{'ab'[k]} <= {expr};  -- operands by issue stage")
    return lines


@dataclasses.dataclass(frozen=True)
class _Realign:
    """A node's re-alignment: the VHDL ``x`` (``shift`` more fraction bits than the node) to ``width`` bits."""

    x: str
    shift: int
    width: int
    rnd: bool
    sat: bool  # False where the formats prove that the value fits (no saturation logic, no flag)

    def call(self) -> str:
        """The ``rescale`` call: the node's value."""
        return f"rescale({self.x}, {self.shift}, {self.width}, {str(self.rnd).lower()}{'' if self.sat else ', false'})"

    def flag(self) -> str:
        """The ``rescale_ov`` call: '1' when the re-alignment saturates."""
        return f"rescale_ov({self.x}, {self.shift}, {self.width}, {str(self.rnd).lower()})"


def _rescale_call(p: _Pipeline, i: int, x: str, shift: int) -> _Realign:
    """``x`` (``shift`` more fraction bits than node ``i``) re-aligned to node ``i``'s format, saturating only
    where the formats do not prove that it fits."""
    return _Realign(x, shift, p.qdag.formats[i].width, p.qdag.rounding == "nearest", bool(p.qdag.saturates[i]))


def _sum_expression(p: _Pipeline, i: int) -> _Realign:
    """add/sub: both operands aligned to the raw format's fraction bits, then re-aligned."""
    node, raw = p.dag.nodes[i], p.qdag.raw[i]
    terms = [f"shift_left(resize({p.ref(j, i)}, {raw.width}), {raw.frac - p.qdag.formats[j].frac})"
             for j in node.args]
    sign = "+" if node.op == "add" else "-"
    return _rescale_call(p, i, f"{terms[0]} {sign} {terms[1]}", raw.frac - p.qdag.formats[i].frac)


def _product_expression(p: _Pipeline, i: int) -> _Realign:
    """mul: a shift (by a power of two), a shared unit's product register, or a ``*`` of its own."""
    node, raw = p.dag.nodes[i], p.qdag.raw[i]
    shift = raw.frac - p.qdag.formats[i].frac
    if (power := power_of_two_product(p.qdag, i)) is not None:
        x, k = power
        return _rescale_call(p, i, f"shift_left(resize({p.ref(x, i)}, {raw.width}), {k})", shift)
    if i in p.units:
        return _rescale_call(p, i, f"resize(mu{p.units[i]}_p_rr, {raw.width})", shift)
    return _rescale_call(p, i, f"{p.ref(node.args[0], i)} * {p.ref(node.args[1], i)}", shift)


def _unary_expression(p: _Pipeline, i: int) -> _Realign:
    """neg, clamp (not split), relu, cast, output: the operation at the argument's fraction bits, re-aligned."""
    node, sig = p.dag.nodes[i], p.sig[i]
    j = node.args[0]
    a, fa = p.ref(j, i), p.qdag.formats[j]
    x = {"neg": f"-resize({a}, {p.qdag.raw[i].width})",
         "clamp": f"clampv({a}, {sig}_lo, {sig}_hi)",
         "relu": f"clampv({a}, to_signed(0, {fa.width}), {a})"}.get(node.op, a)
    return _rescale_call(p, i, x, fa.frac - p.qdag.formats[i].frac)


def _split_clamp_lines(p: _Pipeline, i: int) -> list[str]:
    """A clamp over two stages: the compare flags in the compare's stage, the select from their registers."""
    sig, j = p.sig[i], p.dag.nodes[i].args[0]
    x = p.ref_at(j, p.compare[i])
    select = _rescale_call(p, i, f"selectv({sig}_lt_r, {sig}_gt_r, {p.ref(j, i)}, {sig}_lo, {sig}_hi)",
                           p.qdag.formats[j].frac - p.qdag.formats[i].frac)
    return [f"  {sig}_lt <= '1' when {x} < {sig}_lo else '0';  -- compare in stage {p.compare[i]}",
            f"  {sig}_gt <= '1' when {x} > {sig}_hi else '0';",
            *_assignment_lines(p, i, select)]


def _select_expression(p: _Pipeline, i: int) -> _Realign:
    """select: a and b aligned to the raw format's fraction bits, the mux on c's sign bit, then re-aligned."""
    c, a, b = p.dag.nodes[i].args
    raw, fc = p.qdag.raw[i], p.qdag.formats[c]
    a_x, b_x = (f"shift_left(resize({p.ref(j, i)}, {raw.width}), {raw.frac - p.qdag.formats[j].frac})" for j in (a, b))
    return _rescale_call(p, i, f"muxv({p.ref(c, i)}({fc.width - 1}), {a_x}, {b_x})", raw.frac - p.qdag.formats[i].frac)


def _sign_expression(p: _Pipeline, i: int) -> _Realign:
    """sign: −1, 0 or +1 (2 bits, frac 0), re-aligned."""
    return _rescale_call(p, i, f"signv({p.ref(p.dag.nodes[i].args[0], i)})", -p.qdag.formats[i].frac)


def _table_expression(p: _Pipeline, i: int) -> str:
    """A table op: the ROM read at the argument's top bits, offset by its minimum (the sign bit inverted)."""
    j = p.dag.nodes[i].args[0]
    a, width, low = p.ref(j, i), p.qdag.formats[j].width, p.qdag.table_shift[i]
    top = width - 1
    addr = (f"(not {a}({top})) & std_logic_vector({a}({top - 1} downto {low}))" if width - low > 1
            else f"(0 => not {a}({top}))")
    return f"{p.sig[i]}_rom(to_integer(unsigned(std_logic_vector'({addr}))))"


def _assignment_lines(p: _Pipeline, i: int, expr: _Realign | str) -> list[str]:
    """Node ``i``'s concurrent assignment, and its saturation flag's when it has one (:attr:`_Pipeline.flagged`)."""
    if isinstance(expr, str):
        return [f"  {p.sig[i]} <= {expr};"]
    lines = [f"  {p.sig[i]} <= {expr.call()};"]
    if i in p.flagged:
        lines.append(f"  {p.sig[i]}_ov <= {expr.flag()};")
    return lines


def _datapath_lines(p: _Pipeline) -> list[str]:
    """The combinational datapath: one concurrent assignment per node (two more for a split clamp's flags), and
    the saturation flags."""
    lines = ["  -- combinational datapath (stage by stage)"]
    for i, node in enumerate(p.dag.nodes):
        if node.op in STABLE_OPS:
            continue
        if node.op == "clamp" and i in p.compare:
            lines += _split_clamp_lines(p, i)
            continue
        expr: _Realign | str
        if node.op in ("add", "sub"):
            expr = _sum_expression(p, i)
        elif node.op == "mul":
            expr = _product_expression(p, i)
        elif node.op in TABLE_OPS:
            expr = _table_expression(p, i)
        elif node.op == "select":
            expr = _select_expression(p, i)
        elif node.op == "sign":
            expr = _sign_expression(p, i)
        elif node.op in ("neg", "clamp", "relu", "cast", "output"):
            expr = _unary_expression(p, i)
        else:  # pragma: no cover - QuantisedDag rejects other ops
            raise AssertionError(node.op)
        lines += _assignment_lines(p, i, expr)
    return lines


def _reset_lines(p: _Pipeline, ports_out: Mapping[str, str]) -> list[str]:
    """The synchronous reset: every register to 0, a state to its init."""
    sig = p.sig
    lines = ["        vpipe <= (others => '0');", "        valid_r <= '0';", "        busy <= '0';",
             *(["        ovf_pipe <= (others => '0');"] if p.chain else []),
             *[f"        {sig[i]}_ov_r <= '0';" for i in p.flag_registers()], *status_reset_lines()]
    for i, node in enumerate(p.dag.nodes):
        if i in p.registered:
            lines.append(f"        {sig[i]}_r <= (others => '0');")
        elif node.op in ("input", "delay"):
            lines.append(f"        {sig[i]} <= (others => '0');")
        elif node.op == "state":
            f = p.qdag.formats[i]
            lines.append(f"        {sig[i]} <= \"{bit_string(p.qdag.init_ints[i], f.width)}\";  -- init {node.param!r}")
        if i in p.twice:
            lines.append(f"        {sig[i]}_rr <= (others => '0');")
        if i in p.compare:
            lines += [f"        {sig[i]}_lt_r <= '0';", f"        {sig[i]}_gt_r <= '0';"]
    lines += [f"        mu{u}_{reg} <= (others => '0');" for u in p.unit_muls
              for reg in ("a_r", "b_r", "a_rr", "b_rr", "p_r", "p_rr")]
    return lines + [f"        out_{port} <= (others => '0');" for port in ports_out.values()]


def _stage_register_lines(p: _Pipeline, ports_in: Mapping[str, str]) -> list[str]:
    """The input registers (on strobe), the stage pipeline ``vpipe``, each stage's registers (loaded as the sample
    passes it), the shared multipliers' pipelines, the tables' fabric copies and the split clamps' flags."""
    sig = p.sig
    lines = ["        if accept = '1' then  -- sample the inputs"]
    lines += [f"          {sig[p.dag.inputs[name]]} <= {port};" for name, port in ports_in.items()]
    lines += ["          busy <= '1';", "        elsif vpipe(LATENCY - 1) = '1' then", "          busy <= '0';",
              "        end if;", ("        vpipe <= vpipe(LATENCY - 2 downto 0) & accept;" if p.latency > 1
                                 else "        vpipe(0) <= accept;")]
    if p.flagged:
        lines.append("        -- the saturation flags, stage by stage with the sample")
        lines += [f"        {sig[i]}_ov_r <= {sig[i]}_ov;" for i in p.flag_registers()]
        lines += [f"        ovf_pipe({k}) <= {p.overflow_at(k)};" for k in p.chain]
    if p.registered:
        lines.append("        -- pipeline registers")
    for i in sorted(p.registered):
        lines += [f"        if vpipe({p.stages[i]}) = '1' then", f"          {sig[i]}_r <= {sig[i]};",
                  "        end if;"]
    for u in p.unit_muls:  # the shared multipliers' pipeline (one product per unit per stage, in flight)
        lines += [f"        mu{u}_a_r <= mu{u}_a;", f"        mu{u}_b_r <= mu{u}_b;",
                  f"        mu{u}_a_rr <= mu{u}_a_r;", f"        mu{u}_b_rr <= mu{u}_b_r;",
                  f"        mu{u}_p_r <= mu{u}_a_rr * mu{u}_b_rr;", f"        mu{u}_p_rr <= mu{u}_p_r;"]
    for i in sorted(p.twice):
        lines += [f"        if vpipe({p.stages[i] + 1}) = '1' then", f"          {sig[i]}_rr <= {sig[i]}_r;",
                  "        end if;"]
    for i in sorted(p.compare):
        lines += [f"        if vpipe({p.compare[i]}) = '1' then  -- the compare of a split clamp",
                  f"          {sig[i]}_lt_r <= {sig[i]}_lt;", f"          {sig[i]}_gt_r <= {sig[i]}_gt;",
                  "        end if;"]
    return lines


def _output_lines(p: _Pipeline, ports_out: Mapping[str, str]) -> list[str]:
    """``valid``, and on the sample's last edge the output registers, the delay registers (next sample's previous
    values) and the state registers (their next values)."""
    lines = ["        valid_r <= vpipe(LATENCY - 1);",
             "        if vpipe(LATENCY - 1) = '1' then  -- the sample is through: latch outputs, advance the delays"
             + (" and states" if p.dag.state_next else "")]
    lines += [f"          out_{port} <= {p.end_ref(p.dag.outputs[name])};" for name, port in ports_out.items()]
    lines += [f"          {p.sig[i]} <= {p.end_ref(node.args[0])};" for i, node in enumerate(p.dag.nodes)
              if node.op == "delay"]
    lines += [f"          {p.sig[i]} <= {p.end_ref(x)};  -- state: its next value" for i, x in p.dag.state_next.items()]
    return lines + ["        end if;", *status_update_lines("strobe = '1' and busy = '1'", "vpipe(LATENCY - 1) = '1'",
                                                           p.overflow_at(p.last))]


def _process_lines(p: _Pipeline, ports_in: Mapping[str, str], ports_out: Mapping[str, str]) -> list[str]:
    """The one clocked process: reset, input and pipeline registers, outputs and delays."""
    return ["", "  process (clk)", "  begin", "    if rising_edge(clk) then", "      if rst = '1' then",
            *_reset_lines(p, ports_out), "      else", *_stage_register_lines(p, ports_in),
            *_output_lines(p, ports_out), "      end if;", "    end if;", "  end process;", ""]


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
    entity = vhdl_name(entity or qdag.dag.name)
    n_mul, n_dsp = dsp_count(qdag)
    n_units = -(-n_mul // reuse) if reuse > 1 and n_mul else None
    ports_in, ports_out = port_names(qdag)
    p = _plan_pipeline(qdag, clock_mhz, tm or TimingModel(), n_units, ports_in)
    if n_units is not None:
        n_dsp = sum(dsp_blocks(wa, wb) for wa, wb in p.unit_widths.values())
    lines = [*_header_lines(p, entity, clock_mhz, reuse, n_units, n_mul, n_dsp, dict(parameters or {})),
             *entity_declaration(qdag, entity, ports_in, ports_out),
             f"architecture rtl of {entity} is",
             *_function_lines(split_clamps=bool(p.compare), ops=frozenset(qdag.dag.op_counts())),
             f"  constant LATENCY : positive := {p.latency};",
             "  signal vpipe : std_logic_vector(LATENCY - 1 downto 0);",
             *_constant_lines(p),
             *_signal_lines(p, ports_out),
             "begin",
             "  accept <= strobe and not busy;",
             *_operand_select_lines(p),
             *_datapath_lines(p),
             *_process_lines(p, ports_in, ports_out),
             *architecture_end(ports_out)]
    text = "\n".join(lines) + "\n"
    return VhdlDesign(entity, text, p.latency, p.stages, ports_in, ports_out, clock_mhz, n_mul, n_dsp)


__all__ = ["COUNTER_BITS", "GENERATOR", "GENERATOR_VERSION", "TimingModel", "VhdlDesign", "architecture_end",
           "bit_string", "constant_products", "dsp_blocks", "dsp_count", "entity_declaration", "generate_vhdl",
           "handshake_header_lines", "is_multiplier", "op_delay", "port_names", "power_of_two_product", "schedule",
           "status_reset_lines", "status_signal_lines", "status_update_lines", "vhdl_name"]
