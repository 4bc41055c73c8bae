"""Gain tuning (armbench.baselines.tuning): torch laws vs numpy controllers, the rollout vs the env, GD, PSO, SPSA,
the settings, the tasks, the ``armbench tune`` command and its errors. Fast: tiny tasks and budgets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
import yaml
from armbench.baselines.registry import make_controller
from armbench.baselines.tuning import (
    TORCH_LAWS,
    TUNING_TASKS,
    CostWeights,
    GainSpace,
    TorchRollout,
    TuneSettings,
    TuningTask,
    build_space,
    constriction,
    env_costs,
    get_task,
    make_torch_law,
    pso,
    spsa,
    tune,
)
from armbench.baselines.tuning.tuner import _gradient_descent
from armbench.envs.dynamics import load_model

from armbench.cli import main as cli_main

F64 = torch.float64

#: (controller, gains, options) cases of the law-equality test; every option combination of the SMCs
LAW_CASES = [
    ("pd", {"kp": 100.0, "kv": 10.0}, {"gravity_compensation": False}),
    ("pd", {"kp": [100.0, 200.0, 50.0, 5.0, 4.0, 3.0], "kv": 10.0}, {"gravity_compensation": True}),
    ("pid", {"kp": 100.0, "kv": 10.0, "ki": 20.0}, {"gravity_compensation": True}),
    ("ctc-pd", {"kp": 30.0, "kv": 4.0}, {}),
    ("ctc-pid", {"kp": 70.0, "kv": 15.0, "ki": 75.0}, {}),
    *[("smc", {"lam": 4.2, "k": [10.0, 20.0, 10.0, 2.5, 2.0, 2.0]},
       {"surface": s, "switching": w, "phi": 0.05}) for s in ("pd", "pi", "pid") for w in ("sign", "sat")],
    *[("smc-cf", {"lam": 4.2, "ka": 7.0, "kb": [60.0, 50.0, 40.0, 3.0, 2.0, 1.0]},
       {"surface": s, "switching": w, "phi": 0.3}) for s in ("pd", "pi", "pid") for w in ("sign", "sat")],
]


@pytest.mark.parametrize("robot", ["puma560", "prob"])
@pytest.mark.parametrize(("name", "gains", "options"), LAW_CASES)
def test_torch_law_matches_numpy_controller(robot, name, gains, options):
    """Same inputs, same gains → the same torque to 1e-10 N·m, over 12 calls (integrals included), for a single
    state and for a batch of 3 arms with one gain vector per arm."""
    model = load_model(robot)
    n = model.n_dof
    rng = np.random.default_rng(7)
    law = make_torch_law(name, model, options)
    tgains = {k: torch.as_tensor(np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy(), dtype=F64)
              for k, v in gains.items()}
    # batch: arm b has its gains scaled by (1 + 0.1 b)
    batch = 3
    scale = 1.0 + 0.1 * np.arange(batch)[:, None]
    bgains = {k: v[None, :] * torch.as_tensor(scale, dtype=F64) for k, v in tgains.items()}
    numpy_single = make_controller(name, model, **gains, **options)
    numpy_batch = [make_controller(name, model, **{k: np.asarray(v.numpy()[b]) for k, v in bgains.items()}, **options)
                   for b in range(batch)]
    law_b = make_torch_law(name, model, options)
    worst = 0.0
    for k in range(12):
        t = 0.001 * k
        q, qd = rng.uniform(-1.0, 1.0, (batch, n)), rng.uniform(-2.0, 2.0, (batch, n))
        ref = tuple(rng.uniform(-1.0, 1.0, (batch, n)) for _ in range(3))
        ref[1][0] = qd[0] - 1e-3 * rng.uniform(size=n)  # S near 0 somewhere: the switching region
        tau_np = numpy_single.compute(t, q[0], qd[0], tuple(r[0] for r in ref))
        tau_t = law(t, torch.as_tensor(q[0]), torch.as_tensor(qd[0]), tuple(torch.as_tensor(r[0]) for r in ref),
                    tgains).numpy()
        worst = max(worst, float(np.max(np.abs(tau_np - tau_t))))
        tau_tb = law_b(t, torch.as_tensor(q), torch.as_tensor(qd), tuple(torch.as_tensor(r) for r in ref),
                       bgains).numpy()
        for b in range(batch):
            tau_nb = numpy_batch[b].compute(t, q[b], qd[b], tuple(r[b] for r in ref))
            worst = max(worst, float(np.max(np.abs(tau_nb - tau_tb[b]))))
    assert worst < 1e-10


def test_torch_laws_cover_the_required_controllers():
    assert {"ctc-pd", "ctc-pid", "smc", "smc-cf"} <= set(TORCH_LAWS)
    with pytest.raises(ValueError, match="no torch law"):
        make_torch_law("fuzzy-hybrid", load_model("puma560"))


def test_surrogate_only_changes_sign_switching():
    model = load_model("puma560")
    s = torch.tensor([-1.0, -1e-3, 0.0, 1e-3, 1.0, 0.2], dtype=F64)
    exact = make_torch_law("smc", model, {"switching": "sign"})
    smooth = make_torch_law("smc", model, {"switching": "sign"}, smooth_eps=0.01)
    assert torch.equal(exact.switch(s, 0.05, "sign"), torch.sign(s))
    assert torch.allclose(smooth.switch(s, 0.05, "sign"), torch.tanh(s / 0.01))
    assert torch.equal(smooth.switch(s, 0.05, "sat"), torch.clamp(s / 0.05, -1, 1))


@pytest.mark.parametrize("task", ["tiny-puma-step", "puma-step-uncertain", "prob-sine-d2"])
def test_torch_rollout_cost_equals_env_cost(task):
    """The RK4 torch rollout with the exact law and the env's analytic plant with the numpy controller give the
    same cost: same reference, same noise samples and plant constants per seed, same clip, same formula."""
    sc = get_task(task)
    if sc.n_steps > 60:
        sc = dataclasses.replace(sc, episode_seconds=60 * sc.dt)
    model = load_model(sc.robot)
    name, gains = "ctc-pd", {"kp": 40.0, "kv": 9.0}
    law = make_torch_law(name, model)
    res = TorchRollout(sc, (0, 3), law, integrator="rk4")({k: torch.tensor(v, dtype=F64) for k, v in gains.items()})
    ev = env_costs(lambda: make_controller(name, model, **gains), sc, (0, 3), "analytic")
    np.testing.assert_allclose(res.cost.numpy(), ev.cost, rtol=1e-9)


@pytest.mark.parametrize("task", ["tiny-puma-step", "puma-step-uncertain", "prob-sine-d2"])
def test_torch_rollout_on_the_urdf_model_equals_the_pybullet_cost(task):
    """The torch rollout of the plant model (the generated URDF model with rotor inertia, semi-implicit Euler)
    reproduces PyBullet: the same cost as the env's PyBullet plant with the numpy controller on the same model,
    mass scales drawn per seed included (puma-step-uncertain)."""
    sc = get_task(task)
    if sc.n_steps > 60:
        sc = dataclasses.replace(sc, episode_seconds=60 * sc.dt)
    model = load_model(sc.robot, "urdf")
    name, gains = "ctc-pd", {"kp": 40.0, "kv": 9.0}
    law = make_torch_law(name, model)
    res = TorchRollout(sc, (0, 3), law, plant=model)({k: torch.tensor(v, dtype=F64) for k, v in gains.items()})
    ev = env_costs(lambda: make_controller(name, model, **gains), sc, (0, 3), "pybullet")
    np.testing.assert_allclose(res.cost.numpy(), ev.cost, rtol=1e-9)


class _NoBar:
    """A progress bar that shows nothing (what ``_gradient_descent`` updates)."""

    def update(self, n):
        pass

    def set_postfix(self, **kw):
        pass


def test_gradient_descent_lowers_the_cost():
    sc = get_task("tiny-puma-step")
    model = load_model("puma560")
    law = make_torch_law("smc-cf", model, {"surface": "pd", "switching": "sign", "phi": 0.05}, smooth_eps=0.02)
    rollout = TorchRollout(sc, (0, 1), law)
    space = build_space("smc-cf", {"lam": 4.0, "ka": 10.0, "kb": 60.0}, 6)
    x, history = _gradient_descent(rollout, space, 4, 0.1, _NoBar())
    costs = [h["cost"] for h in history]
    assert len(costs) == 5 and all(np.isfinite(costs))
    assert costs[-1] < costs[0] and min(costs) < 0.98 * costs[0]
    assert np.all(np.abs(x) <= np.log(10.0) + 1e-12)


def test_gradient_descent_with_a_surrogate_picks_by_the_exact_cost():
    """sign switching: the surrogate steers, the exact law's cost chooses (never worse than the start)."""
    sc = get_task("tiny-puma-step")
    model = load_model("puma560")
    options = {"surface": "pd", "switching": "sign"}
    rollout = TorchRollout(sc, (0,), make_torch_law("smc", model, options, smooth_eps=0.02))
    exact = TorchRollout(sc, (0,), make_torch_law("smc", model, options))
    space = build_space("smc", {"lam": 4.0, "k": 10.0}, 6)
    x, history = _gradient_descent(rollout, space, 3, 0.2, _NoBar(), exact)
    exact_costs = [h["exact_cost"] for h in history]
    with torch.no_grad():
        chosen = float(exact(space.torch(torch.as_tensor(x))).cost.mean())
    assert chosen == pytest.approx(min(exact_costs)) and chosen <= exact_costs[0]


def test_gain_space_round_trip_and_bounds():
    space = GainSpace(("kp", "kv"), {"kp": np.full(6, 30.0), "kv": np.arange(1.0, 7.0)}, per_joint=False)
    assert space.dim == 2
    g = space.numpy(np.array([np.log(2.0), 0.0]))
    np.testing.assert_allclose(g["kp"], 60.0)
    np.testing.assert_allclose(g["kv"], np.arange(1.0, 7.0))
    assert space.as_plain(np.zeros(2)) == {"kp": 30.0, "kv": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}
    tg = space.torch(torch.zeros(4, 2, dtype=F64))
    assert tg["kv"].shape == (4, 6)
    pj = GainSpace(("kp",), {"kp": np.full(6, 30.0)}, per_joint=True, bound_factor=4.0)
    assert pj.dim == 6 and np.allclose(pj.hi, np.log(4.0))
    with pytest.raises(ValueError, match="> 0"):
        GainSpace(("ki",), {"ki": np.zeros(6)})


def test_pso_finds_the_minimum_of_a_quadratic_and_rosenbrock_reproducibly():
    assert constriction(2.05, 2.05) == pytest.approx(0.7298, abs=1e-4)
    centre = np.array([0.3, -1.2, 2.0])

    def quad(x):
        return np.sum((x - centre) ** 2, axis=1)

    lo, hi = -3.0 * np.ones(3), 3.0 * np.ones(3)
    a = pso(quad, lo, hi, np.random.default_rng(1), n_particles=20, iterations=60)
    b = pso(quad, lo, hi, np.random.default_rng(1), n_particles=20, iterations=60)
    np.testing.assert_allclose(a.x, centre, atol=1e-3)
    assert np.array_equal(a.x, b.x) and a.cost == b.cost

    def rosen(x):
        return 100.0 * (x[:, 1] - x[:, 0] ** 2) ** 2 + (1.0 - x[:, 0]) ** 2

    r = pso(rosen, np.array([-2.0, -1.0]), np.array([2.0, 3.0]), np.random.default_rng(0), n_particles=30,
            iterations=150)
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=2e-2)
    # a minimum outside the box: the result is on the wall
    w = pso(lambda x: np.sum((x - 5.0) ** 2, axis=1), lo, hi, np.random.default_rng(2), n_particles=10,
            iterations=30)
    np.testing.assert_allclose(w.x, hi, atol=1e-6)
    # the start point is a particle: never worse than x0
    s = pso(quad, lo, hi, np.random.default_rng(3), n_particles=2, iterations=0, x0=centre)
    assert s.cost == 0.0


def test_spsa_reduces_a_noisy_quadratic():
    rng_noise = np.random.default_rng(5)
    centre = np.array([1.0, -0.5, 0.25, 0.8])

    def f(x):
        return float(np.sum((x - centre) ** 2) + 0.01 * rng_noise.standard_normal())

    x0 = np.zeros(4)
    res = spsa(f, x0, -2.0 * np.ones(4), 2.0 * np.ones(4), np.random.default_rng(0), iterations=200)
    before, after = np.sum((x0 - centre) ** 2), np.sum((res.x - centre) ** 2)
    assert after < 0.05 * before
    assert res.evaluations == 400


def test_tune_pso_and_spsa_on_a_tiny_task():
    r = tune("ctc-pd", "tiny-puma-step", TuneSettings(method="pso", iterations=3, particles=4, tune_seeds=(0,),
                                                      held_out_seeds=(9,), progress=False))
    assert r.cost("tuned", "tune") <= r.cost("seed", "tune") + 1e-12  # the seed is a particle; same plant family
    s = tune("ctc-pd", "tiny-puma-step", TuneSettings(method="spsa", iterations=2, tune_seeds=(0,),
                                                      held_out_seeds=(9,), plant="analytic", progress=False))
    assert s.eval_plant == "analytic" and np.all(np.isfinite(s.x))


def test_cli_tune_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli_main(["tune", "--robot", "puma560", "--controller", "smc-cf", "--method", "gd", "--task",
                   "tiny-puma-step", "--out", str(out), "--iterations", "2", "--seeds", "2", "--held-out", "2",
                   "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "cost of the seed gains" in printed and "held-out seeds [1000, 1001]" in printed
    doc = yaml.safe_load((out / "gains.yaml").read_text())
    assert doc["controller"] == "smc-cf" and doc["method"] == "gd"
    assert set(doc["tuned"]) == {"lam", "ka", "kb"}
    assert doc["seeds"] == {"tune": [0, 1], "held_out": [1000, 1001]}
    for key in ("seed_gains", "tuned_gains", "reduction_percent"):
        assert set(doc["cost"][key]) == {"tune", "held_out"}
    make_controller("smc-cf", load_model("puma560"), **doc["gains"])  # the file's gains load as they are
    # the file's task and settings rebuild the run's inputs
    assert TuningTask(**doc["task"]) == get_task("tiny-puma-step")
    assert TuneSettings.from_dict(doc["settings"]) == TuneSettings(
        method="gd", robot="puma560", iterations=2, tune_seeds=(0, 1), held_out_seeds=(1000, 1001), progress=False)
    png = (out / "convergence.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp") or ".tmp." in p.name]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"controller": "nope"}, "unknown controller"),
    ({"task": "nope"}, "unknown tuning task"),
    ({"method": "newton"}, "unknown method"),
    ({"robot": "prob"}, "is on robot 'puma560'"),
    ({"gains": ["lam"]}, "cannot tune"),
    ({"controller": "fuzzy-hybrid"}, "needs a torch law"),
    ({"tune_seeds": (0, 1), "held_out_seeds": (1, 2)}, "also tuning seeds"),
    ({"eval_plant": "mujoco"}, "unknown eval_plant"),
])
def test_bad_inputs_raise_clear_errors(kwargs, match):
    args = {"controller": "ctc-pd", "task": "tiny-puma-step", "method": "gd", "progress": False, **kwargs}
    controller, task = args.pop("controller"), args.pop("task")
    with pytest.raises(ValueError, match=match):
        tune(controller, task, TuneSettings(**args))


def test_cli_bad_input_exit_code(tmp_path, capsys):
    rc = cli_main(["tune", "--robot", "puma560", "--controller", "nope", "--task", "tiny-puma-step", "--out",
                   str(tmp_path / "x"), "--quiet"])
    assert rc == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["tune", "--robot", "puma560", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--method",
                  "newton", "--out", str(tmp_path / "y")])


def test_tasks_are_consistent():
    for name, sc in TUNING_TASKS.items():
        assert sc.name == name
        q_d, _, _ = sc.reference_arrays()
        assert q_d.shape == (sc.n_steps + 1, sc.n_dof)
    noise = get_task("puma-step-noise-limit40")
    d0, _ = noise.draw(0)
    d0b, _ = noise.draw(0)
    d1, _ = noise.draw(1)
    assert np.array_equal(d0, d0b) and not np.array_equal(d0, d1)
    assert np.all(d0[:, 3:] == 0.0)  # noise on joints 1-3 only
    d2, _ = get_task("prob-sine-d2").draw(0)
    np.testing.assert_allclose(d2[0], 3.0)  # d2(0) = 3 + sin 0 / 1
    with pytest.raises(ValueError, match="weight"):
        CostWeights(rms=-1.0)


def test_settings_validate_every_field_and_round_trip():
    s = TuneSettings(method="pso", gains=["kp", "kv"], fixed={"kv": 5.0}, iterations=4, particles=6,
                     tune_seeds=[3, 4], held_out_seeds=(10,), eval_plant="analytic", weights=CostWeights(rms=2.0))
    assert s.gains == ("kp", "kv") and s.tune_seeds == (3, 4)  # sequences normalised to tuples
    assert TuneSettings.from_dict(s.to_dict()) == s
    assert yaml.safe_load(yaml.safe_dump(s.to_dict())) == s.to_dict()  # plain data
    assert TuneSettings().n_iterations == 30 and TuneSettings(method="pso").n_iterations == 15
    assert TuneSettings(method="spsa", plant="analytic").reported_plant == "analytic"
    assert TuneSettings(method="gd").reported_plant == "pybullet"  # the plant tuned for, whatever the method
    assert TuneSettings(method="gd", plant="analytic").reported_plant == "analytic"
    assert TuneSettings(method="spsa").reported_plant == "pybullet"
    # the controller's model: plant by default; a file without the field was tuned on the paper model
    assert TuneSettings().model == "plant"
    assert TuneSettings.from_dict({k: v for k, v in s.to_dict().items() if k != "model"}).model == "paper"
    with pytest.raises(ValueError, match="model"):
        TuneSettings(model="urdf")
    with pytest.raises(ValueError, match="unknown tuning setting"):
        TuneSettings.from_dict({"scenario": "puma-step"})
    # one line per bad field, each naming its field
    with pytest.raises(ValueError) as err:
        TuneSettings(method="newton", lr=-1.0, particles=1, tune_seeds=(), seed=-2, integrator="euler")
    lines = str(err.value).splitlines()[1:]
    assert [line.split(":")[0] for line in lines] == ["method", "lr", "particles", "tune_seeds", "seed", "integrator"]
    for bad, match in [({"bound_factor": 1.0}, "bound_factor: must be a number > 1"),
                       ({"iterations": 0}, "iterations: must be an integer >= 1"),
                       ({"eps": 0.0}, "eps: must be a positive number"),
                       ({"gains": "kp"}, "gains: must be a non-empty list"),
                       ({"robot": "ur5"}, "robot: unknown robot 'ur5'"),
                       ({"plant": "mujoco"}, "plant: unknown plant"),
                       ({"threads": 0}, "threads: must be an integer >= 1"),
                       ({"weights": {"rms": 1.0}}, "weights: must be a CostWeights")]:
        with pytest.raises(ValueError, match=match):
            TuneSettings(**bad)


def test_settings_integrators_are_the_torch_backends():
    from armbench.baselines.tuning.settings import INTEGRATORS
    from armbench.envs.backends import torch_batched

    assert set(INTEGRATORS) == set(torch_batched.INTEGRATORS)


def test_tasks_take_named_scenarios_from_the_scenario_registry():
    """prob-sine-d2's d2 is the time-varying scenario's; the PUMA noise task reads "40 %" against the torque
    limits, not as the noise40 scenario does (the reference torque RMS)."""
    from armbench.envs.scenarios import scenario_disturbances

    d2 = get_task("prob-sine-d2")
    assert d2.scenario == "time-varying" and d2.disturbances == ()
    assert d2.disturbance_specs() == scenario_disturbances("prob", "time-varying")
    noise = get_task("puma-step-noise-limit40")
    (spec,) = noise.disturbance_specs()
    assert spec["level"] == 0.4 and "amplitude" not in spec  # σ = 0.4 × the torque limit (the disturbance default)
    (noise40,) = scenario_disturbances("puma560", "noise40")
    assert "amplitude" in noise40  # noise40: σ = 0.4 × the reference torque RMS
    limit = np.asarray(load_model("puma560").limits.torque)
    d = np.concatenate([noise.draw(s)[0] for s in range(20)])
    assert 0.3 * limit[1] < np.std(d[:, 1]) < 0.5 * limit[1]
    with pytest.raises(ValueError, match="unknown scenario"):
        TuningTask("x", "prob", "sine", (0.5,) * 6, None, scenario="earthquake")
    with pytest.raises(ValueError, match="unknown tuning task"):
        get_task("puma-step-noise")


def test_command_line_does_not_import_torch():
    """``armbench tune`` is registered by armbench.baselines.tuning.commands, which loads no torch (the tuner's
    modules load when the handler runs)."""
    import subprocess
    import sys

    code = ("import sys; from armbench.cli import build_parser; build_parser(); "
            "import armbench.baselines.tuning as t; t.TuneSettings; print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
