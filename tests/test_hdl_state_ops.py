"""The feedback and switching ops of the Dag (state, select, sign): float semantics, golden model, VHDL in GHDL."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from armbench.hdl.dag import Dag
from armbench.hdl.fixed import FixedFormat
from armbench.hdl.golden import FloatStepper, QuantisedDag, split_delays
from armbench.hdl.ranges import assign_formats, node_ranges
from armbench.hdl.sim.runner import ghdl_available
from armbench.hdl.vhdl import generate_vhdl

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


# -- float semantics ------------------------------------------------------------------------------------------
def test_accumulator_state_by_hand():
    """s_0 = init, s_k = next_(k−1): an accumulator with init 0.5, its next built after it."""
    dag = Dag()
    x = dag.input("x")
    s = dag.state(init=0.5)
    acc = dag.add(s, x)
    assert dag.set_next(s, acc) == s and dag.state_next == {s: acc}
    dag.output("s", s)
    dag.output("acc", acc)
    out = dag.evaluate({"x": [1.0, 2.0, -4.0, 0.25]})
    np.testing.assert_array_equal(out["s"], [0.5, 1.5, 3.5, -0.5])
    np.testing.assert_array_equal(out["acc"], [1.5, 3.5, -0.5, -0.25])


def test_states_loading_nodes_built_before_and_each_other():
    """A state loading an input is a delay with an init; a chain of two states delays by two samples; a state
    loading a constant is a first-sample flag."""
    dag = Dag()
    x = dag.input("x")
    d1 = dag.state(init=7.0)
    dag.set_next(d1, x)
    d2 = dag.state(init=-1.0)
    dag.set_next(d2, d1)
    flag = dag.state(init=-1.0)
    dag.set_next(flag, dag.const(0.0))
    dag.output("d1", d1)
    dag.output("d2", d2)
    dag.output("flag", flag)
    dag.output("delay", dag.delay(x))  # the old delay, unchanged: 0 at the first sample
    out = dag.evaluate({"x": [1.0, 2.0, 3.0]})
    np.testing.assert_array_equal(out["d1"], [7.0, 1.0, 2.0])
    np.testing.assert_array_equal(out["d2"], [-1.0, 7.0, 1.0])
    np.testing.assert_array_equal(out["flag"], [-1.0, 0.0, 0.0])
    np.testing.assert_array_equal(out["delay"], [0.0, 1.0, 2.0])


def test_select_and_sign_by_hand():
    dag = Dag()
    c, a, b = dag.input("c"), dag.input("a"), dag.input("b")
    dag.output("sel", dag.select(c, a, b))
    dag.output("sgn", dag.sign(c))
    out = dag.evaluate({"c": [-2.0, -0.0, 0.0, 1e-300, 3.0], "a": 10.0, "b": [1.0, 2.0, 3.0, 4.0, 5.0]})
    np.testing.assert_array_equal(out["sel"], [1.0, 10.0, 10.0, 10.0, 10.0])  # c ≥ 0 (−0 included) → a
    np.testing.assert_array_equal(out["sgn"], [-1.0, 0.0, 0.0, 1.0, 1.0])


def _feedback_graph() -> Dag:
    """An integrator with a first-sample flag, a sign, a select and a clamp in the loop: the ops together."""
    dag = Dag("feedback")
    x, y = dag.input("x"), dag.input("y")
    flag = dag.set_label(dag.state(init=-1.0), "first")
    dag.set_next(flag, dag.const(0.0))
    acc = dag.set_label(dag.state(init=0.25), "acc")
    inc = dag.select(flag, dag.mul(x, dag.const(0.01)), dag.const(0.0))
    # the loop saturates at ±2 and leaks toward 0 by sign(acc)·2^-10 per sample
    leak = dag.mul(dag.sign(acc), dag.const(2.0**-10))
    nxt = dag.set_label(dag.clamp(dag.sub(dag.add(acc, inc), leak), -2.0, 2.0), "acc_next")
    dag.set_next(acc, nxt)
    dag.output("total", nxt)
    dag.output("z", dag.add(dag.mul(dag.sign(dag.sub(x, y)), dag.const(3.0)), dag.select(y, acc, dag.neg(x))))
    return dag


def _feedback_reference(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same law as a plain loop."""
    acc, accs, zs = 0.25, [], []
    for k in range(len(x)):
        inc = 0.0 if k == 0 else x[k] * 0.01
        prev = acc
        acc = min(max(acc + inc - np.sign(acc) * 2.0**-10, -2.0), 2.0)
        accs.append(acc)
        zs.append(np.sign(x[k] - y[k]) * 3.0 + (prev if y[k] >= 0 else -x[k]))
    return np.array(accs), np.array(zs)


def _feedback_inputs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"x": np.cumsum(rng.normal(size=n)) * 0.5, "y": rng.normal(size=n)}


def test_feedback_graph_equals_the_loop_and_the_stepper():
    dag = _feedback_graph()
    x = _feedback_inputs(400)
    out = dag.evaluate(x)
    want_acc, want_z = _feedback_reference(x["x"], x["y"])
    np.testing.assert_allclose(out["total"], want_acc, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["z"], want_z, rtol=0, atol=1e-12)
    assert np.any(np.abs(want_acc) == 2.0)  # the loop's clamp is reached
    stepper = FloatStepper(dag)
    for _ in range(2):  # reset restores the inits
        steps = [stepper.step({k: v[t] for k, v in x.items()}) for t in range(60)]
        np.testing.assert_allclose([s["total"] for s in steps], out["total"][:60], rtol=0, atol=1e-12)
        stepper.reset()
    split, state_in, state_out = split_delays(dag)
    assert set(state_in) == set(dag.state_next) and all(n.op != "state" for n in split.nodes)
    assert set(state_out.values()) <= set(split.outputs)


# -- errors ---------------------------------------------------------------------------------------------------
def test_unset_state_is_refused_at_evaluation_and_quantisation():
    dag = Dag("open")
    x = dag.input("x")
    s = dag.set_label(dag.state(), "lonely")
    dag.output("y", dag.add(x, s))
    with pytest.raises(ValueError, match="lonely have no next value.*set_next"):
        dag.evaluate({"x": [1.0]})
    with pytest.raises(ValueError, match="lonely have no next value"):
        QuantisedDag(dag, {i: FixedFormat(8, 4) for i in range(len(dag.nodes))})
    with pytest.raises(ValueError, match="lonely have no next value"):
        FloatStepper(dag)


def test_bad_set_next_names_the_cause():
    dag = Dag()
    x = dag.input("x")
    s = dag.state()
    out = dag.output("y", x)
    with pytest.raises(ValueError, match="not a state node"):
        dag.set_next(x, x)
    with pytest.raises(ValueError, match="is an output"):
        dag.set_next(s, out)
    with pytest.raises(ValueError, match="not a node id"):
        dag.set_next(s, 99)
    dag.set_next(s, x)
    with pytest.raises(ValueError, match="already has its next value"):
        dag.set_next(s, x)
    with pytest.raises(ValueError, match="init must be finite"):
        dag.state(float("nan"))


def test_state_format_must_be_its_next_values_and_hold_its_init():
    dag = Dag()
    x = dag.input("x")
    s = dag.state(init=1000.0)
    dag.set_next(s, dag.add(s, x))
    dag.output("y", s)
    formats = {i: FixedFormat(12, 4) for i in range(len(dag.nodes))}
    with pytest.raises(ValueError, match="init 1000.0 does not fit"):
        QuantisedDag(dag, formats)
    formats[s] = FixedFormat(14, 4)
    with pytest.raises(ValueError, match="must have its next value's format"):
        QuantisedDag(dag, formats)


# -- golden model ---------------------------------------------------------------------------------------------
def _quantised(dag: Dag, x: dict[str, np.ndarray], **kwargs) -> QuantisedDag:
    return QuantisedDag(dag, assign_formats(dag, node_ranges(dag, x), **kwargs))


def test_golden_follows_float_within_quantisation():
    dag = _feedback_graph()
    x = _feedback_inputs(1000, seed=1)
    qdag = _quantised(dag, x, width=18, overrides={"acc": 24})
    label = {name: i for i, name in dag.labels.items()}
    for s, nxt in dag.state_next.items():
        assert qdag.formats[s] == qdag.formats[nxt]
    assert qdag.formats[label["acc"]].width == 24
    assert qdag.formats[label["first"]] == FixedFormat(2, 0)  # a flag loading the constant 0: its 2-bit format
    assert all(qdag.formats[i] == FixedFormat(2, 0) for i, n in enumerate(dag.nodes) if n.op == "sign")
    fixed, res = qdag.evaluate(x)
    ref = dag.evaluate(x)
    # the loop's rounding errors add up: per sample at most half an LSB of x (times 0.01), of the increment's
    # product and select, of the accumulator; plus the output's
    inc = next(i for i, n in enumerate(dag.nodes) if n.op == "select" and dag.nodes[n.args[0]].op == "state")
    per_sample = 0.5 * (0.01 * qdag.input_format("x").lsb + qdag.formats[dag.nodes[inc].args[1]].lsb
                        + qdag.formats[inc].lsb + qdag.formats[label["acc"]].lsb)
    bound = qdag.output_format("total").lsb + 1000 * per_sample
    assert np.max(np.abs(fixed["total"] - ref["total"])) < bound
    z_lsb = qdag.output_format("z").lsb
    assert np.mean(np.abs(fixed["z"] - ref["z"]) <= 4 * z_lsb) > 0.99  # sign(x − y) may flip near x = y
    assert sum(res.overflows.values()) == 0
    # per sample = vectorised, the registers carried between calls (and back to their inits after reset)
    ints, _ = qdag.quantise_inputs({k: v[:40] for k, v in x.items()})
    whole = qdag.evaluate_int(ints)
    stepper = qdag.stepper()
    for t in range(40):
        out = stepper.step_int({k: int(v[t]) for k, v in ints.items()})
        assert out == {n: int(whole.values[i][t]) for n, i in dag.outputs.items()}
    halves = qdag.evaluate_int({k: v[:20] for k, v in ints.items()})
    rest = qdag.evaluate_int({k: v[20:] for k, v in ints.items()}, halves.state)
    for i in dag.outputs.values():
        assert list(rest.values[i]) == list(whole.values[i][20:])


def test_golden_integer_semantics_of_select_sign_and_saturating_state():
    """select on c's integer sign (c = 0 → a), sign of the integer, and an accumulator that saturates at its
    format (counted at its next value, the register keeping the saturated value)."""
    dag = Dag()
    c, a = dag.input("c"), dag.input("a")
    sel = dag.select(c, a, dag.neg(a))
    sgn = dag.sign(c)
    s = dag.state(init=0.0)
    nxt = dag.add(s, a)
    dag.set_next(s, nxt)
    dag.output("sel", sel)
    dag.output("sgn", sgn)
    dag.output("acc", s)
    fmt = FixedFormat(8, 2)  # [−32, 31.75]
    formats = {i: fmt for i in range(len(dag.nodes))}
    formats[sgn] = FixedFormat(2, 0)
    qdag = QuantisedDag(dag, formats)
    res = qdag.evaluate_int({"c": [-1, 0, 1, -128, 127, 0], "a": [40, 40, 40, 40, 40, 40]})  # a = 10.0
    assert list(res.values[sel]) == [-40, 40, 40, -40, 40, 40]
    assert list(res.values[sgn]) == [-1, 0, 1, -1, 1, 0]
    assert list(res.values[s]) == [0, 40, 80, 120, 127, 127]
    assert list(res.values[nxt]) == [40, 80, 120, 127, 127, 127]
    assert res.overflows[nxt] == 3 and res.state == {s: 127}


# -- VHDL in GHDL ---------------------------------------------------------------------------------------------
def _bit_exact(qdag: QuantisedDag, tmp_path, vectors: int, log=None, entity: str | None = None,
               edit=None) -> dict:
    from armbench.hdl.export import simulate_bit_exact

    design = generate_vhdl(qdag, entity or qdag.dag.name)
    text = design.text if edit is None else edit(design.text)
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / f"{design.entity}.vhd"
    path.write_text(text)
    return simulate_bit_exact(qdag, design, path, tmp_path / "sim", vectors, 0, log)


@needs_ghdl
def test_feedback_graph_in_ghdl_bit_exact(tmp_path):
    """The state/select/sign graph, bit-exact on 2000 vectors (full-range ones saturate the loop); a design whose
    state resets to a wrong init is caught."""
    dag = _feedback_graph()
    x = _feedback_inputs(1000, seed=2)
    qdag = _quantised(dag, x, overrides={"acc": 24})
    design = generate_vhdl(qdag, "feedback")
    assert "muxv(" in design.text and "signv(" in design.text and "state: its next value" in design.text
    rep = _bit_exact(qdag, tmp_path / "ok", 2000, x)
    assert rep["passed"] and rep["outputs_differing"] == 0, rep
    assert rep["golden_overflows"] > 0
    acc = {name: i for i, name in dag.labels.items()}["acc"]
    init = f"\"{format(qdag.init_ints[acc], f'0{qdag.formats[acc].width}b')}\";  -- init 0.25"
    assert init in design.text
    wrong = _bit_exact(qdag, tmp_path / "bad", 50, x,
                       edit=lambda t: t.replace(init, f"\"{'0' * qdag.formats[acc].width}\";  -- init 0"))
    assert not wrong["passed"] and wrong["outputs_differing"] > 0


FRONT_END_JOINTS = {"pid": 2, "ctc-pid": 6, "smc": 6}  # the model-based laws couple all joints
FRONT_END_VECTORS = {"pid": 2000, "ctc-pid": 1000, "smc": 1000}


@functools.cache
def _front_end(controller: str):
    """(config, golden model, logged inputs) of a front end through the export's quantisation (once per worker)."""
    from armbench.hdl.export import ExportConfig, build_controller, quantise

    cfg = ExportConfig(controller=controller, joints=FRONT_END_JOINTS[controller], model="paper", range_seconds=1.0,
                       synth=False)
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    return cfg, qdag, log


@needs_ghdl
@pytest.mark.parametrize("controller", list(FRONT_END_JOINTS))
def test_front_end_in_ghdl_bit_exact(controller, tmp_path):
    _, qdag, log = _front_end(controller)
    ops = qdag.dag.op_counts()
    assert ops["sign" if controller == "smc" else "state"] > 0
    rep = _bit_exact(qdag, tmp_path, FRONT_END_VECTORS[controller], log)
    assert rep["passed"] and rep["outputs_differing"] == 0 and rep["outputs_compared"] > 0, rep
    if controller != "smc":
        assert rep["golden_overflows"] > 0  # full-range vectors saturate the integrators: that logic is checked


@pytest.mark.parametrize("controller", list(FRONT_END_JOINTS))
def test_front_end_golden_close_to_float_on_the_log(controller):
    """On the logged closed loop the quantised design follows the float law (no overflow; integrals included)."""
    from armbench.hdl.golden import sqnr_db

    _, qdag, log = _front_end(controller)
    fixed, res = qdag.evaluate(log)
    ref = qdag.dag.evaluate(log)
    assert sum(res.overflows.values()) == 0
    for name in ref:
        assert sqnr_db(ref[name], fixed[name]) > 30.0, name
    if controller != "smc":
        from armbench.hdl.frontends.pid import INTEGRAL_WIDTH

        accumulators = [s for s in qdag.dag.state_next if qdag.dag.labels.get(s, "").startswith("int")]
        assert len(accumulators) == FRONT_END_JOINTS[controller]
        for s in accumulators:
            assert qdag.formats[s] == qdag.formats[qdag.dag.state_next[s]] and qdag.formats[s].width == INTEGRAL_WIDTH
