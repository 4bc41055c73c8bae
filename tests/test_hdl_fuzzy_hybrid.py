"""The "fuzzy-hybrid" front end: the membership tables, the float Dag against the Python controller in closed loop
(adaptive weights and the q̈ estimate at work), the export's formats and ``best:`` mapping, and the fixed-point
design in GHDL (bit-exact, closed loop)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from armbench.baselines import make_controller
from armbench.baselines.fuzzy_hybrid import memberships
from armbench.hdl.dag import TABLE_BOUNDS, TABLE_FUNCTIONS, Dag
from armbench.hdl.frontends import fuzzy_hybrid, smc_full
from armbench.hdl.sim.runner import ghdl_available
from replay_helpers import replay

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


def test_membership_tables_are_the_controllers_sets():
    """Each table op is one normalised Gaussian set: the three sum to 1, N and P mirror each other, each peaks at
    its own centre, and the values stay inside the bounds the ranges assume."""
    u = np.linspace(-2.0, 2.0, 401)
    mu = np.stack([TABLE_FUNCTIONS[name](u) for name in fuzzy_hybrid.TABLES], -1)
    np.testing.assert_allclose(mu.sum(-1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(mu, memberships(u))
    np.testing.assert_allclose(mu[:, 0], mu[::-1, 2], rtol=0, atol=1e-15)
    assert [int(np.argmax(mu[:, k])) for k in range(3)] == [0, 200, 400]
    for k, name in enumerate(fuzzy_hybrid.TABLES):
        lo, hi = TABLE_BOUNDS[name]
        assert lo <= mu[:, k].min() and mu[:, k].max() <= hi
    dag = Dag("t")
    with pytest.raises(ValueError, match="unknown table function 'exp'"):
        dag.table("exp", dag.input("x"))


# -- the float Dag against the Python controller in closed loop ---------------------------------------------------
@functools.cache
def _closed_loop(robot: str, scenario: str, seconds: float, gains: tuple = (), model_name: str = "paper"
                 ) -> tuple[dict, np.ndarray, np.ndarray]:
    """(input log, the Python controller's torques clipped at the limits (T, 6), its final weights) of
    "fuzzy-hybrid" (replay_helpers)."""
    log, want, ctrl = replay("fuzzy-hybrid", robot, scenario, seconds, gains, model_name)
    return log, want, ctrl.theta.copy()


def _evaluate(dag: Dag, log: dict) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    out = dag.evaluate({k: log[k] for k in dag.inputs}, all_nodes=True)
    return np.stack([out[str(dag.outputs[f"tau{i + 1}"])] for i in range(6)], -1), out


@pytest.mark.parametrize("robot, model_name", [("puma560", "paper"), ("puma560", "plant"), ("prob", "plant")])
def test_dag_replays_the_controller_in_closed_loop(robot, model_name):
    """Under the constant disturbance the weights adapt (the compensation reaches N·m); the graph's torque is the
    controller's to 1e-9 and its weight registers hold the controller's weights at the end."""
    log, want, theta = _closed_loop(robot, "constant", 0.4, model_name=model_name)
    assert np.abs(theta).max() > 0.5
    dag = fuzzy_hybrid.build_dag(robot, model=model_name)
    assert dag.op_counts()["state"] == 1 + 6 + 6 * 27  # first, the q̈ estimates, the weights
    got, out = _evaluate(dag, log)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    labels = {name: i for i, name in dag.labels.items()}
    for k in range(3):
        for a, la in enumerate("NZP"):
            for b, lb in enumerate("NZP"):
                for j in range(6):
                    final = out[str(labels[f"thn{j + 1}_{k + 1}{la}{lb}"])][-1]
                    assert final == pytest.approx(theta[k, j, a, b], rel=1e-9, abs=1e-12)


def test_dag_replays_the_controller_with_sat_switching_and_leakage():
    gains = (("switching", "sat"), ("phi", 0.02), ("sigma", 2.0), ("acc_filter", 30.0), ("qd_scale", 0.5))
    log, want, _ = _closed_loop("puma560", "constant", 0.3, gains)
    dag = fuzzy_hybrid.build_dag("puma560", dict(gains))
    assert dag.op_counts()["sign"] == 0 and dag.name.endswith("_sat")
    got, _ = _evaluate(dag, log)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    other, _ = _evaluate(fuzzy_hybrid.build_dag("puma560", dict(gains[:2])), log)
    assert np.abs(other - want).max() > 1e-4  # the leakage, filter and scale reach the graph


@pytest.mark.parametrize("kwargs, match", [
    (dict(joints=3), "joints=3"),
    (dict(model="urdf"), "unknown controller model"),
    (dict(ts=0.0), "ts must be"),
    (dict(robot="kuka"), "unknown robot"),
    (dict(gains={"coriolis": "reference"}), "coriolis='reference'"),
    (dict(gains={"lam": -1.0}), "lam"),
])
def test_bad_input_names_the_cause(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fuzzy_hybrid.build_dag(**kwargs)


def test_export_registers_fuzzy_hybrid(tmp_path):
    """export-hdl's name, build_controller (weights in wide registers, every membership argument in one format,
    the compensation's formats from θ_max) and best:STUDY_DIR with the study's gains."""
    import json

    from armbench.hdl.export import (
        CONTROLLERS,
        DEFAULT_WIDTH,
        ExportConfig,
        build_controller,
        width_of,
    )

    assert "fuzzy-hybrid" in CONTROLLERS
    dag, overrides, params = build_controller(ExportConfig(controller="fuzzy-hybrid", model="paper"))
    assert width_of(ExportConfig(), dag) == fuzzy_hybrid.SIGNAL_WIDTH > DEFAULT_WIDTH  # its default width
    assert width_of(ExportConfig(width=18), dag) == 18
    other, _, _ = build_controller(ExportConfig(controller="ctc-pd", model="paper"))
    assert width_of(ExportConfig(), other) == DEFAULT_WIDTH
    assert params["controller"].startswith("fuzzy-hybrid") and dag.name == "fuzzy_hybrid_puma560"
    bound = make_controller("fuzzy-hybrid", smc_full.nominal_model("puma560", "paper")).theta_max
    arguments = {overrides[name] for name in dag.labels.values() if name.startswith(("uq", "ux"))}
    assert len(arguments) == 1 and arguments.pop().max_value >= fuzzy_hybrid.INPUT_BOUND
    for j in range(6):
        weight = overrides[f"th{j + 1}_2ZP"]
        assert weight.width == fuzzy_hybrid.WEIGHT_WIDTH and weight == overrides[f"thn{j + 1}_2ZP"]
        assert weight.max_value >= bound[j] and overrides[f"f{j + 1}"].max_value >= 3 * bound[j]
    (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": "fuzzy-hybrid", "kind": "classical",
                                                                "model": "paper", "gains": {"kd": 33.0},
                                                                "run": None}}))
    best, _, _ = build_controller(ExportConfig(controller=f"best:{tmp_path}"))
    assert best.name == dag.name and 33.0 in {n.param for n in best.nodes if n.op == "const"}


# -- fixed point: golden model and GHDL ---------------------------------------------------------------------------
@functools.cache
def _quantised():
    """(config, golden model, logged inputs) through the export's quantisation (once per worker)."""
    from armbench.hdl.export import ExportConfig, build_controller, quantise

    cfg = ExportConfig(controller="fuzzy-hybrid", model="paper", architecture="sequential", scenario="constant",
                       range_seconds=0.5, closed_loop_seconds=0.1, vectors=200, synth=False)
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    return cfg, qdag, log


def test_golden_close_to_float_on_the_log():
    """On the logged closed loop the quantised design follows the float law without a saturation (the error where
    the quantised S has the float S's sign; W·sign(S) jumps by 2W where they differ, at S ≈ 0, on a few samples),
    and the sequential datapath holds three membership tables in all."""
    from armbench.hdl.golden import sqnr_db
    from armbench.hdl.sequential import lower

    _, qdag, log = _quantised()
    dag = qdag.dag
    fixed, res = qdag.evaluate(log)
    ref = dag.evaluate(log, all_nodes=True)
    assert sum(res.overflows.values()) == 0
    labels = {name: i for i, name in dag.labels.items()}
    for j in range(1, 7):
        s = labels[f"s{j}"]
        same = np.sign(ref[str(s)]) == np.sign(qdag.formats[s].to_float(res.values[s]))
        assert same.mean() > 0.99
        want = ref[str(dag.outputs[f"tau{j}"])]
        assert sqnr_db(want[same], fixed[f"tau{j}"][same]) > 55.0, j
    _, tables = lower(qdag)
    trig = {tuple(int(v) for v in qdag.tables[i]) for i, node in enumerate(dag.nodes) if node.op in ("sin", "cos")}
    assert dag.op_counts()["fuzzy_n"] == 24 and len(tables) == 3 + len(trig)  # N, Z, P; the model's own


def test_golden_stepper_equals_the_vectorised_golden_model():
    """The golden model two ways: one compiled sample per call (GoldenStepper, the whole graph as straight-line
    Python) and the vectorised evaluation (numpy over the samples, the feedback core compiled), on the logged run
    and on full-range vectors that saturate: the same output integers and the same registers afterwards."""
    from armbench.hdl.export import test_vectors

    _, qdag, log = _quantised()
    ints, _ = qdag.quantise_inputs({k: v[:40] for k, v in log.items()})
    full = test_vectors(qdag, 40, 3)
    for vectors in (ints, full):
        whole = qdag.evaluate_int(vectors)
        stepper = qdag.stepper()
        for t in range(40):
            out = stepper.step_int({k: int(v[t]) for k, v in vectors.items()})
            assert out == {name: int(whole.values[i][t]) for name, i in qdag.dag.outputs.items()}, t
        assert stepper.state == whole.state
    assert sum(qdag.evaluate_int(full).overflows.values()) > 0


@needs_ghdl
def test_ghdl_bit_exact_and_closed_loop(tmp_path):
    """One GHDL build of the sequential design: bit-exact against the golden model on 200 vectors, then 0.1 s of
    closed loop within 5 % of the float law, the HDL equal to the golden model every period."""
    from armbench.hdl.export import generate, simulate_bit_exact, simulate_closed_loop

    cfg, qdag, log = _quantised()
    design = generate(qdag, cfg)
    path = tmp_path / f"{design.entity}.vhd"
    path.write_text(design.text)
    rep = simulate_bit_exact(qdag, design, path, tmp_path / "sim", cfg.vectors, cfg.seed, log)
    assert rep["passed"] and rep["outputs_differing"] == 0 and rep["outputs_compared"] == 200 * 6, rep
    cl = simulate_closed_loop(qdag, design, path, tmp_path / "sim", cfg)
    assert cl["passed_golden"] and cl["golden_mismatches"] == 0 and cl["within_5_percent"], cl
