"""The sequential (time-multiplexed) datapath: scheduler invariants on random graphs, the micro-operations against
the golden model in Python, and the VHDL bit for bit in GHDL (cocotb's tb_vectors, and a native VHDL testbench for
the long programs: the cocotb testbench steps in Python every clock cycle)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from armbench.hdl.dag import Dag
from armbench.hdl.export import ExportConfig, build_controller, quantise, simulate_bit_exact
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
from armbench.hdl.sim.runner import build, ghdl_available, ghdl_backend
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


# -- random small graphs ---------------------------------------------------------------------------------------------
CONSTS = (0.0, 0.5, 2.0, -3.0, 0.75, 1.3, -0.25, 5.0)
GRAPH_OPS = ("add", "sub", "mul", "cmul", "neg", "clamp", "relu", "cast", "sin", "cos", "tanh", "delay")


@st.composite
def graphs(draw) -> QuantisedDag:
    """A random graph of every op on 2–3 inputs, every node s16.8 (tables of 2^6 words)."""
    dag = Dag("rnd")
    nodes = [dag.input(f"x{k}") for k in range(draw(st.integers(2, 3)))]
    for _ in range(draw(st.integers(1, 14))):
        op = draw(st.sampled_from(GRAPH_OPS))
        a, b = (nodes[draw(st.integers(0, len(nodes) - 1))] for _ in range(2))
        if op in ("add", "sub", "mul"):
            nodes.append(getattr(dag, op)(a, b))
        elif op == "cmul":
            nodes.append(dag.mul(a, dag.const(draw(st.sampled_from(CONSTS)))))
        elif op == "clamp":
            nodes.append(dag.clamp(a, -1.5, 0.75))
        else:
            nodes.append(getattr(dag, op)(a))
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
        if op.dest[0] == "delay":  # a delay is written after every read of its old value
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
            node = dag.nodes[v[1]]
            if v[0] == "n" and node.op == "input":
                return int(inputs[node.param][t])
            if v[0] == "n" and node.op == "const":
                return qdag.const_ints[v[1]]
            if v[0] == "n" and node.op == "delay":
                return state.get(v[1], 0)
            return vals[v]

        new_state = dict(state)
        for op in ops:
            a, b = get(op.a), get(op.b)
            pre = {"ADD": a + (b << op.l), "TAB": a + (b << op.l), "SUB": a - (b << op.l), "RSUB": (b << op.l) - a,
                   "MAX": max(a, b), "MIN": min(a, b), "MUL": a * b}[op.op]
            if op.op == "TAB":
                res = int(tables[op.table][pre >> op.s])
            else:
                half = (1 << (op.s - 1)) if qdag.rounding == "nearest" and op.s > 0 else 0
                r = (pre + half) >> op.s if op.s >= 0 else pre << -op.s
                res = min(max(r, -(1 << (op.w - 1))), (1 << (op.w - 1)) - 1)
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
    dag.nodes[1] = dataclass_replace_op(dag.nodes[1], "sign")
    with pytest.raises(ValueError, match="'sign'"):
        lower(qdag)


def dataclass_replace_op(node, op):
    import dataclasses

    return dataclasses.replace(node, op=op)


# -- GHDL ------------------------------------------------------------------------------------------------------------
def native_testbench(qdag: QuantisedDag, design, top: str = "tb_seq") -> str:
    """A VHDL testbench with tb_vectors' protocol: vectors from ``vectors.txt`` (one sample a line, input integers),
    strobe, ``valid`` checked at every edge up to exactly ``latency`` cycles later, the outputs written to
    ``result.txt`` (a line ``ERROR ...`` for a valid at the wrong cycle); the next strobe latency + 1 cycles after."""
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
              "      readline(fin, li);"]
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


def run_native(qdag: QuantisedDag, design, vectors: dict[str, np.ndarray], work: Path) -> list[list[int]]:
    """Simulate ``design`` on ``vectors`` with :func:`native_testbench`; the output integers per sample."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "dut.vhd").write_text(design.text)
    (work / "tb.vhd").write_text(native_testbench(qdag, design))
    rows = np.stack([np.asarray(vectors[n], dtype=np.int64) for n in qdag.dag.inputs], axis=1)
    (work / "vectors.txt").write_text("\n".join(" ".join(str(int(v)) for v in row) for row in rows) + "\n")
    built, log = build([work / "dut.vhd", work / "tb.vhd"], "tb_seq", work / "build")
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


def assert_native_bit_exact(qdag, design, vectors, work, got=None) -> tuple[int, list[list[int]]]:
    """Simulate (unless ``got`` is given) and compare every output with the golden model; (golden overflows,
    the simulated outputs)."""
    got = run_native(qdag, design, vectors, work) if got is None else got
    gold = qdag.evaluate_int(vectors)
    want = [[int(gold.values[i][t]) for i in qdag.dag.outputs.values()] for t in range(len(got))]
    assert len(got) == len(next(iter(vectors.values())))
    differing = sum(g != w for row_g, row_w in zip(got, want, strict=True) for g, w in zip(row_g, row_w, strict=True))
    assert differing == 0, f"{differing} outputs differ; first rows {got[:2]} vs {want[:2]}"
    return int(sum(gold.overflows.values())), got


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
    import dataclasses

    from armbench.hdl.export import architecture_of, generate, nodsp_of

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
    assert design.latency <= cfg.latency_budget_us * cfg.clock_mhz  # cycles within the budget at the clock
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
    assert report["latency_cycles"] <= cfg.latency_budget_us * cfg.clock_mhz
