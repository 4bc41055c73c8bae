"""The interface every generated controller shares beyond its data ports: the ``overflow`` flag and its counter
against the golden model's per-sample saturations, too-early strobes (ignored and counted in ``missed_count``) and
a synchronous reset in the middle of a sample, for the pipeline, sequential and carry-save architectures in GHDL
(one cocotb run per design, several checks in it), and a deliberately broken copy of each design that must fail."""

from __future__ import annotations

import numpy as np
import pytest
from armbench.hdl.carry_save import generate_carry_save_vhdl
from armbench.hdl.dag import Dag
from armbench.hdl.export import ExportConfig, build_controller, quantise
from armbench.hdl.export import test_vectors as make_vectors
from armbench.hdl.fixed import FixedFormat
from armbench.hdl.golden import QuantisedDag
from armbench.hdl.ranges import assign_formats, node_ranges
from armbench.hdl.sequential import generate_sequential_vhdl, schedule
from armbench.hdl.sim.runner import ghdl_available
from armbench.hdl.sim.tb_vectors import golden_expected, simulate_vectors, write_vectors
from armbench.hdl.vhdl import COUNTER_BITS, generate_vhdl

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


def handshake_graph() -> tuple[QuantisedDag, dict[str, np.ndarray]]:
    """A delay, an accumulating state with a non-zero init and a rate term: its formats come from a smooth run, so
    jumps over the full input range saturate the rate term and the outputs, smooth samples nothing; ``v`` is
    only clamped (the law's own limit, never an overflow)."""
    dag = Dag("hs")
    x, y = dag.input("x"), dag.input("y")
    acc = dag.set_label(dag.state(init=0.25), "acc")
    dag.set_next(acc, dag.clamp(dag.add(acc, dag.mul(x, dag.const(0.1))), -2.0, 2.0))
    rate = dag.set_label(dag.mul(dag.sub(x, dag.delay(x)), dag.const(3.0)), "rate")
    dag.output("u", dag.add(rate, acc))
    dag.output("v", dag.mul(dag.clamp(y, -0.5, 0.5), dag.const(0.75)))
    t = np.arange(2000) * 1e-3
    inputs = {"x": np.sin(2 * np.pi * t), "y": np.cos(3 * np.pi * t)}
    formats = assign_formats(dag, node_ranges(dag, inputs), width=16, input_width=18)
    return QuantisedDag(dag, formats), inputs


# -- golden model ---------------------------------------------------------------------------------------------------
def test_overflow_per_sample_is_the_saturations_of_what_the_outputs_need():
    """The flag is set exactly at the samples where a node that an output or a register needs saturated: not for a
    clamp that clips (the law) nor for a dead node, and the feedback core's sample-by-sample path agrees with
    evaluating one sample at a time from the carried state."""
    dag = Dag("flags")
    x = dag.input("x")
    f = FixedFormat(8, 4)  # [-8, 7.9375]
    big = dag.mul(x, dag.const(2.0))  # saturates for |x| ≥ 4
    dag.output("big", big)
    dag.output("clipped", dag.clamp(x, -1.0, 1.0))
    dag.mul(x, dag.const(4.0))  # dead: saturates for |x| ≥ 2, read by nothing
    acc = dag.state(init=0.0)
    dag.set_next(acc, dag.add(acc, x))  # saturates once the sum leaves the format
    dag.output("acc", acc)
    qdag = QuantisedDag(dag, {i: f for i in range(len(dag.nodes))})
    xs = np.array([3.5, 3.5, 1.5, -7.5, 0.0, 1.0, 2.5, -1.0])
    ints, _ = qdag.quantise_inputs({"x": xs})
    res = qdag.evaluate_int(ints)
    # 2: the accumulator's sum 8.5 saturates (to 7.9375); 3: 2·(−7.5). The dead node saturates at 0, 1, 3 and 6,
    # the clamp clips at 0, 1, 2, 3 and 6: neither counts
    want = np.array([False, False, True, True, False, False, False, False])
    np.testing.assert_array_equal(res.overflow_per_sample, want)
    dead = len(dag.nodes) - 4
    assert dag.nodes[dead].op == "mul" and dead not in dag.live_nodes() and res.overflows[dead] == 4
    state: dict[int, int] = {}
    for k in range(len(xs)):  # the same flags one sample at a time, from the carried registers
        one = qdag.evaluate_int({"x": ints["x"][k:k + 1]}, state)
        state = one.state
        assert bool(one.overflow_per_sample[0]) == want[k], k


def test_every_architecture_has_the_status_ports_and_documents_the_strobe():
    """The three generators declare the same status ports and describe the too-early strobe and the reset in their
    headers; the carry-save form, which cannot saturate, drives overflow with the constant '0'."""
    qdag, _ = handshake_graph()
    cfg = ExportConfig(joints=1, range_seconds=0.5, architecture="carry-save")
    dag, overrides, _ = build_controller(cfg)
    cs_qdag = quantise(dag, cfg, overrides)[0]
    designs = {"pipeline": generate_vhdl(qdag, "hs_pipe"), "sequential": generate_sequential_vhdl(qdag, "hs_seq"),
               "carry-save": generate_carry_save_vhdl(cs_qdag, "hs_cs")}
    for name, design in designs.items():
        text = design.text
        assert "    overflow : out std_logic;" in text, name
        for port in ("overflow_count", "missed_count"):
            assert f"    {port} : out unsigned({COUNTER_BITS - 1} downto 0)" in text, name
        assert f"a strobe fewer than {design.latency + 1} cycles after the last accepted one" in text, name
        assert "must be" not in text and "returns every register" in text, name
    assert "overflow_r <= '0';" in designs["carry-save"].text and "overflow_cnt + 1" not in designs["carry-save"].text
    # the pipeline flags each live node that can saturate, in its stage
    flagged = designs["pipeline"].text.count("_ov <= rescale_ov(")
    live = [i for i in qdag.dag.live_nodes() if qdag.saturates[i] and qdag.dag.nodes[i].op not in ("input", "const")]
    assert flagged == len(live) > 0


def test_strobe_and_reset_offsets_must_be_inside_the_sample(tmp_path):
    inputs, expected = {"x": np.zeros(3, dtype=np.int64)}, {"y": np.zeros(3, dtype=np.int64)}
    for bad in ({"early": {1: [5]}}, {"early": {1: [2, 2]}}, {"reset_at": {1: 5}}):
        with pytest.raises(ValueError, match=r"offsets must be distinct and in 1\.\.4"):
            write_vectors(tmp_path / "v.npz", inputs, expected, 4, **bad)


# -- GHDL -----------------------------------------------------------------------------------------------------------
def handshake_run(qdag, design, vectors, tmp_path, name: str, reset_cycle: int, text: str | None = None):
    """One cocotb run of ``design`` (or the VHDL ``text`` in its place) on ``vectors`` (16 samples): too-early
    strobes one cycle after a strobe, in the middle and at the edge where valid rises (the next strobe, one cycle
    later, is accepted), and two resets interrupting a sample: at the valid edge before sample 11, and at
    ``reset_cycle`` before sample 14, a smooth one (no saturation hides a wrong register there)."""
    latency = design.latency
    early = {2: [1, latency], 5: [latency // 2 + 1], 9: [1, 2, latency]}
    reset_at = {11: latency, 14: reset_cycle}
    path = tmp_path / f"{name}.vhd"
    path.write_text(design.text if text is None else text)
    return simulate_vectors(qdag, design, path, tmp_path / name, vectors, early=early, reset_at=reset_at)


def check_run(run) -> None:
    """Passed: outputs, flags and counters as the golden model says, valid exactly once per accepted sample."""
    assert run.sim.passed, run.sim.log[-3000:]
    assert run.outputs_differing == 0 and run.overflow_differing == 0


@pytest.fixture(scope="module")
def graph_and_vectors():
    """The handshake graph and 16 export vectors (extremes and full-range jumps saturate, the smooth stretch does
    not); the resets before samples 11 and 14 change the golden model's answer (the state and delay restart)."""
    qdag, log = handshake_graph()
    vectors = make_vectors(qdag, 16, 0, log)
    outs, flags, _ = golden_expected(qdag, vectors, (11, 14))
    assert flags.any() and not flags.all()
    plain, _, _ = golden_expected(qdag, vectors)
    assert any(not np.array_equal(outs[n], plain[n]) for n in outs)
    return qdag, vectors


@needs_ghdl
def test_ghdl_pipeline_overflow_early_strobes_and_reset(graph_and_vectors, tmp_path):
    """The pipeline: every output and the overflow flag bit for bit, the counters after every sample, too-early
    strobes ignored, resets mid-sample, with a multiplier per product and with the three products on one shared
    (free-running) multiplier; a copy that accepts every strobe fails."""
    qdag, vectors = graph_and_vectors
    shared = generate_vhdl(qdag, "hs_pipe_r2", clock_mhz=300.0, reuse=2)
    assert "shared multiplier 0: 3 products" in shared.text and "shared multiplier 1" not in shared.text
    check_run(handshake_run(qdag, shared, vectors, tmp_path, "shared", shared.latency // 2 + 1))
    design = generate_vhdl(qdag, "hs_pipe", clock_mhz=300.0)  # a fast clock: several stages
    assert design.latency >= 3
    run = handshake_run(qdag, design, vectors, tmp_path, "ok", design.latency // 2 + 1)
    check_run(run)
    broken = design.text.replace("  accept <= strobe and not busy;", "  accept <= strobe;")
    assert broken != design.text
    run = handshake_run(qdag, design, vectors, tmp_path, "every_strobe", design.latency // 2 + 1, broken)
    assert not run.sim.passed


@needs_ghdl
def test_ghdl_sequential_overflow_early_strobes_and_reset(graph_and_vectors, tmp_path):
    """The sequential datapath, reset while the microcode of the state's move is being fetched: no word of the
    interrupted program may reach the ALUs (a copy whose fetch ignores rst loads the state and fails)."""
    qdag, vectors = graph_and_vectors
    design = generate_sequential_vhdl(qdag, "hs_seq", units=1, latency_budget_us=None)
    sch = schedule(qdag, 1)
    acc = next(i for i, label in qdag.dag.labels.items() if label == "acc")
    move = next(sch.issue[k] for k, op in enumerate(sch.ops) if op.dest == ("delay", acc))  # the state's load
    # reset at the edge after the move's word reaches the ROM register: its word and the next are in the fetch
    run = handshake_run(qdag, design, vectors, tmp_path, "ok", move + 1)
    check_run(run)
    broken = (design.text.replace("when run = '1' and rst = '0' and cnt < PROGRAM", "when run = '1' and cnt < PROGRAM")
              .replace("        uc_f <= (others => '0');", "        uc_f <= uc_r;"))
    assert broken.count("uc_f <= uc_r;") == 2
    run = handshake_run(qdag, design, vectors, tmp_path, "stale_fetch", move + 1, broken)
    assert not run.sim.passed and run.outputs_differing > 0


@needs_ghdl
def test_ghdl_carry_save_early_strobes_and_reset(tmp_path):
    """The carry-save smc-cf (2 joints): outputs bit for bit, overflow 0 (nothing can saturate), too-early strobes
    ignored (its P registers undisturbed), resets mid-sample; a copy that accepts every strobe fails."""
    cfg = ExportConfig(joints=2, range_seconds=1.0, architecture="carry-save")
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    design = generate_carry_save_vhdl(qdag, "hs_cs")
    vectors = make_vectors(qdag, 16, 0, log)
    run = handshake_run(qdag, design, vectors, tmp_path, "ok", 2)
    check_run(run)
    assert not run.expected_overflow.any() and run.saturations == 0
    broken = design.text.replace("  accept <= strobe and not busy;", "  accept <= strobe;")
    assert broken != design.text
    run = handshake_run(qdag, design, vectors, tmp_path, "every_strobe", 2, broken)
    assert not run.sim.passed
