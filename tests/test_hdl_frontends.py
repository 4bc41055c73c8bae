"""The model and joint front ends (smc-full, ctc-pd, pd; with state registers pid, ctc-pid, smc): their float Dags
equal the Python controllers and the nominal model."""

from __future__ import annotations

import numpy as np
import pytest
from armbench.baselines import make_controller
from armbench.envs.dynamics import load_model
from armbench.hdl.frontends import smc_full
from armbench.hdl.sim.runner import ghdl_available

N_STATES = 1000


def _joint(x: dict, name: str, k: int) -> np.ndarray:
    return np.array([x[f"{name}{i + 1}"][k] for i in range(6)])


def _controller_torques(name: str, x: dict, model_name: str = "paper", robot: str = "puma560", **gains) -> np.ndarray:
    model = smc_full.nominal_model(robot, model_name)
    ctrl = make_controller(name, model, **gains)
    lim = model.limits.torque
    out = []
    for k in range(len(x["q1"])):
        ctrl.reset()
        ref = (_joint(x, "q_d", k), _joint(x, "qd_d", k), _joint(x, "qdd_d", k))
        out.append(np.clip(ctrl.compute(0.0, _joint(x, "q", k), _joint(x, "qd", k), ref), -lim, lim))
    return np.array(out)


def _dag_torques(dag, x: dict) -> np.ndarray:
    out = dag.evaluate(x)
    return np.stack([out[f"tau{i + 1}"] for i in range(6)], -1)


@pytest.mark.parametrize("trig", smc_full.TRIG_FORMS)
def test_smc_full_dag_equals_the_controller(trig):
    x = smc_full.reference_inputs("puma560", N_STATES, seed=1)
    ref = _controller_torques("smc-cf", x)
    got = _dag_torques(smc_full.build_dag("puma560", trig=trig), x)
    inside = np.abs(ref) < 0.999 * load_model("puma560").limits.torque
    assert inside.mean() > 0.5  # mostly not at the torque limits: the law itself is compared
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)


def test_smc_full_dag_equals_the_controller_at_large_errors():
    x = smc_full.reference_inputs("puma560", 300, seed=5, error=3.0, speed_error=8.0, acceleration=50.0)
    ref = _controller_torques("smc-cf", x)
    assert (np.abs(ref) >= load_model("puma560").limits.torque).mean() > 0.5  # the output clamp is exercised
    np.testing.assert_allclose(_dag_torques(smc_full.build_dag("puma560"), x), ref, rtol=0, atol=1e-9)


def test_smc_full_gain_overrides_reach_the_graph():
    x = smc_full.reference_inputs("puma560", 200, seed=2)
    gains = dict(lam=3.0, ka=[5.0, 6.0, 7.0, 1.0, 1.0, 1.0], kb=20.0, phi=0.1)
    got = _dag_torques(smc_full.build_dag("puma560", gains=gains), x)
    np.testing.assert_allclose(got, _controller_torques("smc-cf", x, **gains), rtol=0, atol=1e-9)
    assert np.abs(got - _controller_torques("smc-cf", x)).max() > 1e-3  # the gains matter


def test_ctc_dag_equals_the_controller():
    x = smc_full.reference_inputs("puma560", N_STATES, seed=3)
    got = _dag_torques(smc_full.build_ctc_dag("puma560"), x)
    np.testing.assert_allclose(got, _controller_torques("ctc-pd", x), rtol=0, atol=1e-9)


@pytest.mark.parametrize("robot", ["puma560", "prob"])
@pytest.mark.parametrize("controller, build", [
    ("ctc-pd", smc_full.build_ctc_dag),
    ("smc-cf", smc_full.build_dag),  # the study's smc-cf is the HDL's smc-full
])
def test_plant_model_dags_equal_the_controller_on_the_urdf_model(robot, controller, build):
    """On the plant's own model (the URDF model of the PyBullet plant, its generated code in the controller) the
    graph is the controller, on random states; and it is not the paper model's graph."""
    x = smc_full.reference_inputs(robot, N_STATES, seed=7)
    want = _controller_torques(controller, x, "plant", robot)
    dag = build(robot, model="plant")
    assert dag.name.endswith("_plant")
    inside = np.abs(want) < 0.999 * load_model(robot).limits.torque
    assert inside.mean() > 0.5
    np.testing.assert_allclose(_dag_torques(dag, x), want, rtol=0, atol=1e-9 * np.abs(want).max())
    paper = _dag_torques(build(robot, model="paper"), x)
    assert np.abs(paper[inside] - want[inside]).max() > 1e-3


def test_dynamics_dag_equals_the_model():
    model = load_model("puma560")
    rng = np.random.default_rng(4)
    lim = model.limits
    q = rng.uniform(lim.position_low, lim.position_high, (N_STATES, 6))
    qd = rng.uniform(-lim.velocity, lim.velocity, (N_STATES, 6))
    out = smc_full.dynamics_dag("puma560").evaluate(
        {**{f"q{i + 1}": q[:, i] for i in range(6)}, **{f"qd{i + 1}": qd[:, i] for i in range(6)}})
    M = np.stack([np.stack([out[f"M{i + 1}{j + 1}"] for j in range(6)], -1) for i in range(6)], -2)
    np.testing.assert_allclose(M, model.mass_matrix(q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.stack([out[f"G{i + 1}"] for i in range(6)], -1), model.gravity(q), atol=1e-9)
    cqd = np.einsum("bij,bj->bi", model.coriolis(q, qd), qd)
    np.testing.assert_allclose(np.stack([out[f"Cqd{i + 1}"] for i in range(6)], -1), cqd, rtol=0, atol=1e-9)


def test_op_summary_counts_every_multiply_once():
    dag = smc_full.build_dag("puma560")
    s = smc_full.op_summary(dag)
    assert s["mul"] == dag.op_counts()["mul"]
    # every q̇_j q̇_k product and every sin/cos appears once (shared by all rows)
    keys = [n.args for n in dag.nodes if n.op in ("sin", "cos", "mul")]
    ops = [n.op for n in dag.nodes if n.op in ("sin", "cos", "mul")]
    assert len(set(zip(ops, keys, strict=True))) == len(keys)
    assert s["sin"] == 5 and s["cos"] == 5  # sin, cos of q2, q3, q2+q3, q4, q5


@pytest.mark.parametrize("kwargs, match", [
    (dict(surface="pdd"), "unknown surface 'pdd'"),
    (dict(switching="tanh"), "unknown switching 'tanh'"),
    (dict(joints=3), "joints=3"),
    (dict(trig="horner"), "trig form"),
    (dict(robot="kuka"), "unknown robot"),
    (dict(gains={"kz": 1.0}), "kz"),
])
def test_bad_input_names_the_cause(kwargs, match):
    with pytest.raises(ValueError, match=match):
        smc_full.build_dag(**kwargs)


@pytest.mark.parametrize("controller", ["smc-full", "ctc-pd"])
def test_model_based_front_ends_take_the_model_named(controller, tmp_path):
    """The controller's model is explicit: "plant" (ExportConfig's default, as everywhere) builds the URDF model's
    design, "paper" the closed form's, anything else is refused; a study's best.json that names the model is
    honoured."""
    import json

    from armbench.hdl.export import ExportConfig, build_controller

    plant, _, params = build_controller(ExportConfig(controller=controller))
    assert params["model"].startswith("plant") and plant.name.endswith("_plant")
    paper, _, params = build_controller(ExportConfig(controller=controller, model="paper"))
    assert params["model"].startswith("paper") and plant.name == paper.name + "_plant"
    with pytest.raises(ValueError, match="unknown controller model"):
        build_controller(ExportConfig(controller=controller, model="urdf"))
    name = "smc-cf" if controller == "smc-full" else controller
    for model, want in (("plant", plant.name), ("paper", paper.name)):
        (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": name, "kind": "baseline",
                                                                    "model": model, "gains": {}, "run": None}}))
        assert build_controller(ExportConfig(controller=f"best:{tmp_path}", model="paper"))[0].name == want


@pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")
def test_smc_full_in_ghdl_bit_exact_and_closed_loop(tmp_path):
    """smc-full through the whole export at reuse 2 (shared multipliers, sin/cos tables read two stages later):
    bit-exact on 500 vectors, and 0.5 s of closed loop within 5 % of the float law."""
    from armbench.hdl.export import ExportConfig, export

    cfg = ExportConfig(controller="smc-full", model="paper", architecture="pipeline", reuse=2, clock_mhz=100.0,
                       vectors=500, closed_loop_seconds=0.5, synth=False, out=str(tmp_path))
    report = export(cfg, progress=lambda msg: None)
    assert report["bit_exact"]["passed"] and report["bit_exact"]["outputs_differing"] == 0, report["bit_exact"]
    assert report["bit_exact"]["golden_overflows"] > 0
    cl = report["closed_loop"]
    assert cl["passed_golden"] and cl["golden_mismatches"] == 0 and cl["within_5_percent"], cl
    assert "_rr <=" in (tmp_path / f"{report['entity']}.vhd").read_text()  # the tables' fabric copies


def test_pd_dag_equals_the_controller():
    """The pd front end (both forms) against the Python PD controller on random states of the P-Rob."""
    from armbench.hdl.frontends import pd

    rng = np.random.default_rng(4)
    model = load_model("prob")
    ctrl = make_controller("pd", model)
    lim = model.limits.torque
    x = {f"{name}{i + 1}": rng.normal(scale=0.3, size=200) for name in ("q_d", "qd_d", "q", "qd") for i in range(6)}
    want = []
    for k in range(200):
        ref = (_joint(x, "q_d", k), _joint(x, "qd_d", k), np.zeros(6))
        want.append(np.clip(ctrl.compute(0.0, _joint(x, "q", k), _joint(x, "qd", k), ref), -lim, lim))
    want = np.array(want)
    np.testing.assert_allclose(_dag_torques(pd.build_dag("prob"), x), want, rtol=1e-12, atol=1e-9)
    # gains to 4 signed digits: within 3^-4 relative of each term (the greedy rounding bound)
    fast = _dag_torques(pd.build_dag("prob", gain_digits=4), x)
    g = pd.pd_gains("prob")
    e = np.stack([x[f"q_d{i + 1}"] - x[f"q{i + 1}"] for i in range(6)], -1)
    e_dot = np.stack([x[f"qd_d{i + 1}"] - x[f"qd{i + 1}"] for i in range(6)], -1)
    scale = g["kp"] * np.abs(e) + g["kv"] * np.abs(e_dot)
    assert np.all(np.abs(fast - want) <= 3.0**-4 * scale + 1e-9)
    with pytest.raises(ValueError, match="gravity_compensation"):
        pd.build_dag("prob", gains={"gravity_compensation": True})
    with pytest.raises(ValueError, match="export it as controller .pid."):
        pd.build_dag("prob", gains={"ki": 1.0})


@pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")
def test_best_pd_of_a_study_exports_with_its_gains(tmp_path):
    """best:STUDY_DIR with a pd winner on the P-Rob: the study's gains reach the graph, bit-exact in GHDL, and the
    closed loop on the analytic P-Rob within 5 % of the float PD law with the exact gains."""
    import json

    from armbench.hdl.export import ExportConfig, build_controller, export

    kp, kv = [100.0, 200.0, 90.0, 10.0, 20.0, 5.0], [10.0, 20.0, 9.0, 1.0, 2.0, 0.5]
    (tmp_path / "best.json").write_text(json.dumps({"prob": {"controller": "pd", "kind": "baseline", "run": None,
                                                             "gains": {"kp": kp, "kv": kv}}}))
    cfg = ExportConfig(robot="prob", controller=f"best:{tmp_path}", architecture="pipeline", vectors=300,
                       closed_loop_seconds=0.3, synth=False, out=str(tmp_path / "hdl"))
    dag, _, params = build_controller(cfg)
    assert dag.name == "pd_prob_6j_d4" and params["kp"] == kp and params["kv"] == kv
    report = export(cfg, progress=lambda msg: None)
    assert report["bit_exact"]["passed"] and report["bit_exact"]["outputs_differing"] == 0, report["bit_exact"]
    cl = report["closed_loop"]
    assert cl["passed_golden"] and cl["within_5_percent"] and "exact gains" in cl["reference"], cl


@pytest.mark.parametrize("field, value", [
    ("output_width", 0), ("width", 1), ("clock_mhz", float("nan")), ("clock_mhz", 0.0), ("joints", 7),
    ("joints", 0), ("reuse", 0), ("closed_loop_seconds", float("inf")), ("gain_digits", 0), ("rounding", "up"),
    ("seed", -1), ("model", "urdf"), ("robot", "ur5"), ("architecture", "systolic"), ("margin_bits", -1),
    ("plant", "mujoco"), ("state_samples", -1), ("state_samples", 1.5),
])
def test_export_config_refuses_values_out_of_range(field, value):
    """Library callers get the same checks as the command line: no width of 0 silently becoming 18."""
    from armbench.hdl.export import ExportConfig

    with pytest.raises(ValueError, match=field if field not in ("model", "robot") else "unknown"):
        ExportConfig(**{field: value})


# -- the front ends with state registers: compared with the Python controllers on a logged closed loop ----------
def _closed_loop(name: str, robot: str, joints: int, seconds: float = 0.5, model_name: str = "paper", **gains):
    """(input log, the Python controller's torques clipped at the limits (T, joints)) of ``name`` on
    ``model_name`` controlling ``robot`` (joints beyond ``joints`` locked) in the nominal scenario, on the analytic
    plant of that model; the controller is replayed on the log from a reset, called at t = k·1 ms like the loop
    did."""
    from armbench.hdl.sim.plant import JOINT_SIGNALS, run_loop

    model = smc_full.nominal_model(robot, model_name)
    n, lim = int(model.n_dof), model.limits.torque
    ctrl = make_controller(name, model, **gains)

    def vec(x: dict, signal: str) -> np.ndarray:
        v = np.zeros(n)
        v[:joints] = [x[f"{signal}{i + 1}"] for i in range(joints)]
        return v

    def torque(k: int, x: dict) -> np.ndarray:
        ref = (vec(x, "q_d"), vec(x, "qd_d"), vec(x, "qdd_d"))
        return np.clip(ctrl.compute(k * 1e-3, vec(x, "q"), vec(x, "qd"), ref), -lim, lim)[:joints]

    calls = []

    def step(x: dict) -> dict:
        tau = torque(len(calls), x)
        calls.append(None)
        return {f"tau{i + 1}": tau[i] for i in range(joints)}

    ctrl.reset()
    names = [f"{s}{i + 1}" for s in JOINT_SIGNALS for i in range(joints)]
    _, log = run_loop(step, names, robot=robot, seconds=seconds, joints=joints,
                      model_source="seed" if model_name == "paper" else "urdf")
    log = {k: np.asarray(v) for k, v in log.items()}
    ctrl.reset()
    want = np.array([torque(k, {name: v[k] for name, v in log.items()}) for k in range(len(log["q1"]))])
    return log, want


def _law_torques(dag, log: dict, joints: int) -> np.ndarray:
    out = dag.evaluate({k: log[k] for k in dag.inputs})
    return np.stack([out[f"tau{i + 1}"] for i in range(joints)], -1)


@pytest.mark.parametrize("robot, joints, gains, model_name", [
    ("puma560", 3, {}, "paper"),
    ("puma560", 6, {"gravity_compensation": True}, "paper"),  # Ĝ(q) of the paper model (all joints)
    ("prob", 6, {"gravity_compensation": True}, "plant"),  # Ĝ(q) of the URDF model
])
def test_pid_dag_equals_the_controller_on_a_closed_loop(robot, joints, gains, model_name):
    from armbench.hdl.frontends import pid

    log, want = _closed_loop("pid", robot, joints, model_name=model_name, **gains)
    dag = pid.build_dag(robot, gains, joints=joints, model=model_name)
    assert dag.op_counts()["state"] == joints + 1  # an integral per joint and the first-sample flag
    got = _law_torques(dag, log, joints)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    assert (np.abs(want) < 0.999 * load_model(robot).limits.torque[:joints]).mean() > 0.5
    without = _law_torques(pid.build_dag(robot, {**gains, "ki": 0.0}, joints=joints, model=model_name), log, joints)
    assert np.abs(without - want).max() > 1e-3  # the integral term matters on this run


def test_pid_front_end_refuses_bad_input():
    from armbench.hdl.frontends import pid

    with pytest.raises(ValueError, match="joints=3"):  # gravity couples all joints
        pid.build_dag("puma560", {"gravity_compensation": True}, joints=3)
    with pytest.raises(ValueError, match="unknown controller model"):
        pid.build_dag("puma560", {"gravity_compensation": True}, model="urdf")
    with pytest.raises(ValueError, match="gravity_compensation must be True or False"):
        pid.build_dag("puma560", {"gravity_compensation": "yes"})
    with pytest.raises(ValueError, match="ts must be"):
        pid.build_dag("puma560", ts=0.0)
    with pytest.raises(ValueError, match="unknown keys.*lam"):
        pid.build_dag("puma560", {"lam": 1.0})


@pytest.mark.parametrize("model_name", ["paper", "plant"])
def test_ctc_pid_dag_equals_the_controller_on_a_closed_loop(model_name):
    from armbench.hdl.frontends import ctc_pid

    log, want = _closed_loop("ctc-pid", "puma560", 6, model_name=model_name)
    got = _law_torques(ctc_pid.build_dag("puma560", model=model_name), log, 6)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    pd_law = _law_torques(smc_full.build_ctc_dag("puma560", gains={"kp": 70.0, "kv": 15.0}, model=model_name), log, 6)
    assert np.abs(pd_law - want).max() > 1e-4  # the integral term matters on this run


@pytest.mark.parametrize("controller, gains", [
    ("smc", {}),  # the defaults: surface pd, switching sign
    ("smc", {"switching": "sat", "phi": 0.01}),
    ("smc", {"surface": "pid"}),
    ("smc", {"surface": "pi", "switching": "sat"}),
    ("smc-cf", {"surface": "pid", "switching": "sign"}),  # smc-full's surfaces and switchings beyond the FPGA's
])
def test_smc_dag_equals_the_controller_on_a_closed_loop(controller, gains):
    from armbench.hdl.frontends import smc

    log, want = _closed_loop(controller, "puma560", 6, **gains)
    if controller == "smc":
        dag = smc.build_dag("puma560", gains)
    else:
        dag = smc_full.build_dag("puma560", {k: v for k, v in gains.items() if k not in ("surface", "switching")},
                                 surface=gains["surface"], switching=gains["switching"])
    ops = dag.op_counts()
    assert (ops["sign"] > 0) == (gains.get("switching", "sign") == "sign")
    assert (ops["state"] > 0) == (gains.get("surface", "pd") != "pd")
    got = _law_torques(dag, log, 6)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("controller", ["pid", "ctc-pid", "smc"])
def test_export_registers_the_state_front_ends(controller, tmp_path):
    """export-hdl's name, build_controller and best:STUDY_DIR (the study's name maps to itself)."""
    import json

    from armbench.hdl.export import CONTROLLERS, ExportConfig, build_controller

    assert controller in CONTROLLERS
    joints = 2 if controller == "pid" else 6
    dag, overrides, params = build_controller(ExportConfig(controller=controller, joints=joints, model="paper"))
    assert params["controller"].startswith(controller) and dag.outputs.keys() == {f"tau{i + 1}" for i in range(joints)}
    if controller != "smc":
        assert {v for k, v in overrides.items() if k.startswith("int")} == {32}
    (tmp_path / "best.json").write_text(json.dumps({"puma560": {"controller": controller, "kind": "baseline",
                                                                "model": "paper", "gains": {"kp": 50.0} if
                                                                controller == "ctc-pid" else {}, "run": None}}))
    best, _, _ = build_controller(ExportConfig(controller=f"best:{tmp_path}", joints=joints))
    assert best.name == dag.name
    if controller == "ctc-pid":  # the study's gains reach the graph
        assert 50.0 in {n.param for n in best.nodes if n.op == "const"}
