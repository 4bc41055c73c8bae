"""The sequential (time-multiplexed) datapath: scheduler invariants on random graphs, the micro-operations against
the golden model in Python, and the VHDL bit for bit in GHDL (cocotb's tb_vectors, and a native VHDL testbench for
the long programs, with mid-run resets); the export's "auto" choice of architecture."""

from __future__ import annotations

import dataclasses
import os
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from armbench.hdl.dag import Dag
from armbench.hdl.export import (
    ExportConfig,
    architecture_of,
    build_controller,
    clock_of,
    generate,
    quantise,
    simulate_bit_exact,
)
from armbench.hdl.export import test_vectors as make_vectors
from armbench.hdl.fixed import FixedFormat
from armbench.hdl.golden import QuantisedDag
from armbench.hdl.ranges import assign_formats, node_ranges
from armbench.hdl.sequential import (
    FETCH_CYCLES,
    UNIT_LATENCY,
    choose_units,
    generate_sequential_vhdl,
    lower,
    schedule,
    sequential_latency,
    two_digits,
)
from armbench.hdl.sim.runner import CACHE_ENV, build, ghdl_available, ghdl_backend
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


# -- random small graphs ---------------------------------------------------------------------------------------------
CONSTS = (0.0, 0.5, 2.0, -3.0, 0.75, 1.3, -0.25, 5.0)
GRAPH_OPS = ("add", "sub", "mul", "cmul", "neg", "clamp", "relu", "cast", "sin", "cos", "tanh", "delay", "select",
             "sign", "state")
SELECTS = ("generic", "a_zero", "b_zero", "const_c")  # select(c, a, b)'s lowerings


@st.composite
def graphs(draw) -> QuantisedDag:
    """A random graph of every op on 2–3 inputs, every node s16.8 (tables of 2^6 words); states load random
    nodes (themselves, other states, nodes built after them)."""
    dag = Dag("rnd")
    nodes = [dag.input(f"x{k}") for k in range(draw(st.integers(2, 3)))]
    states = []
    for _ in range(draw(st.integers(1, 14))):
        op = draw(st.sampled_from(GRAPH_OPS))
        a, b, c = (nodes[draw(st.integers(0, len(nodes) - 1))] for _ in range(3))
        if op in ("add", "sub", "mul"):
            nodes.append(getattr(dag, op)(a, b))
        elif op == "cmul":
            nodes.append(dag.mul(a, dag.const(draw(st.sampled_from(CONSTS)))))
        elif op == "clamp":
            nodes.append(dag.clamp(a, -1.5, 0.75))
        elif op == "select":
            kind = draw(st.sampled_from(SELECTS))
            zero = dag.const(0.0)
            c = dag.const(draw(st.sampled_from(CONSTS))) if kind == "const_c" else c
            nodes.append(dag.select(c, zero if kind == "a_zero" else a, zero if kind == "b_zero" else b))
        elif op == "state":
            states.append(dag.state(draw(st.sampled_from((0.0, 0.5, -1.25)))))
            nodes.append(states[-1])
        else:
            nodes.append(getattr(dag, op)(a))
    for s in states:
        dag.set_next(s, nodes[draw(st.integers(0, len(nodes) - 1))])
    for k, i in enumerate(nodes[-draw(st.integers(1, 3)):]):
        dag.output(f"y{k}", i)
    return QuantisedDag(dag, {i: FixedFormat(16, 8) for i in range(len(dag.nodes))}, table_bits=6,
                        rounding=draw(st.sampled_from(("nearest", "truncate"))))


def check_schedule(qdag: QuantisedDag, units: int) -> int:
    """Assert the schedule's invariants from the micro-ops themselves; returns its latency."""
    sch = schedule(qdag, units)
    ops = sch.ops
    assert sch.units <= units and len(sch.issue) == len(ops)
    producer = {op.dest[1]: k for k, op in enumerate(ops) if op.dest[0] == "rf"}
    for k, op in enumerate(ops):
        for v in (op.a, op.b):  # a result is read no earlier than UNIT_LATENCY cycles after its issue
            if v in producer:
                assert sch.issue[k] >= sch.issue[producer[v]] + UNIT_LATENCY
        if op.dest[0] == "delay":  # a register (delay, state) is written after every read of its old value
            readers = [j for j, o in enumerate(ops) if ("n", op.dest[1]) in (o.a, o.b)]
            assert all(sch.issue[j] <= sch.issue[k] for j in readers)
    booked = [(sch.issue[k], sch.unit[k]) for k in range(len(ops))]
    assert len(set(booked)) == len(booked)  # one op per unit per cycle
    assert all(0 <= u < sch.units for _, u in booked)
    assert all(sch.unit[k] == 0 for k, op in enumerate(ops) if op.op == "TAB")  # the one table ROM
    by_slot: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for v, slot in sch.slots.items():
        assert slot[0] == sch.unit[producer[v]]  # a value lives in its producer's bank
        assert 0 <= slot[1] < sch.bank_sizes[slot[0]]
        by_slot.setdefault(slot, []).append(sch.live_interval(v))
    for intervals in by_slot.values():  # a slot is never overwritten while its value is live
        intervals.sort()
        assert all(a[1] < b[0] for a, b in zip(intervals, intervals[1:], strict=False))
    read = {v for op in ops for v in (op.a, op.b)}
    assert all(v in sch.slots for v in producer if v in read)
    assert sch.latency == max(t + UNIT_LATENCY for t in sch.issue) + 1 + FETCH_CYCLES
    return sch.latency


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(graphs())
def test_schedule_invariants_on_random_graphs(qdag):
    latencies = [check_schedule(qdag, u) for u in (1, 2, 3, 4)]
    assert all(b <= a for a, b in zip(latencies, latencies[1:], strict=False))  # monotone in units
    assert sequential_latency(qdag, 2) == latencies[1]


# -- the micro-operations in Python (what the hardware computes) against the golden model ------------------------------
def emulate(qdag: QuantisedDag, inputs: dict[str, np.ndarray]) -> dict[str, list[int]]:
    """Run the micro-op program sample by sample, written from the module docstring's formulas (independent of the
    golden model's code): output name → integers."""
    ops, tables = lower(qdag)
    dag = qdag.dag
    state: dict[int, int] = {}
    out: dict[str, list[int]] = {name: [] for name in dag.outputs}
    length = len(next(iter(inputs.values())))
    for t in range(length):
        vals: dict = {}

        def get(v, t=t, vals=vals, state=state):
            if v[0] in ("zero", "one"):
                return int(v[0] == "one")
            if v[0] == "c":
                return v[1]
            if v[0] == "x":
                return vals[v]
            node = dag.nodes[v[1]]
            if v[0] == "n" and node.op == "input":
                return int(inputs[node.param][t])
            if v[0] == "n" and node.op == "const":
                return qdag.const_ints[v[1]]
            if v[0] == "n" and node.op == "delay":
                return state.get(v[1], 0)
            if v[0] == "n" and node.op == "state":  # its init until its first move
                return state.get(v[1], qdag.init_ints[v[1]])
            return vals[v]

        new_state = dict(state)
        for op in ops:
            a, b = get(op.a), get(op.b)
            pre = {"ADD": a + (b << op.l), "TAB": a + (b << op.l), "SUB": a - (b << op.l), "RSUB": (b << op.l) - a,
                   "MAX": max(a, b), "MIN": min(a, b), "MUL": a * b, "GATE": a if b >= 0 else 0}[op.op]
            if op.op == "TAB":
                res = int(tables[op.table][pre >> op.s])
            else:
                half = (1 << (op.s - 1)) if qdag.rounding == "nearest" and op.s > 0 else 0
                r = (pre + half) >> op.s if op.s >= 0 else pre << -op.s
                res = min(max(r, -(1 << (op.w - 1))), (1 << (op.w - 1)) - 1)
                # where the formats prove that the result fits, the ALU has no saturation (and no flag) for it
                assert op.saturates or res == r, (op, r)
            if op.dest[0] == "rf":
                vals[op.dest[1]] = res
            elif op.dest[0] == "out":
                out[dag.nodes[op.dest[1]].param].append(res)
            else:
                new_state[op.dest[1]] = res
        state = new_state
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(graphs(), st.integers(0, 2**31))
def test_micro_ops_equal_the_golden_model(qdag, seed):
    vectors = make_vectors(qdag, 40, seed)
    gold = qdag.evaluate_int(vectors)
    got = emulate(qdag, vectors)
    for name, i in qdag.dag.outputs.items():
        assert got[name] == [int(v) for v in gold.values[i]], name


def test_two_digit_constants():
    assert two_digits(12) == [(1, 4), (-1, 2)] and two_digits(10) == [(1, 3), (1, 1)]
    assert two_digits(7) == [(1, 3), (-1, 0)]
    assert two_digits(-6) == [(-1, 3), (1, 1)] and two_digits(16) == [(1, 4)] and two_digits(11) is None
    for v in range(-300, 301):
        d = two_digits(v)
        if d is not None:
            assert sum(s << e for s, e in d) == v


# -- designs -----------------------------------------------------------------------------------------------------------
def ops_graph() -> tuple[QuantisedDag, dict[str, np.ndarray]]:
    """Every op: tables, relu, neg, clamp, cast, delay, general and constant products (power of two, two digits,
    more), sums with operands of different fraction bits."""
    dag = Dag("ops")
    x, y = dag.input("x"), dag.input("y")
    s = dag.sin(x)
    c = dag.cos(dag.add(x, y))
    t = dag.tanh(dag.mul(x, dag.const(1.5)))
    r = dag.relu(dag.sub(y, dag.delay(y)))
    n = dag.neg(dag.clamp(dag.mul(s, c), -0.3, 0.4))
    dag.output("a", dag.add(t, n))
    dag.output("b", dag.mul(r, dag.delay(dag.mul(x, y))))
    dag.output("c", dag.cast(dag.sub(dag.mul(x, dag.const(4.0)), dag.mul(y, dag.const(-0.75)))))
    dag.output("d", dag.sub(dag.mul(y, dag.const(1.3)), x))
    rng = np.random.default_rng(3)
    inputs = {"x": rng.uniform(-3, 3, 2000), "y": rng.uniform(-2, 2, 2000)}
    formats = assign_formats(dag, node_ranges(dag, inputs), width=16, input_width=20)
    return QuantisedDag(dag, formats, table_bits=8), inputs


CONTROLLER_CONFIGS = {"smc-cf": {}, "pd": {}, "smc-full": {"model": "paper"}}


@pytest.fixture(scope="module")
def controllers():
    """(golden model, logged inputs) of smc-cf (gains to the export's default signed digits), pd and smc-full for
    the PUMA's 6 joints, quantised as the export does (pipeline formats)."""
    out = {}
    for name, extra in CONTROLLER_CONFIGS.items():
        cfg = ExportConfig(controller=name, joints=6, range_seconds=1.0, architecture="pipeline", **extra)
        dag, overrides, _ = build_controller(cfg)
        qdag, log, _ = quantise(dag, cfg, overrides)
        out[name] = (qdag, log)
    return out


def test_controllers_micro_ops_equal_the_golden_model(controllers):
    for name, (qdag, log) in controllers.items():
        vectors = make_vectors(qdag, 60, 0, log)
        gold = qdag.evaluate_int(vectors)
        got = emulate(qdag, vectors)
        for out, i in qdag.dag.outputs.items():
            assert got[out] == [int(v) for v in gold.values[i]], (name, out)


def test_shift_add_controllers_need_no_multiplier(controllers):
    for name in ("smc-cf", "pd"):
        qdag, _ = controllers[name]
        design = generate_sequential_vhdl(qdag, name.replace("-", "_"))
        body = design.text.split("begin", 1)[1]
        assert design.multipliers == 0 and design.dsp_estimate == 0 and " * " not in body
    qdag, _ = controllers["smc-full"]
    design = generate_sequential_vhdl(qdag, "smc_full", units=2, latency_budget_us=None)  # the shortest: 2 ALUs
    assert design.multipliers == 2 and design.dsp_estimate == 2 and "on 2 ALU(s)" in design.text
    design = generate_sequential_vhdl(qdag, "smc_full", units=2)  # the cheapest within 10 µs: 1 ALU
    assert design.multipliers == 1 and design.latency <= 1000


def test_choose_units_and_latency(controllers):
    qdag, _ = controllers["smc-full"]
    one, two = sequential_latency(qdag, 1), sequential_latency(qdag, 2)
    assert two < one
    assert choose_units(qdag, 10.0, 100.0) == 1  # 10 µs = 1000 cycles at 100 MHz
    assert choose_units(qdag, (one - 1) / 100.0, 100.0) >= 2
    assert sequential_latency(qdag, choose_units(qdag, (one - 1) / 100.0, 100.0)) <= one - 1
    with pytest.raises(ValueError, match="cannot be met"):
        choose_units(qdag, 0.05, 100.0)
    with pytest.raises(ValueError, match="latency_budget_us"):
        choose_units(qdag, -1.0, 100.0)
    with pytest.raises(ValueError, match="units"):
        generate_sequential_vhdl(qdag, units=0)
    design = generate_sequential_vhdl(qdag, "smc_full", units=2, latency_budget_us=None)
    assert design.latency == two and f"LATENCY = {two} clock cycles" in design.text
    assert generate_sequential_vhdl(qdag, "smc_full", units=2, latency_budget_us=None).text == design.text
    cheap = generate_sequential_vhdl(qdag, "smc_full", units=2, latency_budget_us=10.0, clock_mhz=100.0)
    assert cheap.latency == sequential_latency(qdag, 2, latency_budget_us=10.0, clock_mhz=100.0) <= 1000


def test_unknown_op_is_refused():
    dag = Dag("bad")
    x = dag.input("x")
    dag.output("y", dag.relu(x))
    qdag = QuantisedDag(dag, {i: FixedFormat(12, 4) for i in range(len(dag.nodes))})
    dag.nodes[1] = dataclasses.replace(dag.nodes[1], op="atan")
    with pytest.raises(ValueError, match="'atan' has no mapping.*delay state.*sign select"):
        lower(qdag)


# -- GHDL ------------------------------------------------------------------------------------------------------------
def native_testbench(qdag: QuantisedDag, design, top: str = "tb_seq") -> str:
    """A VHDL testbench with tb_vectors' protocol: vectors from ``vectors.txt`` (one sample a line: a reset flag,
    then the input integers; flag 1 holds ``rst`` for two cycles before that sample, as at the start), strobe,
    ``valid`` checked at every edge up to exactly ``latency`` cycles later, the outputs written to ``result.txt``
    (a line ``ERROR ...`` for a valid at the wrong cycle); the next strobe latency + 1 cycles after."""
    dag = qdag.dag
    ins = [(design.ports_in[n], qdag.formats[i].width) for n, i in dag.inputs.items()]
    outs = [(design.ports_out[n], qdag.formats[i].width) for n, i in dag.outputs.items()]
    assert max(w for _, w in ins + outs) <= 31  # textio integers
    lines = ["library ieee;", "use ieee.std_logic_1164.all;", "use ieee.numeric_std.all;", "use std.textio.all;",
             f"entity {top} is", f"end entity {top};", f"architecture sim of {top} is",
             "  signal clk, rst, strobe, valid : std_logic := '0';", "  signal done : boolean := false;"]
    lines += [f"  signal {p} : signed({w - 1} downto 0) := (others => '0');" for p, w in ins + outs]
    lines += ["begin", "  clk <= not clk after 5 ns when not done;",
              f"  dut : entity work.{design.entity} port map (clk => clk, rst => rst, strobe => strobe, "
              + ", ".join(f"{p} => {p}" for p, _ in ins + outs) + ", valid => valid);",
              "  process",
              "    file fin : text open read_mode is \"vectors.txt\";",
              "    file fout : text open write_mode is \"result.txt\";",
              "    variable li, lo : line;", "    variable v : integer;",
              "  begin",
              "    rst <= '1';", "    wait until rising_edge(clk);", "    wait until rising_edge(clk);",
              "    rst <= '0';", "    wait until rising_edge(clk);", "    wait for 1 ns;",
              "    while not endfile(fin) loop",
              "      readline(fin, li);",
              "      read(li, v);",
              "      if v = 1 then  -- a reset before this sample",
              "        rst <= '1';", "        wait until rising_edge(clk);", "        wait until rising_edge(clk);",
              "        rst <= '0';", "        wait until rising_edge(clk);", "        wait for 1 ns;",
              "      end if;"]
    for p, w in ins:
        lines += ["      read(li, v);", f"      {p} <= to_signed(v, {w});"]
    lines += ["      strobe <= '1';", "      wait until rising_edge(clk);", "      wait for 1 ns;",
              "      strobe <= '0';",
              f"      for c in 1 to {design.latency} loop",
              "        wait until rising_edge(clk);", "        wait for 1 ns;",
              f"        if (valid = '1') /= (c = {design.latency}) then",
              "          write(lo, string'(\"ERROR valid \") & std_logic'image(valid) & string'(\" at cycle \") & "
              "integer'image(c));",
              "          writeline(fout, lo);", "        end if;", "      end loop;"]
    for p, _ in outs:
        lines += [f"      write(lo, integer'image(to_integer({p})) & ' ');"]
    lines += ["      writeline(fout, lo);", "    end loop;", "    done <= true;", "    wait;", "  end process;",
              "end architecture sim;"]
    # the first wait after a sample is the edge where valid rose; the strobe set 1 ns after it is registered at
    # the next edge: strobes latency + 1 cycles apart, as tb_vectors drives them
    return "\n".join(lines) + "\n"


def run_native(qdag: QuantisedDag, design, vectors: dict[str, np.ndarray], work: Path, resets: Sequence[int] = (),
               text: str | None = None) -> list[list[int]]:
    """Simulate ``design`` (or the VHDL ``text`` in its place) on ``vectors`` with :func:`native_testbench`, with a
    reset before each sample index in ``resets``; the output integers per sample. The build is shared by the
    session (conftest's GHDL cache) between runs of the same VHDL."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "dut.vhd").write_text(design.text if text is None else text)
    (work / "tb.vhd").write_text(native_testbench(qdag, design))
    rows = np.stack([np.asarray(vectors[n], dtype=np.int64) for n in qdag.dag.inputs], axis=1)
    flags = [int(t in set(resets)) for t in range(len(rows))]
    (work / "vectors.txt").write_text("\n".join(" ".join(str(int(v)) for v in (f, *row))
                                                for f, row in zip(flags, rows, strict=True)) + "\n")
    built, log = build([work / "dut.vhd", work / "tb.vhd"], "tb_seq", os.environ.get(CACHE_ENV) or work / "build")
    assert built is not None, log
    backend = ghdl_backend()
    cmd = [str(built / "sim")] if backend.compiles else [backend.executable, "-r", "--std=08",
                                                          f"--workdir={built}", "tb_seq"]
    proc = subprocess.run(cmd, cwd=work, text=True, capture_output=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = (work / "result.txt").read_text().splitlines()
    errors = [line for line in lines if line.startswith("ERROR")]
    assert not errors, errors[:5]
    return [[int(v) for v in line.split()] for line in lines]


def golden_with_resets(qdag: QuantisedDag, vectors: dict[str, np.ndarray], resets: Sequence[int] = ()
                       ) -> tuple[list[list[int]], int]:
    """(the golden model's output integers per sample, its saturations), every register back to its reset value
    (0, a state's init) at each sample index in ``resets``."""
    n = len(next(iter(vectors.values())))
    cuts = sorted({0, n, *(t for t in resets if 0 < t < n)})
    rows, overflows = [], 0
    for lo, hi in zip(cuts, cuts[1:], strict=False):
        gold = qdag.evaluate_int({k: np.asarray(v)[lo:hi] for k, v in vectors.items()})
        rows += [[int(gold.values[i][t]) for i in qdag.dag.outputs.values()] for t in range(hi - lo)]
        overflows += int(sum(gold.overflows.values()))
    return rows, overflows


def assert_native_bit_exact(qdag, design, vectors, work, got=None, resets: Sequence[int] = (),
                            text: str | None = None) -> tuple[int, list[list[int]]]:
    """Simulate (unless ``got`` is given) and compare every output with the golden model (reset before each sample
    in ``resets``); (golden overflows, the simulated outputs)."""
    got = run_native(qdag, design, vectors, work, resets, text) if got is None else got
    want, overflows = golden_with_resets(qdag, vectors, resets)
    assert len(got) == len(next(iter(vectors.values())))
    differing = sum(g != w for row_g, row_w in zip(got, want, strict=True) for g, w in zip(row_g, row_w, strict=True))
    assert differing == 0, f"{differing} outputs differ; first rows {got[:2]} vs {want[:2]}"
    return overflows, got


@needs_ghdl
@pytest.mark.parametrize("units", [1, 2])
def test_ghdl_every_op_bit_exact_in_tb_vectors(units, tmp_path):
    """The small graph of every op through cocotb's tb_vectors (the export's check, unchanged), and the native
    testbench on more vectors; also a wrong golden model (other rounding) must fail."""
    qdag, inputs = ops_graph()
    design = generate_sequential_vhdl(qdag, "ops_seq", units=units)
    path = tmp_path / "ops_seq.vhd"
    path.write_text(design.text)
    res = simulate_bit_exact(qdag, design, path, tmp_path / "sim", 400, seed=units, log=inputs)
    assert res["passed"], res["log_tail"]
    assert res["outputs_differing"] == 0 and res["outputs_compared"] == 4 * 400 and res["golden_overflows"] > 0
    assert res["overflow_differing"] == 0 and 0 < res["overflow_samples"] < 400  # the flag, bit for bit
    vectors = make_vectors(qdag, 1500, units + 10, inputs)
    overflows, got = assert_native_bit_exact(qdag, design, vectors, tmp_path / "native")
    assert overflows > 0
    other = QuantisedDag(qdag.dag, qdag.formats, rounding="truncate", table_bits=qdag.table_bits)
    with pytest.raises(AssertionError, match="outputs differ"):  # the comparison can fail
        assert_native_bit_exact(other, design, vectors, tmp_path / "native", got)


@needs_ghdl
@pytest.mark.parametrize("name, units, budget, n", [("smc-cf", 1, 10.0, 2000), ("pd", 1, 10.0, 2000),
                                                    ("smc-full", 1, 10.0, 300), ("smc-full", 2, None, 1000)])
def test_ghdl_controller_bit_exact(controllers, name, units, budget, n, tmp_path):
    """smc-cf (6 joints, shift-add gains), pd and smc-full (117 products, sin/cos tables) bit for bit, as built for
    the 10 µs budget at 100 MHz (the designs synthesised; smc-full's stalls for few live values: a 945-cycle
    program, fewer vectors) and smc-full's shortest schedule on 2 ALUs; full-range vectors drive the internal
    saturations."""
    qdag, log = controllers[name]
    design = generate_sequential_vhdl(qdag, name.replace("-", "_") + f"_u{units}", units=units,
                                      latency_budget_us=budget)
    assert f"on {units} ALU(s)" in design.text
    vectors = make_vectors(qdag, n, units, log)
    overflows, _ = assert_native_bit_exact(qdag, design, vectors, tmp_path)
    assert (overflows > 0) == (name == "smc-full")  # the shift-add forms' exact formats cannot overflow


@needs_ghdl
def test_ghdl_smc_cf_in_tb_vectors(controllers, tmp_path):
    """The export's cocotb testbench drives the sequential smc-cf unchanged (few vectors: it steps every cycle in
    Python)."""
    qdag, log = controllers["smc-cf"]
    design = generate_sequential_vhdl(qdag, "smc_cf_seq")
    path = tmp_path / "smc_cf_seq.vhd"
    path.write_text(design.text)
    res = simulate_bit_exact(qdag, design, path, tmp_path / "sim", 60, seed=0, log=log)
    assert res["passed"] and res["outputs_differing"] == 0, res["log_tail"]


def test_port_names_that_collide_with_the_architecture_are_refused():
    dag = Dag("clash")
    dag.output("y", dag.neg(dag.input("cnt")))
    qdag = QuantisedDag(dag, {i: FixedFormat(12, 4) for i in range(len(dag.nodes))})
    with pytest.raises(ValueError, match="collide"):
        generate_sequential_vhdl(qdag)


def test_export_options_of_the_sequential_architecture():
    from armbench.hdl.export import nodsp_of

    cfg = ExportConfig(controller="pd", architecture="sequential", synth=False)
    assert architecture_of(cfg) == "sequential"
    with pytest.raises(ValueError, match="latency_budget_us must be a finite number > 0"):
        dataclasses.replace(cfg, latency_budget_us=0.0)
    dag, overrides, _ = build_controller(cfg)
    qdag = quantise(dag, dataclasses.replace(cfg, range_seconds=0.5), overrides)[0]
    assert not nodsp_of(qdag, cfg)
    with pytest.raises(ValueError, match="reuse must be 1"):
        generate(qdag, dataclasses.replace(cfg, reuse=2))
    design = generate(qdag, cfg)
    assert cfg.clock_mhz is None and clock_of(cfg) == 80.0  # the sequential default
    assert design.latency <= cfg.latency_budget_us * clock_of(cfg)  # cycles within the budget at the clock
    with pytest.raises(ValueError):  # a budget no unit count can meet
        generate(qdag, dataclasses.replace(cfg, latency_budget_us=0.01))


@needs_ghdl
def test_export_end_to_end_in_the_sequential_architecture(tmp_path):
    """``export`` with ``architecture="sequential"``: bit-exact in GHDL and within 5 % of the float law in closed
    loop, the report naming its latency."""
    from armbench.hdl.export import export

    cfg = ExportConfig(controller="pd", architecture="sequential", synth=False, vectors=300,
                       closed_loop_seconds=0.2, range_seconds=0.5, out=str(tmp_path / "out"))
    report = export(cfg, progress=lambda _: None)
    assert report["bit_exact"]["passed"] and report["bit_exact"]["outputs_differing"] == 0
    assert report["closed_loop"]["passed_golden"] and report["closed_loop"]["golden_mismatches"] == 0
    assert report["closed_loop"]["relative_difference"] <= 0.05
    assert report["latency_cycles"] <= cfg.latency_budget_us * clock_of(cfg)
    assert report["architecture"] == "sequential" and report["clock_mhz"] == 80.0


# -- feedback and switching: state, select, sign ------------------------------------------------------------------
def feedback_graph() -> tuple[QuantisedDag, dict[str, np.ndarray]]:
    """state, select and sign together: an integrator behind a first-sample flag (a select with a zero branch) that
    leaks by sign(acc); two states loading each other (p ← q while q ← p + y/8: p's move takes a copy of q); a
    delay of a state, and a state loading that delay; selects with both branches live, with a zero first branch and
    with a constant condition."""
    dag = Dag("fb")
    x, y = dag.input("x"), dag.input("y")
    first = dag.set_label(dag.state(init=-1.0), "first")
    dag.set_next(first, dag.const(0.0))
    acc = dag.set_label(dag.state(init=0.25), "acc")
    inc = dag.select(first, dag.mul(x, dag.const(0.01)), dag.const(0.0))
    leak = dag.mul(dag.sign(acc), dag.const(2.0**-10))
    dag.set_next(acc, dag.clamp(dag.sub(dag.add(acc, inc), leak), -2.0, 2.0))
    p, q = dag.set_label(dag.state(init=0.5), "p"), dag.set_label(dag.state(init=-0.75), "q")
    dag.set_next(p, q)
    dag.set_next(q, dag.add(p, dag.mul(y, dag.const(0.125))))
    dp = dag.delay(p)
    r = dag.set_label(dag.state(init=1.0), "r")
    dag.set_next(r, dp)
    dag.output("total", acc)
    dag.output("z", dag.add(dag.mul(dag.sign(dag.sub(x, y)), dag.const(3.0)), dag.select(y, acc, dag.neg(x))))
    dag.output("w", dag.add(dag.select(x, dag.const(0.0), q), dag.select(dag.const(-1.0), p, r)))
    dag.output("old_p", dp)
    rng = np.random.default_rng(5)
    inputs = {"x": np.cumsum(rng.normal(size=1000)) * 0.5, "y": rng.normal(size=1000)}
    formats = assign_formats(dag, node_ranges(dag, inputs), width=18, overrides={"acc": 24})
    return QuantisedDag(dag, formats), inputs


def test_feedback_graph_lowering():
    """sign is two compare-selects, a select with a zero branch one GATE (two with the zero first), a select of two
    live branches SUB, GATE, ADD, one with a constant condition a re-alignment; a state loading a register moves a
    copy; every register is written after its last reader, and the micro-ops equal the golden model."""
    qdag, inputs = feedback_graph()
    dag = qdag.dag
    ops, _ = lower(qdag)
    by_node: dict[int, list[str]] = {}
    for op in ops:
        if op.dest[0] != "delay":
            by_node.setdefault(op.node, []).append(op.op)
    for i, node in enumerate(dag.nodes):
        if node.op == "sign":
            assert by_node[i] == ["MIN", "MAX"]
        elif node.op == "select":
            c, a, b = node.args
            zero = {j for j in (a, b) if dag.nodes[j].op == "const" and qdag.const_ints[j] == 0}
            want = (["ADD"] if dag.nodes[c].op == "const" else ["GATE"] if b in zero else ["GATE", "SUB"]
                    if a in zero else ["SUB", "GATE", "ADD"])
            assert by_node[i] == want, (i, by_node[i])
    labels = {name: i for i, name in dag.labels.items()}
    copies = {op.node for op in ops if op.a[0] == "n" and op.dest[0] == "rf" and op.dest[1][0] == "x"
              and op.dest[1][2] == "next"}
    assert copies == {labels["p"], labels["r"]}  # p loads q, r loads a delay; q loads an add
    for units in (1, 2):
        check_schedule(qdag, units)
    vectors = make_vectors(qdag, 200, 0, inputs)
    gold = qdag.evaluate_int(vectors)
    got = emulate(qdag, vectors)
    for name, i in dag.outputs.items():
        assert got[name] == [int(v) for v in gold.values[i]], name


@needs_ghdl
@pytest.mark.parametrize("units", [1, 2])
def test_ghdl_feedback_graph_bit_exact_with_resets(units, tmp_path):
    """The feedback graph bit for bit on 600 vectors with two mid-run resets (every state back to its init: the
    golden model with and without them differ), and a design whose integrator resets to 0 instead of its init
    0.25 fails."""
    qdag, inputs = feedback_graph()
    design = generate_sequential_vhdl(qdag, f"fb_u{units}", units=units, latency_budget_us=None)
    assert f"on {units} ALU(s)" in design.text
    vectors = make_vectors(qdag, 600, units, inputs)
    resets = (200, 451)
    assert golden_with_resets(qdag, vectors, resets)[0] != golden_with_resets(qdag, vectors)[0]
    overflows, _ = assert_native_bit_exact(qdag, design, vectors, tmp_path / "ok", resets=resets)
    assert overflows > 0
    if units == 1:
        acc = {name: i for i, name in qdag.dag.labels.items()}["acc"]
        literal = f"signed'(\"{format(qdag.init_ints[acc], f'0{qdag.formats[acc].width}b')}\")"
        assert design.text.count(literal) == 1
        wrong = design.text.replace(literal, "(others => '0')")
        with pytest.raises(AssertionError, match="outputs differ"):
            assert_native_bit_exact(qdag, design, vectors, tmp_path / "bad", resets=resets, text=wrong)


FEEDBACK_VECTORS = {"pid": 400, "ctc-pid": 200, "smc": 300}  # GHDL vectors; ctc-pid runs 836 cycles per sample


@pytest.fixture(scope="module")
def feedback_controllers():
    """(config, golden model, logged inputs) of pid, ctc-pid and smc (sign switching) for the PUMA's 6 joints,
    quantised as the export does, architecture auto."""
    out = {}
    for name in FEEDBACK_VECTORS:
        cfg = ExportConfig(controller=name, joints=6, model="paper", range_seconds=1.0, synth=False)
        dag, overrides, _ = build_controller(cfg)
        qdag, log, _ = quantise(dag, cfg, overrides)
        out[name] = (cfg, qdag, log)
    return out


def test_feedback_controllers_micro_ops_equal_the_golden_model(feedback_controllers):
    for name, (_, qdag, log) in feedback_controllers.items():
        vectors = make_vectors(qdag, 40, 0, log)
        gold = qdag.evaluate_int(vectors)
        got = emulate(qdag, vectors)
        for out, i in qdag.dag.outputs.items():
            assert got[out] == [int(v) for v in gold.values[i]], (name, out)


@needs_ghdl
@pytest.mark.parametrize("name", list(FEEDBACK_VECTORS))
def test_ghdl_feedback_controller_bit_exact(feedback_controllers, name, tmp_path):
    """pid and ctc-pid (integrators behind the first-sample flag) and smc (K·sign(S)) as the export builds them
    (auto: sequential, the fewest ALUs within 10 µs at 80 MHz), bit for bit over samples in sequence with two
    mid-run resets; the vectors saturate the integrators and drive every sign both ways."""
    cfg, qdag, log = feedback_controllers[name]
    design = generate(qdag, cfg)
    assert "generated by armbench.hdl.sequential" in design.text and design.latency <= 1000
    n = FEEDBACK_VECTORS[name]
    vectors = make_vectors(qdag, n, 1, log)
    resets = (n // 3, n - n // 4)
    gold = qdag.evaluate_int(vectors)
    ops = qdag.dag.op_counts()
    if name == "smc":
        assert ops["sign"] == 6 and ops["state"] == 0
        for i, node in enumerate(qdag.dag.nodes):
            if node.op == "sign":
                assert {-1, 1} <= {int(v) for v in gold.values[i]}, i
    else:
        assert ops["state"] == 7 and ops["select"] == 6  # six integrators and the flag
        assert golden_with_resets(qdag, vectors, resets)[0] != golden_with_resets(qdag, vectors)[0]
    overflows, _ = assert_native_bit_exact(qdag, design, vectors, tmp_path, resets=resets)
    assert overflows > 0


def test_auto_is_sequential_within_the_budget_else_pipeline(feedback_controllers):
    """auto: the sequential datapath (at its 80 MHz default) whenever some number of ALUs meets the budget at the
    clock, else the pipeline (at 150 MHz); carry-save only when asked for."""
    cfg, qdag, _ = feedback_controllers["pid"]
    assert cfg.architecture == "auto" and cfg.clock_mhz is None
    one, shortest = sequential_latency(qdag, 1), sequential_latency(qdag, 4)
    assert shortest < one <= 1000
    assert architecture_of(cfg, qdag) == "sequential" and clock_of(cfg, qdag=qdag) == 80.0
    tight = dataclasses.replace(cfg, latency_budget_us=(one - 1) / 100.0)  # needs more than one ALU
    assert architecture_of(tight, qdag) == "sequential" and choose_units(qdag, tight.latency_budget_us) >= 2
    assert "on 1 ALU(s)" not in generate(qdag, tight).text
    tiny = dataclasses.replace(cfg, latency_budget_us=0.2)  # 20 cycles: no schedule is that short
    assert architecture_of(tiny, qdag) == "pipeline" and clock_of(tiny, qdag=qdag) == 150.0
    assert "generated by armbench.hdl.vhdl" in generate(qdag, tiny).text
    # the budget is judged at the clock: 0.5 µs is 40 cycles at 80 MHz (fewer than any schedule) but 100 at
    # 200 MHz (two ALUs)
    half = dataclasses.replace(cfg, latency_budget_us=0.5)
    assert architecture_of(half, qdag) == "pipeline"
    assert architecture_of(dataclasses.replace(half, clock_mhz=200.0), qdag) == "sequential"
    assert architecture_of(dataclasses.replace(cfg, reuse=2), qdag) == "pipeline"  # a reuse factor: the pipeline
    with pytest.raises(ValueError, match="clock_mhz must be None .* or a finite number > 0"):
        dataclasses.replace(cfg, clock_mhz=0.0)


@needs_ghdl
def test_export_auto_pid_end_to_end(tmp_path):
    """``export`` with the defaults (auto) builds pid sequentially: bit-exact through cocotb's tb_vectors, and in
    closed loop equal to the golden model at every period (the integrators and the flag from reset on)."""
    from armbench.hdl.export import export

    cfg = ExportConfig(controller="pid", model="paper", synth=False, vectors=200, closed_loop_seconds=0.2,
                       range_seconds=0.5, out=str(tmp_path / "out"))
    report = export(cfg, progress=lambda _: None)
    assert report["architecture"] == "sequential" and report["clock_mhz"] == 80.0
    assert report["bit_exact"]["passed"] and report["bit_exact"]["outputs_differing"] == 0
    cl = report["closed_loop"]
    assert cl["passed_golden"] and cl["golden_mismatches"] == 0 and cl["samples"] == 200, cl
    assert cl["relative_difference"] <= 0.05


@pytest.mark.parametrize("fmax, verdicts", [(86.2, ("missed", "met")), (124.3, ("met", "met")),
                                            (10.0, ("missed", "missed"))])
def test_the_report_judges_the_clock_and_the_budget_at_fmax(fmax, verdicts):
    from armbench.hdl.report import markdown_report

    signals = [{"name": n, "op": op, "width": 18, "format": "s18.10", "range": (-1.0, 1.0), "overflows": 0}
               for n, op in (("x", "input"), ("y", "output"))]
    report = {"config": {"controller": "pid", "robot": "puma560", "joints": 6, "latency_budget_us": 10.0,
                         "scenario": "nominal", "rounding": "nearest"},
              "quantisation": {"signals": signals, "samples": 10, "overflows_total": 0, "outputs": {}},
              "entity": "pid", "vhdl": "pid.vhd", "latency_cycles": 263, "multipliers": 1,
              "synthesis": {"target_mhz": 100.0, "fmax_mhz": fmax, "luts": 10, "flip_flops": 5, "mult18": 1}}
    line = next(x for x in markdown_report(report).splitlines() if x.startswith("- target clock"))
    assert f"target clock: **{verdicts[0]}** (Fmax {fmax:.1f} MHz)" in line
    assert f"latency at Fmax {263 / fmax:.2f} µs, latency budget 10 µs: **{verdicts[1]}**" in line
