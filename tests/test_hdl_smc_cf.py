"""smc-cf end to end: float graph vs the law, golden model, VHDL in GHDL (bit-exact, closed loop), bad input."""

import dataclasses
import json

import numpy as np
import pytest
from armbench.hdl.dag import Dag
from armbench.hdl.export import (
    ExportConfig,
    build_controller,
    quantise,
    reference_dag,
    simulate_bit_exact,
    simulate_closed_loop,
)
from armbench.hdl.fixed import FixedFormat
from armbench.hdl.frontends.smc_cf import build_dag, folded_gains, reference_law, signed_digits, smc_cf_gains
from armbench.hdl.golden import FloatStepper, QuantisedDag, sqnr_db
from armbench.hdl.ranges import assign_formats, node_ranges
from armbench.hdl.sim.runner import ghdl_available
from armbench.hdl.vhdl import generate_vhdl

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")


def _random_inputs(rng, t, n, scale=0.2):
    q_d, q = rng.normal(size=(t, n)) * scale, rng.normal(size=(t, n)) * scale
    inputs = {**{f"q_d{j + 1}": q_d[:, j] for j in range(n)}, **{f"q{j + 1}": q[:, j] for j in range(n)}}
    return q_d, q, inputs


def test_float_graph_equals_the_law():
    rng = np.random.default_rng(0)
    q_d, q, inputs = _random_inputs(rng, 300, 6, scale=0.01)  # small errors: the boundary layer is crossed
    out = build_dag().evaluate(inputs)
    ref = reference_law(q_d, q)
    got = np.stack([out[f"tau{j + 1}"] for j in range(6)], axis=1)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9)
    # both the linear region and saturation of sat(S/φ) occur in this draw
    s = 4.1667 * (q_d - q) + np.diff(q_d - q, axis=0, prepend=0) / 1e-3
    assert np.any(np.abs(s) < 0.05) and np.any(np.abs(s) > 0.05)


def test_float_stepper_equals_vectorised_evaluation():
    rng = np.random.default_rng(1)
    dag = build_dag(joints=2)
    _, _, inputs = _random_inputs(rng, 50, 2)
    whole = dag.evaluate(inputs)
    stepper = FloatStepper(dag)
    steps = [stepper.step({k: v[t] for k, v in inputs.items()}) for t in range(50)]
    for name in dag.outputs:
        np.testing.assert_allclose([s[name] for s in steps], whole[name], rtol=0, atol=1e-12)


def test_signed_digits_reconstruct_the_gain_within_the_greedy_bound():
    """Each greedy term is the power of two nearest to the rest, which leaves at most 1/3 of it: |error| ≤ 3^-D."""
    rng = np.random.default_rng(5)
    for value in [*rng.uniform(1.0, 1e6, 200), 833.3333333333334, 200000.0, 0.37]:
        for digits in (1, 2, 3, 4, 6):
            terms = signed_digits(value, digits)
            got = sum(s * 2.0**k for s, k in terms)
            assert len(terms) <= digits and abs(got - value) <= value * 3.0**-digits * (1 + 1e-12)
    assert signed_digits(250.0, 4) == [(1, 8), (-1, 2), (-1, 1)]  # 256 − 4 − 2: exact, stops early
    assert signed_digits(4096.0, 4) == [(1, 12)]
    with pytest.raises(ValueError, match="digits"):
        signed_digits(3.0, 0)
    with pytest.raises(ValueError, match="> 0"):
        signed_digits(-3.0, 2)


def test_fast_form_is_the_law_with_the_rounded_gains():
    """The shift-add graph equals the folded law written in numpy with the realised gains (an independent
    evaluation), and differs from the exact law by no more than the gains' rounding allows."""
    rng = np.random.default_rng(2)
    q_d, q, inputs = _random_inputs(rng, 300, 6, scale=0.01)
    out = build_dag(gain_digits=4).evaluate(inputs)
    got = np.stack([out[f"tau{j + 1}"] for j in range(6)], axis=1)
    g, c = smc_cf_gains(), folded_gains(gain_digits=4)
    e = q_d - q
    de = np.diff(e, axis=0, prepend=np.zeros((1, 6)))
    col = {k: np.array([row[k] for row in c]) for k in c[0]}
    sw = np.clip(col["ka_lam_phi"] * e + col["ka_phi_ts"] * de, -g["ka"], g["ka"])
    want = np.clip(col["kb_lam"] * e + col["kb_ts"] * de + sw, -g["limit"], g["limit"])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    worst = max(abs(v) for row in c for k, v in row.items() if k.endswith("_rel_error"))
    assert 0 < worst <= 3.0**-4
    exact = reference_law(q_d, q)
    scale = np.abs(col["kb_lam"] * e) + np.abs(col["kb_ts"] * de) + np.abs(col["ka_lam_phi"] * e) + np.abs(
        col["ka_phi_ts"] * de)
    assert np.all(np.abs(got - exact) <= worst / (1 - worst) * scale + 1e-9)


def test_fast_form_formats_are_exact_and_narrow():
    """The fast form's overrides make every node before the clamps exact, so no internal node can saturate, and
    drop fraction bits beyond the output's plus 3 guard bits (the adders stay ≤ 40 bits wide)."""
    cfg = ExportConfig(joints=2, range_seconds=0.5, architecture="pipeline")
    dag, overrides, params = build_controller(cfg)
    assert "gain_digits" in params and dag.name.endswith("_d4")
    assert any(str(v).startswith("exact:") for v in overrides.values())
    qdag, _, _ = quantise(dag, cfg, overrides)
    assert qdag.rounding == "truncate"
    assert not any(qdag.saturates.values())  # the formats prove that nothing overflows before the clamps
    assert max(f.width for f in qdag.formats.values()) <= 40
    design = generate_vhdl(qdag, "fast")
    body = design.text.split("begin", 2)[-1]  # the architecture body, after the functions
    assert design.multipliers == 0 and design.dsp_estimate == 0 and " * " not in body
    with pytest.raises(ValueError, match="exact:F"):
        quantise(dag, dataclasses.replace(cfg, overrides={"kb_s1": "exact:x"}), overrides)


def _design(entity: str, **config):
    cfg = ExportConfig(joints=6, range_seconds=3.0, closed_loop_seconds=2.0, **config)
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    return cfg, qdag, log, generate_vhdl(qdag, entity)


@pytest.fixture(scope="module")
def smc_cf_design():
    """The shift-add form (gains to 4 signed digits), truncating, in the generic pipeline."""
    return _design("smc_cf", architecture="pipeline")


@pytest.fixture(scope="module")
def smc_cf_multiplier_design():
    """The exact-gain form on multipliers, rounding half up: its narrowings can saturate."""
    return _design("smc_cf_mul", gain_digits=None)


@pytest.mark.parametrize("which", ["smc_cf_design", "smc_cf_multiplier_design"])
def test_golden_model_is_close_to_float(which, request):
    _, qdag, log, design = request.getfixturevalue(which)
    fixed, res = qdag.evaluate(log)
    ref = qdag.dag.evaluate(log)
    for name in ref:
        assert sqnr_db(ref[name], fixed[name]) > 25.0, name
    assert sum(res.overflows.values()) == 0  # the logged run needs no saturation (margin bit)
    stepper = qdag.stepper()  # per-sample golden = vectorised golden
    ints, _ = qdag.quantise_inputs({k: v[:30] for k, v in log.items()})
    whole = qdag.evaluate_int(ints)
    for t in range(30):
        out = stepper.step_int({k: int(v[t]) for k, v in ints.items()})
        assert out == {n: int(whole.values[i][t]) for n, i in qdag.dag.outputs.items()}
    floats = qdag.stepper()  # and on float samples: the same outputs, as floats of the output formats
    for t in range(30):
        out = floats.step({k: float(v[t]) for k, v in log.items()})
        assert out == {n: float(qdag.output_format(n).to_float(np.array([whole.values[i][t]]))[0])
                       for n, i in qdag.dag.outputs.items()}


def test_vhdl_is_reproducible_and_documented(smc_cf_design, smc_cf_multiplier_design):
    _, qdag, _, design = smc_cf_design
    assert generate_vhdl(qdag, "smc_cf").text == design.text
    _, qdag, _, design = smc_cf_multiplier_design
    again = generate_vhdl(qdag, "smc_cf_mul")
    assert again.text == design.text
    assert f"LATENCY = {design.latency} clock cycles" in design.text
    assert "use ieee.numeric_std.all;" in design.text and "generated by armbench.hdl.vhdl" in design.text
    with pytest.raises(ValueError, match="reuse"):
        generate_vhdl(qdag, "smc_cf_mul", reuse=0)
    shared = generate_vhdl(qdag, "smc_cf_mul", reuse=4)
    assert shared.dsp_estimate < design.dsp_estimate and shared.latency > design.latency


@needs_ghdl
@pytest.mark.parametrize("which, vectors, saturates", [("smc_cf_design", 10_000, False),
                                                       ("smc_cf_multiplier_design", 2_000, True)])
def test_ghdl_bit_exact(which, vectors, saturates, request, tmp_path):
    """Both forms bit for bit in GHDL, the overflow flag too: the shift-add form's exact formats cannot overflow
    (only the law's clamps limit); in the multiplier form the full-range vectors drive internal signals into
    saturation on some samples."""
    _, qdag, log, design = request.getfixturevalue(which)
    path = tmp_path / "smc_cf.vhd"
    path.write_text(design.text)
    res = simulate_bit_exact(qdag, design, path, tmp_path / "sim", vectors, seed=0, log=log)
    assert res["passed"], res["log_tail"]
    assert res["outputs_differing"] == 0 and res["outputs_compared"] == 6 * vectors
    assert (res["golden_overflows"] > 0) == saturates
    assert res["overflow_differing"] == 0 and (0 < res["overflow_samples"] < vectors) == saturates  # the flag


@needs_ghdl
def test_ghdl_detects_a_wrong_golden_model(smc_cf_design, tmp_path):
    """The bit-exact check can fail: a design whose golden model rounds differently must not pass."""
    _, qdag, log, design = smc_cf_design
    path = tmp_path / "smc_cf.vhd"
    path.write_text(design.text)
    other = QuantisedDag(qdag.dag, qdag.formats, rounding="nearest" if qdag.rounding == "truncate" else "truncate")
    res = simulate_bit_exact(other, design, path, tmp_path / "sim", 200, seed=0, log=log)
    assert not res["passed"] and res["outputs_differing"] > 0


@needs_ghdl
def test_ghdl_closed_loop_within_5_percent_of_float(smc_cf_design, tmp_path):
    cfg, qdag, _, design = smc_cf_design
    path = tmp_path / "smc_cf.vhd"
    path.write_text(design.text)
    res = simulate_closed_loop(qdag, design, path, tmp_path / "sim", cfg, reference_dag(cfg, qdag.dag))
    assert res["passed_golden"], res["log_tail"]
    assert res["samples"] == 2000 and res["golden_mismatches"] == 0
    assert res["within_5_percent"], (res["rms_hdl_all"], res["rms_float_all"])


@needs_ghdl
def test_generic_ops_bit_exact(tmp_path):
    """Tables (sin, cos, tanh), relu, neg, clamp, delay and wide products through GHDL, bit for bit."""
    dag = Dag("ops")
    x, y = dag.input("x"), dag.input("y")
    s = dag.sin(x)
    c = dag.cos(dag.add(x, y))
    t = dag.tanh(dag.mul(x, dag.const(1.5)))
    r = dag.relu(dag.sub(y, dag.delay(y)))
    n = dag.neg(dag.clamp(dag.mul(s, c), -0.3, 0.4))
    dag.output("a", dag.add(t, n))
    dag.output("b", dag.mul(r, dag.delay(dag.mul(x, y))))
    rng = np.random.default_rng(3)
    inputs = {"x": rng.uniform(-3, 3, 2000), "y": rng.uniform(-2, 2, 2000)}
    formats = assign_formats(dag, node_ranges(dag, inputs), width=16, input_width=20)
    qdag = QuantisedDag(dag, formats, table_bits=8)
    fixed, _ = qdag.evaluate(inputs)
    ref = dag.evaluate(inputs)
    assert all(sqnr_db(ref[k], fixed[k]) > 15 for k in ref)
    for reuse in (1, 2):  # fully parallel, and the 4 products on 2 shared multipliers
        design = generate_vhdl(qdag, "ops", clock_mhz=100.0, reuse=reuse)
        path = tmp_path / f"ops_r{reuse}.vhd"
        path.write_text(design.text)
        res = simulate_bit_exact(qdag, design, path, tmp_path / f"sim_r{reuse}", 1000, seed=1, log=inputs)
        assert res["passed"], res["log_tail"]
    assert "shared multiplier 1" in design.text


def test_bad_input_names_the_cause(tmp_path):
    dag = build_dag(joints=1)
    rng = np.random.default_rng(0)
    _, _, inputs = _random_inputs(rng, 100, 1)
    ranges = node_ranges(dag, inputs)
    with pytest.raises(ValueError, match="more than max_width"):
        assign_formats(dag, ranges, frac=40, max_width=32)
    with pytest.raises(ValueError, match="names no signal"):
        assign_formats(dag, ranges, overrides={"nope": 8})
    with pytest.raises(ValueError, match="joints"):
        build_dag(joints=7)
    with pytest.raises(ValueError, match="switching"):
        build_dag(gains={"switching": "sign"})
    with pytest.raises(ValueError, match="unknown controller"):
        build_controller(ExportConfig(controller="lqr"))
    (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": "mpc", "kind": "classical",
                                                                "gains": {}, "run": None}}))
    with pytest.raises(ValueError, match="'mpc'"):
        build_controller(ExportConfig(controller=f"best:{tmp_path}"))
    (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": "smc-cf", "kind": "classical",
                                                                "gains": {}, "run": None}}))
    # the study's smc-cf is the complete law (with τ_eq): the HDL's smc-full, with the study's gains
    assert build_controller(ExportConfig(controller=f"best:{tmp_path}"))[0].name == "smc_full_puma560"
    with pytest.raises(ValueError, match="delay"):
        QuantisedDag(dag, {**assign_formats(dag, ranges), 3: FixedFormat(9, 2)})


@needs_ghdl
def test_cli_export_relative_out(tmp_path, monkeypatch, capsys):
    """`armbench export-hdl` end to end without synthesis, into a relative directory."""
    from armbench.cli import main

    monkeypatch.chdir(tmp_path)
    rc = main(["export-hdl", "--joints", "1", "--vectors", "100", "--seconds", "0.2", "--no-synth", "--out", "hdl"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "bit-exact vs the golden model: **pass**" in out and (tmp_path / "hdl" / "report.md").exists()
    assert (tmp_path / "hdl" / "smc_cf_puma560_1j_d4.vhd").exists()
