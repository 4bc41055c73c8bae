"""The "dob-ismc" front end: the reciprocals and the LDLᵀ solve, the float Dag against the Python controller in
closed loop, and the fixed-point design in GHDL (bit-exact, closed loop)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from armbench.envs.dynamics import load_model
from armbench.hdl.dag import Dag
from armbench.hdl.frontends import dob_ismc, smc_full
from armbench.hdl.sim.runner import ghdl_available
from replay_helpers import replay

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")
ROBOTS = ("puma560", "prob")
MODELS = ("paper", "plant")


def _labelled(dag: Dag) -> dict[str, int]:
    return {name: i for i, name in dag.labels.items()}


# -- the reciprocal ---------------------------------------------------------------------------------------------
def test_newton_iterations_meet_the_bound_and_are_the_fewest():
    """On [1, 4] (ρ = 0.6) the bound ρ^(2^K) holds on the whole range, is reached at d_lo, and K − 1 steps
    would not meet the tolerance; outside the range the clamps keep r inside [1/d_hi, 1/d_lo]."""
    k, bound = dob_ismc.newton_iterations(1.0, 4.0, 2.0**-18)
    assert k == 5 and bound == pytest.approx(0.6**32) and bound <= 2.0**-18 < 0.6**16
    assert dob_ismc.newton_iterations(2.0, 2.0) == (0, 0.0)
    for iterations in (k, k - 1):
        rec = dob_ismc.Reciprocal(1, False, 1.0, 4.0, 0.4, iterations, 0.6 ** (2**iterations))
        dag = Dag("rcp")
        dag.output("r", dob_ismc.reciprocal(dag, dag.input("d"), rec, "rcp"))
        d = np.linspace(1.0, 4.0, 1001)
        err = np.abs(1.0 - d * dag.evaluate({"d": d})["r"])
        assert np.all(err <= rec.bound + 1e-15)
        assert err[0] == pytest.approx(rec.bound, rel=1e-6)  # attained at d_lo (at d_hi the clamp is exact)
        if iterations < k:
            assert err.max() > 2.0**-18  # one step fewer misses the tolerance
        wild = dag.evaluate({"d": np.array([-5.0, 0.0, 1e-9, 0.5, 10.0, 1e9])})["r"]
        assert np.all((wild >= 0.25) & (wild <= 1.0))  # the clamps: a finite range whatever the pivot


@pytest.mark.parametrize("model_name", MODELS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_pivot_bounds_hold_on_independent_poses(robot, model_name):
    """Every pivot of M̂(q) lies in its documented range on fresh poses, beyond one turn too (M̂ is 2π-periodic);
    a constant pivot is M̂'s constant diagonal entry."""
    model = smc_full.nominal_model(robot, model_name)
    lo, hi = dob_ismc.pivot_bounds(robot, model=model_name)
    q = np.random.default_rng(12345).uniform(-2 * math.pi, 2 * math.pi, (10_000, 6))
    chol = np.linalg.cholesky(model.mass_matrix(q))
    d = np.einsum("bii->bi", chol) ** 2
    assert np.all(d >= lo) and np.all(d <= hi), (d.min(0) - lo, hi - d.max(0))
    assert np.all(hi - lo <= 1.2 * (d.max(0) - d.min(0)) + 3 * dob_ismc.PIVOT_FLOOR * hi)  # and not loose
    for rec in dob_ismc.reciprocal_plan(robot, model=model_name):
        j = rec.pivot - 1
        if rec.constant:
            np.testing.assert_allclose(d[:, j], rec.d_lo, rtol=1e-12)
        else:
            assert rec.bound <= dob_ismc.RECIPROCAL_TOLERANCE and rec.iterations >= 0


@pytest.mark.parametrize("model_name", MODELS)
def test_ldl_solve_equals_numpy(model_name):
    """M̂(q) v = b through the graph's LDLᵀ (model lowering, fill pattern, reciprocals, substitutions) against
    np.linalg.solve on the model's own M̂ (the seed model's or the URDF model's generated code), on random poses;
    the default reciprocals' residuals stay within their bounds."""
    model = smc_full.nominal_model("puma560", model_name)
    rng = np.random.default_rng(3)
    n_poses = 300
    q = rng.uniform(-math.pi, math.pi, (n_poses, 6))
    b = rng.normal(scale=20.0, size=(n_poses, 6))
    want = np.linalg.solve(model.mass_matrix(q), b[..., None])[..., 0]
    for tolerance, rtol in ((1e-15, 1e-12), (dob_ismc.RECIPROCAL_TOLERANCE, 1e-4)):
        dag = Dag("solve")
        qn = [dag.input(f"q{i + 1}") for i in range(6)]
        qdn = [dag.input(f"qd{i + 1}") for i in range(6)]
        bn = [dag.input(f"b{i + 1}") for i in range(6)]
        m_nodes, _ = dob_ismc.model_terms(dag, "puma560", "products", qn, qdn, model_name)
        plan = dob_ismc.reciprocal_plan("puma560", tolerance=tolerance, model=model_name)
        lower, r = dob_ismc.ldl_factor(dag, m_nodes, 6, dob_ismc.factor_pattern("puma560", model=model_name), plan)
        for i, v in enumerate(dob_ismc.ldl_solve(dag, lower, r, bn)):
            dag.output(f"v{i + 1}", v)
        feed = {**{f"q{i + 1}": q[:, i] for i in range(6)}, **{f"qd{i + 1}": 0.0 for i in range(6)},
                **{f"b{i + 1}": b[:, i] for i in range(6)}}
        out = dag.evaluate(feed, all_nodes=True)
        got = np.stack([out[str(dag.outputs[f"v{i + 1}"])] for i in range(6)], -1)
        np.testing.assert_allclose(got, want, rtol=0, atol=rtol * np.abs(want).max())
        labels = _labelled(dag)
        for rec in plan:
            if f"rcp{rec.pivot}" in labels:  # a Newton iterate (not a constant)
                piv, rcp = (out[str(labels[f"{name}{rec.pivot}"])] for name in ("piv", "rcp"))
                assert np.all(np.abs(1.0 - piv * rcp) <= rec.bound * (1 + 1e-9) + 1e-15)
    if model_name == "paper":
        assert dag.op_counts()["mul"] < 6**3  # structural zeros skipped


# -- the float Dag against the Python controller in closed loop ---------------------------------------------------
@functools.cache
def _closed_loop(robot: str, scenario: str, seconds: float, gains: tuple = (), model_name: str = "paper"
                 ) -> tuple[dict, np.ndarray]:
    """(input log, the Python controller's torques clipped at the limits (T, 6)) of "dob-ismc" (replay_helpers)."""
    log, want, _ = replay("dob-ismc", robot, scenario, seconds, gains, model_name)
    return log, want


def _torques(dag: Dag, log: dict) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    out = dag.evaluate({k: log[k] for k in dag.inputs}, all_nodes=True)
    return np.stack([out[str(dag.outputs[f"tau{i + 1}"])] for i in range(6)], -1), out


@pytest.mark.parametrize("model_name", MODELS)
@pytest.mark.parametrize("robot, seconds", [("puma560", 0.5), ("prob", 0.3)])
def test_dag_replays_the_controller_in_closed_loop(robot, seconds, model_name):
    """Under the time-varying disturbance (the observer at work), the controller on the seed paper's model or on
    the plant's URDF model: with reciprocals to float precision the graph is the controller to 1e-9; with the
    default (fixed-point) reciprocals it stays within their bound, which the logged pivots meet."""
    log, want = _closed_loop(robot, "time-varying", seconds, model_name=model_name)
    scale = np.abs(want).max()
    assert (np.abs(want) < 0.999 * load_model(robot).limits.torque).mean() > 0.5
    exact = dob_ismc.build_dag(robot, tolerance=1e-15, model=model_name)
    plan = dob_ismc.reciprocal_plan(robot, model=model_name)
    # first; σ, ξ, τ̄ + d̂ and b per joint; sample k−1's L and varying reciprocals
    assert exact.op_counts()["state"] == (1 + 4 * 6 + len(dob_ismc.factor_pattern(robot, model=model_name))
                                          + sum(not rec.constant for rec in plan))
    got, _ = _torques(exact, log)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)
    dag = dob_ismc.build_dag(robot, model=model_name)
    got, out = _torques(dag, log)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * scale)
    labels = _labelled(dag)
    for rec in plan:
        piv = out[str(labels[f"piv{rec.pivot}"])]
        assert np.all((piv >= rec.d_lo) & (piv <= rec.d_hi))
        if f"rcp{rec.pivot}" in labels:
            assert np.max(np.abs(1.0 - piv * out[str(labels[f"rcp{rec.pivot}"])])) <= rec.bound + 1e-15
    # the observer matters on this run: its estimate is near the 3 N·m disturbance on every joint
    dhat = np.stack([out[str(labels[f"dhat{i + 1}"])] for i in range(6)], -1)
    assert np.all(dhat[-1] > 2.0)
    ablated, _ = _torques(dob_ismc.build_dag(robot, {"observer": False}, model=model_name), log)
    assert np.abs(ablated - want).max() > 1.0


def test_dag_replays_the_controller_with_sat_switching():
    gains = (("switching", "sat"), ("phi", 0.02), ("omega_o", 30.0), ("zeta", 4.0))
    log, want = _closed_loop("puma560", "constant", 0.3, gains)
    dag = dob_ismc.build_dag("puma560", dict(gains), tolerance=1e-15)
    assert dag.op_counts()["sign"] == 0 and dag.name.endswith("_sat")
    got, _ = _torques(dag, log)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    other, _ = _torques(dob_ismc.build_dag("puma560", tolerance=1e-15), log)
    assert np.abs(other - want).max() > 1e-3  # the gains reach the graph


@pytest.mark.parametrize("kwargs, match", [
    (dict(joints=3), "joints=3"),
    (dict(model="urdf"), "unknown controller model"),
    (dict(ts=0.0), "ts must be"),
    (dict(tolerance=1.5), "tolerance must be"),
    (dict(robot="kuka"), "unknown robot"),
    (dict(gains={"lam": 1.0}), "lam"),
    (dict(gains={"switching": "tanh"}), "tanh"),
])
def test_bad_input_names_the_cause(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dob_ismc.build_dag(**kwargs)


def test_newton_iterations_refuse_bad_ranges():
    with pytest.raises(ValueError, match="pivot range"):
        dob_ismc.newton_iterations(0.0, 1.0)
    with pytest.raises(ValueError, match="pivot range"):
        dob_ismc.newton_iterations(2.0, 1.0)
    with pytest.raises(ValueError, match="tolerance"):
        dob_ismc.newton_iterations(1.0, 2.0, 0.0)


def test_export_registers_dob_ismc(tmp_path):
    """export-hdl's name, build_controller (formats that hold the observer's bounds) and best:STUDY_DIR."""
    import json

    from armbench.hdl.export import CONTROLLERS, ExportConfig, build_controller
    from armbench.hdl.fixed import FixedFormat

    assert "dob-ismc" in CONTROLLERS
    dag, overrides, params = build_controller(ExportConfig(controller="dob-ismc", model="paper"))
    assert params["controller"] == "dob-ismc" and len(params["reciprocals"]) == 6
    assert dag.outputs.keys() == {f"tau{i + 1}" for i in range(6)}
    assert {overrides[f"sig{i + 1}"] for i in range(6)} == {dob_ismc.OBSERVER_WIDTH}
    bounds = dob_ismc.observer_bounds("puma560")
    for i in range(6):
        f = overrides[f"dhat{i + 1}"]
        assert isinstance(f, FixedFormat) and f.width == 18 and f.max_value >= bounds["dhat"][i]
        assert bounds["dhat"][i] >= (1 - 1e-12) * load_model("puma560").limits.torque[i]  # |d̂| up to the limit
        assert overrides[f"xi{i + 1}"].width == dob_ismc.OBSERVER_WIDTH
    plant, _, plant_params = build_controller(ExportConfig(controller="dob-ismc"))  # the default model: plant
    assert plant.name == dag.name + "_plant" and plant_params["model"].startswith("plant")
    (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": "dob-ismc", "kind": "classical",
                                                                "model": "paper", "gains": {"mu": 7.0},
                                                                "run": None}}))
    best, _, _ = build_controller(ExportConfig(controller=f"best:{tmp_path}"))
    assert best.name == dag.name and 7.0 in {n.param for n in best.nodes if n.op == "const"}


# -- fixed point: golden model and GHDL ---------------------------------------------------------------------------
@functools.cache
def _quantised():
    """(config, golden model, logged inputs) through the export's quantisation (once per worker)."""
    from armbench.hdl.export import ExportConfig, build_controller, quantise

    cfg = ExportConfig(controller="dob-ismc", model="paper", architecture="pipeline", range_seconds=0.5,
                       closed_loop_seconds=0.2, vectors=300, synth=False)
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    return cfg, qdag, log


def test_golden_close_to_float_on_the_log():
    """On the logged closed loop the quantised design follows the float law, without a saturation."""
    from armbench.hdl.golden import sqnr_db

    _, qdag, log = _quantised()
    fixed, res = qdag.evaluate(log)
    ref = qdag.dag.evaluate(log)
    assert sum(res.overflows.values()) == 0
    for name in ref:
        assert sqnr_db(ref[name], fixed[name]) > 55.0, name
    labels = _labelled(qdag.dag)
    assert qdag.formats[labels["xi1"]].width == qdag.formats[labels["sig1"]].width == dob_ismc.OBSERVER_WIDTH


@pytest.fixture(scope="module")
def ghdl_design(tmp_path_factory):
    """(config, golden model, logged inputs, design, VHDL path, directory) of the quantised pipeline design."""
    from armbench.hdl.export import generate

    cfg, qdag, log = _quantised()
    out = tmp_path_factory.mktemp("dob_ismc")
    design = generate(qdag, cfg)
    path = out / f"{design.entity}.vhd"
    path.write_text(design.text)
    return cfg, qdag, log, design, path, out


@needs_ghdl
def test_ghdl_bit_exact_and_closed_loop(ghdl_design):
    """One GHDL build: bit-exact against the golden model on 300 vectors (full-range ones saturate), then 0.2 s of
    closed loop on the analytic PUMA within 5 % of the float law, the HDL equal to the golden model every period."""
    from armbench.hdl.export import simulate_bit_exact, simulate_closed_loop

    cfg, qdag, log, design, path, out = ghdl_design
    assert design.text.count("state: its next value") >= 4 * 6
    rep = simulate_bit_exact(qdag, design, path, out / "sim", cfg.vectors, cfg.seed, log)
    assert rep["passed"] and rep["outputs_differing"] == 0 and rep["outputs_compared"] == 300 * 6, rep
    assert rep["golden_overflows"] > 0  # full-range vectors saturate: that logic is compared too
    cl = simulate_closed_loop(qdag, design, path, out / "sim", cfg)
    assert cl["passed_golden"] and cl["golden_mismatches"] == 0 and cl["within_5_percent"], cl
