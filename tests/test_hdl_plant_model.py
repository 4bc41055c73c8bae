"""The plant's own model lowered to the Dag (hdl/frontends/plant_model.py): equal to the URDF model's generated
code, shallower than a plain lowering, and through the export in GHDL (bit-exact, closed loop on PyBullet)."""

from __future__ import annotations

import numpy as np
import pytest
from armbench.envs.dynamics import load_model
from armbench.hdl.dag import Dag
from armbench.hdl.frontends import plant_model, smc_full
from armbench.hdl.sim.runner import ghdl_available

ROBOTS = ("puma560", "prob")


def _inputs(dag: Dag, n: int) -> tuple[list[int], list[int], list[int]]:
    return ([dag.input(f"q{i + 1}") for i in range(n)], [dag.input(f"qd{i + 1}") for i in range(n)],
            [dag.input(f"a{i + 1}") for i in range(n)])


@pytest.mark.parametrize("robot", ROBOTS)
def test_lowered_terms_equal_the_generated_urdf_model(robot):
    """M̂, ĥ, the inverse dynamics and Ĝ of the lowered programs against the URDF model's generated code (what
    the study's plant-model controllers call), on random states over full turns; M̂'s constant entries are the
    model's."""
    model = load_model(robot, "urdf")
    n = int(model.n_dof)
    dag = Dag("terms")
    q, qd, a = _inputs(dag, n)
    m, h = plant_model.plant_terms(dag, robot, q, qd)
    tau = plant_model.plant_inverse_dynamics(dag, robot, q, qd, a)
    g = plant_model.plant_gravity(dag, robot, q)
    for (i, j), node in m.items():
        dag.output(f"M{i}_{j}", node)
    for i in range(n):
        dag.output(f"h{i}", h[i])
        dag.output(f"tau{i}", tau[i])
        dag.output(f"g{i}", g[i])
    rng = np.random.default_rng(11)
    qs, qds, acc = (rng.uniform(-np.pi, np.pi, (300, n)), rng.uniform(-3.0, 3.0, (300, n)),
                    rng.uniform(-20.0, 20.0, (300, n)))
    out = dag.evaluate({**{f"q{i + 1}": qs[:, i] for i in range(n)}, **{f"qd{i + 1}": qds[:, i] for i in range(n)},
                        **{f"a{i + 1}": acc[:, i] for i in range(n)}})
    mass = model.mass_matrix(qs)
    for i in range(n):
        for j in range(i + 1):
            if (i, j) in m:
                np.testing.assert_allclose(out[f"M{i}_{j}"], mass[:, i, j], rtol=0, atol=1e-12)
            else:
                assert np.all(mass[:, i, j] == 0.0)
    for name, want in (("h", model.bias(qs, qds)), ("tau", model.inverse_dynamics(qs, qds, acc)),
                       ("g", model.gravity(qs))):
        got = np.stack([out[f"{name}{i}"] for i in range(n)], -1)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.abs(want).max())
    for (i, j), value in plant_model.plant_mass_pattern(robot).items():
        if value is not None:
            np.testing.assert_allclose(mass[:, i, j], value, rtol=1e-12)


def _depth(dag: Dag) -> int:
    depth = [0] * len(dag.nodes)
    for i, node in enumerate(dag.nodes):
        depth[i] = 1 + max((depth[a] for a in node.args), default=-1) if node.args else 0
    return max(depth)


@pytest.mark.parametrize("robot", ROBOTS)
def test_signed_shallow_lowering_is_shallower_and_has_no_inner_negations(robot):
    """The same program lowered as the paper model's lowering would (terms in order, a negation per negative
    term) is deeper, and has negations; the plant lowering negates only where an output needs it."""
    n = int(load_model(robot).n_dof)
    dag = Dag("signed")
    q, qd, a = _inputs(dag, n)
    for i, t in enumerate(plant_model.plant_inverse_dynamics(dag, robot, q, qd, a)):
        dag.output(f"tau{i}", t)
    plain = Dag("plain")
    q2, qd2, a2 = _inputs(plain, n)
    program = plant_model.plant_program(robot, "inverse")
    env = {**{program.cos[i]: plain.cos(q2[i]) for i in range(n)}, **{program.sin[i]: plain.sin(q2[i])
                                                                     for i in range(n)},
           **dict(zip(program.qd, qd2, strict=True)), **dict(zip(program.qdd, a2, strict=True))}
    low = smc_full._Lowering(plain, env)
    for s, e in program.defs:
        low.env[s] = low(e)
    for i, e in enumerate(program.torque):
        plain.output(f"tau{i}", low(e))
    assert _depth(dag) < _depth(plain)
    negations = {i for i, node in enumerate(dag.nodes) if node.op == "neg"}
    output_args = {a for node in dag.nodes if node.op == "output" for a in node.args}
    assert negations <= output_args
    assert plain.op_counts()["neg"] > len(negations)


@pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")
def test_plant_model_ctc_exports_bit_exact_and_tracks_on_pybullet(tmp_path):
    """ctc-pd on the P-Rob's plant model through the whole export, sequential by default: bit-exact in GHDL and
    within 5 % of the float law in closed loop on the PyBullet plant."""
    from armbench.hdl.export import STATE_SAMPLES, ExportConfig, export

    cfg = ExportConfig(robot="prob", controller="ctc-pd", out=str(tmp_path), vectors=200, closed_loop_seconds=0.3,
                       range_seconds=1.0, synth=False)
    report = export(cfg, progress=lambda _msg: None)
    assert report["architecture"] == "sequential" and report["entity"].endswith("_plant")
    assert report["quantisation"]["samples"] == 1000 + STATE_SAMPLES  # the run, then the random states
    assert report["bit_exact"]["passed"] and report["bit_exact"]["outputs_differing"] == 0
    cl = report["closed_loop"]
    assert cl["passed_golden"] and cl["golden_mismatches"] == 0 and cl["within_5_percent"], cl
