"""The disturbance classes of armbench.envs.disturbances: values, statistics, draws, registry and input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from armbench.envs.disturbances import (
    DISTURBANCES,
    BandLimitedNoise,
    ConstantTorque,
    Disturbance,
    DisturbanceContext,
    EndEffectorWrench,
    ImpulseTorque,
    InputDelay,
    JointFriction,
    ParameterUncertainty,
    Payload,
    Range,
    Seed002D2,
    Seed002D3,
    Seed002TimeVarying,
    SensorNoise,
    SinusoidTorque,
    StepTorque,
    TorqueSaturation,
    make_disturbance,
    make_disturbances,
)
from armbench.envs.dynamics import load_model, prob_seed, puma560_seed

DT = 1e-3
N = 6
PUMA_LIMIT = np.array(puma560_seed.PEAK_TORQUE)
PROB_LIMIT = np.array(prob_seed.TORQUE_LIMIT)


def _fake_jacobian(q):
    """A q-dependent (6, n) matrix standing in for the geometric Jacobian."""
    q = np.asarray(q, dtype=np.float64)
    base = np.arange(1.0, 6 * N + 1).reshape(6, N) / 10.0
    return base * np.cos(q)[None, :] + np.sin(q)[None, :]


def _urdf_params(robot):
    from armbench.envs.dynamics import urdf_model

    if hasattr(urdf_model, "nominal_parameters"):
        return urdf_model.nominal_parameters(robot)
    _, meta = urdf_model.resolve_robot(robot)
    return urdf_model.default_urdf_parameters(urdf_model.rotor_inertia_from_meta(meta, N), N)


_SEED_PARAMS = {}


def ctx_for(robot="puma560", backend="analytic", params=None, jacobian=_fake_jacobian):
    if params is None:
        if backend == "analytic":
            if robot not in _SEED_PARAMS:
                _SEED_PARAMS[robot] = load_model(robot).params
            params = _SEED_PARAMS[robot]
        else:
            params = _urdf_params(robot)
    limit = PUMA_LIMIT if robot == "puma560" else PROB_LIMIT
    return DisturbanceContext(robot, backend, N, DT, limit.copy(), jacobian, params)


def reset(d, seed=0, **ctx_kw):
    d.reset(np.random.default_rng(seed), ctx_for(**ctx_kw))
    return d


def torques(d, ts, q=None, qd=None):
    q = np.zeros(N) if q is None else q
    qd = np.zeros(N) if qd is None else qd
    return np.array([d.torque(t, q, qd) for t in ts])


# -- seed 002 ------------------------------------------------------------------------------------------------
def test_seed002_disturbances_match_the_closed_forms():
    ts = np.concatenate([np.arange(0, 20000) * DT, np.random.default_rng(0).uniform(0, 100, 500)])
    d1 = reset(make_disturbance("constant"))
    d2 = reset(make_disturbance("seed002-d2"))
    d3 = reset(make_disturbance("seed002-d3"))
    closed_d2 = np.array([3.0 + math.sin(t) / (1.0 + t) for t in ts])
    closed_d3 = np.array([3.0 + t / (1.0 + t) for t in ts])
    np.testing.assert_array_equal(torques(d1, ts), 3.0)
    np.testing.assert_allclose(torques(d2, ts), np.repeat(closed_d2[:, None], N, 1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(torques(d3, ts), np.repeat(closed_d3[:, None], N, 1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(closed_d2, 3.0 + np.sin(ts) / (1.0 + ts), rtol=0, atol=1e-15)
    assert isinstance(d2, Seed002D2) and isinstance(d3, Seed002D3)
    assert d2.kind == d3.kind == "torque"
    with pytest.raises(TypeError, match="Seed002D2"):
        Seed002TimeVarying()


def test_seed002_offset_gain_and_joint_selection():
    d = reset(Seed002D3(offset=[1.0, 2.0], gain=0.5, joints=[1, 4]))
    t = 2.0
    expected = np.zeros(N)
    expected[[1, 4]] = np.array([1.0, 2.0]) + 0.5 * t / (1 + t)
    np.testing.assert_allclose(d.torque(t, np.zeros(N), np.zeros(N)), expected, atol=1e-15)


# -- constant / step / impulse / sinusoid -------------------------------------------------------------------------
def test_constant_per_joint_and_selection():
    d = reset(ConstantTorque(value=[1.0, -2.0], joints=[0, 5]))
    np.testing.assert_array_equal(d.torque(0.0, np.zeros(N), np.zeros(N)), [1.0, 0, 0, 0, 0, -2.0])
    d = reset(ConstantTorque(value=np.arange(N, dtype=float)))
    np.testing.assert_array_equal(d.torque(5.0, np.zeros(N), np.zeros(N)), np.arange(N))
    out = d.torque(0.0, np.zeros(N), np.zeros(N))
    out += 100.0  # the caller may modify the returned array
    np.testing.assert_array_equal(d.torque(0.0, np.zeros(N), np.zeros(N)), np.arange(N))
    d = reset(ConstantTorque(value=2.0, joints=3))
    np.testing.assert_array_equal(d.torque(0.0, np.zeros(N), np.zeros(N)), [0, 0, 0, 2.0, 0, 0])


def test_step_switches_on_at_t_start():
    d = reset(StepTorque(value=5.0, t_start=0.3))
    ts = np.arange(1000) * DT  # 0.3 is not exactly representable as k * 0.001
    out = torques(d, ts)
    k = 300
    assert np.all(out[:k] == 0.0) and np.all(out[k:] == 5.0)


def test_impulse_lasts_one_physics_step_by_default_and_k_steps_for_k_dt():
    ts = np.arange(2000) * DT
    out = torques(reset(ImpulseTorque(value=7.0, t_start=0.5, joints=[2])), ts)
    hit = np.flatnonzero(out[:, 2])
    np.testing.assert_array_equal(hit, [500])
    assert out[500, 2] == 7.0 and np.count_nonzero(out) == 1
    out = torques(reset(ImpulseTorque(value=-1.0, t_start=0.25, duration=0.012)), ts)
    hit = np.flatnonzero(out[:, 0])
    np.testing.assert_array_equal(hit, np.arange(250, 262))
    assert np.all(out[250:262] == -1.0)


def test_sinusoid_values():
    d = reset(SinusoidTorque(amplitude=[1.0, 2, 3, 4, 5, 6], frequency=2.0, phase=0.3, offset=-1.0))
    ts = np.linspace(0, 3, 301)
    expected = -1.0 + np.arange(1, 7)[None, :] * np.sin(2 * np.pi * 2.0 * ts[:, None] + 0.3)
    np.testing.assert_allclose(torques(d, ts), expected, atol=1e-12)


# -- band-limited white noise -------------------------------------------------------------------------------------
def test_band_limited_noise_long_run_statistics():
    """2000 s of 1 ms physics steps through the class: variance, hold time, holds and boundaries."""
    std = np.array([1.0, 2.0, 0.5, 3.0, 10.0, 0.1])
    d = reset(BandLimitedNoise(std=std.tolist(), sample_time=0.1), seed=42)
    n_steps = 2_000_000
    out = np.empty((n_steps, N))
    q = qd = np.zeros(N)
    torque = d.torque
    for i in range(n_steps):
        out[i] = torque(i * DT, q, qd)
    per_hold = 100  # 0.1 s / 1 ms
    holds = out.reshape(-1, per_hold, N)
    assert np.all(holds == holds[:, :1, :]), "the sample must stay constant within each hold"
    changes = np.flatnonzero(np.any(np.diff(out, axis=0) != 0, axis=1)) + 1
    assert np.all(changes % per_hold == 0), "the sample may change only at hold boundaries"
    hold_time = np.diff(changes).mean() * DT
    assert abs(hold_time - 0.1) < 0.01
    samples = holds[:, 0, :]  # one per hold: 20 000 per joint
    var = samples.var(axis=0)
    assert np.all(np.abs(var / std**2 - 1) < 0.1), var / std**2
    assert np.all(np.abs(samples.mean(axis=0)) < 4 * std / math.sqrt(len(samples)))
    corr = np.corrcoef(samples.T)
    assert np.abs(corr - np.eye(N)).max() < 0.05  # joints independent
    print(f"band-limited noise: {len(samples)} holds, variance ratio {np.round(var / std**2, 4).tolist()}, "
          f"mean hold {hold_time:.6f} s, {len(changes)} changes")


def test_band_limited_noise_level_power_and_selection():
    n_holds = 4000
    ts = np.arange(n_holds) * 0.01  # sample_time 0.01: one call per hold
    d = reset(BandLimitedNoise(sample_time=0.01), seed=1)  # default level 0.4 x torque limit
    s = torques(d, ts)
    np.testing.assert_allclose(d.sigma, 0.4 * PUMA_LIMIT)
    assert np.all(np.abs(s.std(axis=0) / (0.4 * PUMA_LIMIT) - 1) < 0.1)
    d = reset(BandLimitedNoise(power=0.02, sample_time=0.01, joints=[1]), seed=1)
    s = torques(d, ts)
    assert math.isclose(d.sigma[1], math.sqrt(0.02 / 0.01))
    assert np.all(s[:, [0, 2, 3, 4, 5]] == 0)
    assert abs(s[:, 1].var() / (0.02 / 0.01) - 1) < 0.1
    d = reset(BandLimitedNoise(level=0.5, amplitude=[2.0, 4.0], joints=[0, 3], sample_time=0.01), seed=1)
    np.testing.assert_allclose(d.sigma, [1.0, 0, 0, 2.0, 0, 0])
    assert d.episode_parameters()["sigma"] == [1.0, 0, 0, 2.0, 0, 0]


def test_band_limited_noise_boundary_inside_a_step():
    d = reset(BandLimitedNoise(std=1.0, sample_time=0.0025), seed=3)  # 2.5 physics steps per hold
    out = torques(d, np.arange(100) * DT)[:, 0]
    changes = np.flatnonzero(np.diff(out) != 0) + 1
    # holds start at 0, 2.5, 5, 7.5 ms ...: the first step starting at or after each boundary
    np.testing.assert_array_equal(changes, np.ceil(np.arange(1, 40) * 2.5 - 1e-9).astype(int))


def test_same_seed_same_draws_different_seed_differs():
    ts = np.arange(0, 5, 0.05)
    specs = [{"name": "band-limited-noise", "std": 1.0}, {"name": "constant", "value": {"uniform": [0, 10]}}]
    runs = {}
    for seed in (7, 7, 8):
        out = []
        for spec in specs:
            d = reset(make_disturbance(spec), seed=seed)
            out.append(torques(d, ts))
        runs.setdefault(seed, []).append(np.concatenate(out))
    np.testing.assert_array_equal(runs[7][0], runs[7][1])
    assert not np.array_equal(runs[7][0], runs[8][0])
    sn = SensorNoise(q_std=0.1, qd_std=0.2)
    a = [reset(sn, seed=5).measure(np.zeros(N), np.zeros(N)) for _ in range(2)]
    np.testing.assert_array_equal(a[0][0], a[1][0])


def test_range_draws_again_at_every_reset():
    d = ConstantTorque(value=Range(1.0, 2.0))
    rng = np.random.default_rng(0)
    ctx = ctx_for()
    values = []
    for _ in range(50):
        d.reset(rng, ctx)
        v = d.param("value")
        assert 1.0 <= v <= 2.0
        assert d.episode_parameters()["value"] == v
        np.testing.assert_array_equal(d.torque(0.0, np.zeros(N), np.zeros(N)), np.full(N, v))
        values.append(v)
    assert len(set(values)) == 50
    d = ConstantTorque(value=Range([0, 0, 0, 0, 0, 0], [1, 2, 3, 4, 5, 6]))
    for _ in range(20):
        d.reset(rng, ctx)
        v = d.torque(0.0, np.zeros(N), np.zeros(N))
        assert np.all(v >= 0) and np.all(v <= np.arange(1, 7))


# -- friction / wrench -------------------------------------------------------------------------------------------
def test_friction_opposes_motion_with_the_right_magnitude():
    b = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    c = np.array([1.0, 2.0, 3.0, 0.5, 0.0, 1.5])
    d = reset(JointFriction(viscous=b.tolist(), coulomb=c.tolist(), velocity_scale=0.01))
    rng = np.random.default_rng(0)
    q = np.zeros(N)
    for _ in range(200):
        qd = rng.uniform(-3, 3, N)
        tau = d.torque(0.0, q, qd)
        assert np.all(tau * qd <= 0)
        np.testing.assert_allclose(tau, -b * qd - c * np.tanh(qd / 0.01), rtol=1e-12)
    np.testing.assert_array_equal(d.torque(0.0, q, np.zeros(N)), np.zeros(N))
    fast = np.array([2.0, -2.0, 1.0, -1.0, 3.0, -0.5])
    np.testing.assert_allclose(np.abs(d.torque(0.0, q, fast)), b * np.abs(fast) + c, rtol=1e-9)
    d = reset(JointFriction(viscous=1.0, coulomb=0.0, joints=[2]))
    np.testing.assert_allclose(d.torque(0.0, q, np.ones(N)), [0, 0, -1.0, 0, 0, 0])


def test_ee_wrench_is_jacobian_transpose_times_wrench():
    f, m = np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.1, -0.3])
    d = reset(EndEffectorWrench(force=f.tolist(), moment=m.tolist(), t_start=0.1, duration=0.2))
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-2, 2, N)
        np.testing.assert_allclose(d.torque(0.15, q, np.zeros(N)), _fake_jacobian(q).T @ np.r_[f, m], rtol=1e-12)
        assert np.all(d.torque(0.05, q, np.zeros(N)) == 0) and np.all(d.torque(0.3, q, np.zeros(N)) == 0)
    d = reset(EndEffectorWrench(force=f.tolist(), joints=[1, 2]))
    q = rng.uniform(-2, 2, N)
    expected = _fake_jacobian(q).T @ np.r_[f, 0, 0, 0]
    expected[[0, 3, 4, 5]] = 0.0
    np.testing.assert_allclose(d.torque(100.0, q, np.zeros(N)), expected, rtol=1e-12)
    bad = reset(EndEffectorWrench(), jacobian=lambda q: np.zeros((3, N)))
    with pytest.raises(ValueError, match=r"\(6, 6\)"):
        bad.torque(0.0, np.zeros(N), np.zeros(N))


# -- actuator --------------------------------------------------------------------------------------------------
def test_saturation_clips():
    tau = np.array([200.0, -300.0, 10.0, -10.0, 25.0, -0.5])
    d = reset(TorqueSaturation())
    np.testing.assert_array_equal(d.command(0.0, tau), np.clip(tau, -PUMA_LIMIT, PUMA_LIMIT))
    d = reset(TorqueSaturation(fraction=0.5))
    np.testing.assert_array_equal(d.command(0.0, tau), np.clip(tau, -0.5 * PUMA_LIMIT, 0.5 * PUMA_LIMIT))
    d = reset(TorqueSaturation(limit=5.0))
    np.testing.assert_array_equal(d.command(0.0, tau), np.clip(tau, -5, 5))
    assert d.kind == "command" and d.episode_parameters()["limit_per_joint"] == [5.0] * N


@pytest.mark.parametrize("k", [0, 1, 3, 17])
def test_delay_shifts_by_exactly_k_steps(k):
    d = reset(InputDelay(steps=k))
    cmds = np.random.default_rng(k).normal(size=(200, N))
    out = np.array([d.command(i * DT, c) for i, c in enumerate(cmds)])
    np.testing.assert_array_equal(out[k:], cmds[: len(cmds) - k])
    np.testing.assert_array_equal(out[:k], 0.0)  # nothing has arrived yet: zero torque
    d.reset(np.random.default_rng(0), ctx_for())  # reset clears the buffer
    np.testing.assert_array_equal(d.command(0.0, np.ones(N)), np.ones(N) if k == 0 else np.zeros(N))


def test_delay_range_draws_integers_uniformly():
    d = InputDelay(steps=Range(2, 5))
    rng, ctx = np.random.default_rng(0), ctx_for()
    seen = []
    for _ in range(400):
        d.reset(rng, ctx)
        k = d.param("steps")
        assert isinstance(k, int) and 2 <= k <= 5
        seen.append(k)
    counts = np.bincount(seen, minlength=6)[2:]
    assert counts.min() > 70, counts  # ~100 each
    d.reset(rng, ctx)
    k = d.param("steps")
    out = [d.command(0.0, np.full(N, i + 1.0))[0] for i in range(10)]
    assert out[:k] == [0.0] * k and out[k] == 1.0


# -- sensor ------------------------------------------------------------------------------------------------------
def test_sensor_noise_fresh_every_measurement():
    d = reset(SensorNoise(q_std=[0.01] * 3 + [0.02] * 3, qd_std=0.1))
    q, qd = np.ones(N), -np.ones(N)
    m = [d.measure(q, qd) for _ in range(5000)]
    mq, mqd = np.array([a for a, _ in m]), np.array([b for _, b in m])
    assert not np.array_equal(mq[0], mq[1])
    np.testing.assert_allclose(mq.std(axis=0) / np.array([0.01] * 3 + [0.02] * 3), 1, atol=0.05)
    np.testing.assert_allclose(mqd.std(axis=0) / 0.1, 1, atol=0.05)
    np.testing.assert_allclose(mq.mean(axis=0), 1.0, atol=0.002)
    np.testing.assert_array_equal(q, np.ones(N))  # the true state is untouched


# -- plant -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fraction", [None, 1.0, 0.5])
def test_puma_parameter_draws_inside_scaled_tolerances(fraction):
    nominal = ctx_for().plant_params
    d = ParameterUncertainty(tolerance_fraction=fraction)
    f = 1.0 if fraction is None else fraction
    rng, ctx = np.random.default_rng(3), ctx_for()
    draws = []
    for _ in range(400):
        d.reset(rng, ctx)
        p = d.plant_params(nominal)
        assert p.names == nominal.names
        draws.append(p.array)
    draws = np.array(draws)
    tol = np.array([nominal.spec(k).tolerance for k in nominal.names])
    dev = (draws - nominal.array) / (f * tol)
    assert np.all(np.abs(dev) <= 1.0 + 1e-9), "every constant within f x its tolerance"
    assert np.all(dev.max(axis=0) > 0.95) and np.all(dev.min(axis=0) < -0.95), "the whole interval is used"
    assert np.all(np.abs(dev.mean(axis=0)) < 0.15)


def test_puma_mass_and_inertia_scale():
    nominal = ctx_for().plant_params
    d = reset(ParameterUncertainty(tolerance_fraction=0.0, mass_scale=1.1, inertia_scale=2.0))
    p = d.plant_params(nominal)
    for k in nominal.names:
        factor = 2.2 if k in {f"I{i}" for i in range(1, 24)} else 1.1 if k.startswith("g") else 1.0
        assert math.isclose(p[k], nominal[k] * factor, rel_tol=1e-12), k
    d = ParameterUncertainty(tolerance_fraction=0.0, mass_scale=Range(0.8, 1.2))
    rng, ctx = np.random.default_rng(0), ctx_for()
    for _ in range(50):
        d.reset(rng, ctx)
        s = d.param("mass_scale")
        p = d.plant_params(nominal)
        assert 0.8 <= s <= 1.2 and math.isclose(p["g1"], nominal["g1"] * s) and p["Im1"] == nominal["Im1"]
    with pytest.raises(ValueError, match="single factor"):
        reset(ParameterUncertainty(mass_scale=[1.0] * 6))
    with pytest.raises(ValueError, match="negative"):
        reset(ParameterUncertainty(tolerance_fraction=5.0))


def test_prob_masses_and_inertias_within_scale_range():
    ctx = ctx_for("prob")
    nominal = ctx.plant_params
    d = ParameterUncertainty(mass_scale=Range(0.8, 1.2), inertia_scale=Range([0.5] * 6, [1.5] * 6))
    rng = np.random.default_rng(0)
    factors = []
    for _ in range(200):
        d.reset(rng, ctx)
        p = d.plant_params(nominal)
        m = np.array([p[k] / nominal[k] for k in ("m2", "m3", "m4", "m5", "m6")])
        i = np.array([p[f"I{j}"] / nominal[f"I{j}"] for j in range(1, 7)])
        assert np.all((m >= 0.8) & (m <= 1.2)) and np.allclose(m, m[0])  # one factor for all links
        assert np.all((i >= 0.5) & (i <= 1.5))
        assert p["l2"] == nominal["l2"] and p["g"] == nominal["g"]
        factors.append(m[0])
    assert min(factors) < 0.82 and max(factors) > 1.18
    d = reset(ParameterUncertainty(mass_scale=[1, 1.1, 1.2, 1.3, 1.4]), robot="prob")
    assert math.isclose(d.plant_params(nominal)["m6"], 1.4 * nominal["m6"])
    assert set(d.episode_parameters()["perturbed"]) == {"m3", "m4", "m5", "m6"}
    with pytest.raises(ValueError, match="no meaning on the P-Rob"):
        reset(ParameterUncertainty(tolerance_fraction=1.0, mass_scale=1.1), robot="prob")
    with pytest.raises(ValueError, match="nothing else to perturb"):
        reset(ParameterUncertainty(), robot="prob")
    with pytest.raises(ValueError, match="5 values"):
        reset(ParameterUncertainty(mass_scale=[1.0] * 6), robot="prob")


def test_urdf_plant_mass_scale_and_rotor_tolerances():
    ctx = ctx_for("puma560", backend="pybullet")
    nominal = ctx.plant_params
    im_tol = np.array([t for n, _, t in puma560_seed.INERTIAL_CONSTANTS if n.startswith("Im")])
    d = ParameterUncertainty(mass_scale=Range(0.9, 1.1), tolerance_fraction=0.5)
    rng = np.random.default_rng(0)
    for _ in range(200):
        d.reset(rng, ctx)
        p = d.plant_params(nominal)
        s = d.param("mass_scale")
        assert all(p[f"mass_scale_{i}"] == s for i in range(1, 7)) and 0.9 <= s <= 1.1
        rotor = np.array([p[f"rotor_{i}"] for i in range(1, 7)])
        nom = np.array([nominal[f"rotor_{i}"] for i in range(1, 7)])
        assert np.all(np.abs(rotor - nom) <= 0.5 * im_tol + 1e-12)
    with pytest.raises(ValueError, match="inertia_scale.*no meaning on the URDF"):
        reset(ParameterUncertainty(inertia_scale=1.1), backend="pybullet")
    prob = ctx_for("prob", backend="pybullet")
    d = ParameterUncertainty(mass_scale=[1.0, 1.1, 1.2, 1.3, 1.4, 1.5])
    d.reset(np.random.default_rng(0), prob)
    assert d.plant_params(prob.plant_params)["mass_scale_6"] == 1.5
    with pytest.raises(ValueError, match="tolerance_fraction"):
        ParameterUncertainty(tolerance_fraction=1.0, mass_scale=1.1).reset(np.random.default_rng(0), prob)
    mismatch = ctx_for("puma560", backend="pybullet", params=ctx_for().plant_params)
    with pytest.raises(ValueError, match="PyBullet"):
        ParameterUncertainty().reset(np.random.default_rng(0), mismatch)


def test_payload_options():
    d = reset(make_disturbance("payload"))
    assert d.plant_options() == {"payload_mass": 3.0} and d.kind == "plant"
    d = reset(Payload(mass=Range(0.0, 2.0)))
    assert 0.0 <= d.plant_options()["payload_mass"] <= 2.0
    params = ctx_for().plant_params
    assert d.plant_params(params) is params


# -- registry and input checks ----------------------------------------------------------------------------------
def test_registry_names_and_specs():
    assert set(DISTURBANCES) == {
        "constant", "seed002-d2", "seed002-d3", "step", "impulse", "sinusoid", "band-limited-noise", "friction",
        "ee-wrench", "saturation", "delay", "sensor-noise", "parameter-uncertainty", "payload",
    }
    for name, cls in DISTURBANCES.items():
        d = make_disturbance(name)
        assert type(d) is cls and d.name == name and d.kind in ("command", "torque", "plant", "sensor")
        reset(d, backend="analytic")  # every default works on the PUMA seed model
    inst = ConstantTorque(1.0)
    assert make_disturbance(inst) is inst
    assert make_disturbances(None) == []
    assert [d.name for d in make_disturbances("step")] == ["step"]
    ds = make_disturbances(["seed002-d2", {"name": "delay", "steps": {"uniform": [1, 3]}},
                            {"name": "constant", "value": {"uniform": [[0] * 6, [1] * 6]}}, inst])
    assert [d.name for d in ds] == ["seed002-d2", "delay", "constant", "constant"] and ds[3] is inst
    assert ds[1].steps == Range(1, 3) and isinstance(ds[2].value, Range)


BAD_SPECS = [
    ("nope", r"unknown disturbance 'nope'; accepted names: \['band-limited-noise', 'constant'"),
    ({"value": 1}, "needs a 'name'"),
    (42, "must be a Disturbance, a name or a dict"),
    ({"name": "constant", "valu": 1}, r"unknown parameter\(s\) \['valu'\].*Accepted parameters of 'constant': "
                                      r"value \(N·m"),
    ({"name": "constant", "value": "big"}, "'value' must be a real number"),
    ({"name": "constant", "value": float("nan")}, "must be finite"),
    ({"name": "constant", "value": [[1, 2]]}, "flat, non-empty list"),
    ({"name": "constant", "value": True}, "must be a real number"),
    ({"name": "constant", "value": [1, 2, 3], "joints": [0, 1]}, "expected 2 values"),
    ({"name": "constant", "joints": [0, 0]}, "distinct"),
    ({"name": "constant", "joints": [-1]}, "non-negative"),
    ({"name": "constant", "joints": [1.5]}, "integer joint indices"),
    ({"name": "constant", "joints": {"uniform": [0, 3]}}, "joints"),
    ({"name": "constant", "value": {"uniform": [2, 1]}}, "bad 'uniform' bounds"),
    ({"name": "constant", "value": {"uniform": 1}}, r"needs a list \[low, high\]"),
    ({"name": "constant", "value": {"low": 1, "high": 2}}, "the only dict accepted"),
    ({"name": "step", "t_start": -1}, "'t_start' must be >= 0"),
    ({"name": "impulse", "duration": 0}, "'duration' must be > 0"),
    ({"name": "sinusoid", "amplitude": -1}, "'amplitude' must be >= 0"),
    ({"name": "sinusoid", "frequency": {"uniform": [-1, 1]}}, "must be >= 0 \\(the Range's low\\)"),
    ({"name": "band-limited-noise", "std": 1, "power": 1}, "give exactly one of 'std', 'power', 'level'"),
    ({"name": "band-limited-noise", "std": 1, "amplitude": 5}, "goes only with 'level'"),
    ({"name": "band-limited-noise", "std": -1}, "'std' must be >= 0"),
    ({"name": "band-limited-noise", "sample_time": 0}, "'sample_time' must be > 0"),
    ({"name": "band-limited-noise", "sample_time": [0.1, 0.2]}, "single number"),
    ({"name": "friction", "velocity_scale": 0}, "'velocity_scale' must be > 0"),
    ({"name": "friction", "coulomb": -0.1}, "'coulomb' must be >= 0"),
    ({"name": "ee-wrench", "force": [1, 2]}, "3 numbers"),
    ({"name": "ee-wrench", "moment": 1.0}, "3 numbers"),
    ({"name": "ee-wrench", "torque": [0, 0, 1]}, r"unknown parameter\(s\) \['torque'\].*moment"),
    ({"name": "saturation", "fraction": 0.5, "limit": 10}, "at most one"),
    ({"name": "saturation", "fraction": 0}, "'fraction' must be > 0"),
    ({"name": "delay", "steps": 1.5}, "'steps' must be an integer"),
    ({"name": "delay", "steps": -1}, "'steps' must be >= 0"),
    ({"name": "delay", "steps": {"uniform": [0.5, 2]}}, "integer"),
    ({"name": "sensor-noise", "q_std": -1e-3}, "'q_std' must be >= 0"),
    ({"name": "parameter-uncertainty", "mass_scale": 0}, "'mass_scale' must be > 0"),
    ({"name": "parameter-uncertainty", "tolerance_fraction": -0.1}, "'tolerance_fraction' must be >= 0"),
    ({"name": "payload", "mass": -1}, "'mass' must be >= 0"),
]


@pytest.mark.parametrize(("spec", "message"), BAD_SPECS, ids=[str(s) for s, _ in BAD_SPECS])
def test_bad_specs_raise_helpful_value_errors(spec, message):
    with pytest.raises(ValueError, match=message) as info:
        make_disturbance(spec)
    text = str(info.value)
    if isinstance(spec, dict) and spec.get("name") in DISTURBANCES and "uniform" not in str(spec):
        assert f"Accepted parameters of {spec['name']!r}" in text


BAD_AT_RESET = [
    (ConstantTorque(value=[1.0, 2.0]), "expected 6 values"),
    (ConstantTorque(joints=[6]), "has index 6 but the robot has 6 joints"),
    (BandLimitedNoise(amplitude=[1.0, 2.0]), "expected 6 values"),
    (SensorNoise(q_std=[0.1] * 5), "expected 6 values"),
    (TorqueSaturation(limit=[1.0] * 7), "expected 6 values"),
]


@pytest.mark.parametrize(("dist", "message"), BAD_AT_RESET, ids=[repr(d) for d, _ in BAD_AT_RESET])
def test_bad_lengths_raise_at_reset(dist, message):
    with pytest.raises(ValueError, match=message):
        reset(dist)


def test_unrecognised_plant_parameters():
    from armbench.envs.dynamics import Parameter, ParameterSet

    ctx = ctx_for(params=ParameterSet([Parameter("k", 1.0)]))
    with pytest.raises(ValueError, match="cannot tell the plant"):
        ParameterUncertainty().reset(np.random.default_rng(0), ctx)


def test_every_class_is_a_documented_dataclass():
    import dataclasses

    for cls in DISTURBANCES.values():
        assert dataclasses.is_dataclass(cls) and issubclass(cls, Disturbance)
        for f in dataclasses.fields(cls):
            assert f.default is not dataclasses.MISSING, (cls, f.name)
            assert f":param {f.name}:" in cls.__doc__, (cls, f.name)


def test_reset_draws_every_range_with_range_draw_in_field_order():
    amplitude, frequency, phase = Range(1.0, 2.0), Range([0.1] * N, [0.5] * N), Range(0.0, 1.0)
    d = reset(SinusoidTorque(amplitude=amplitude, frequency=frequency, phase=phase), seed=7)
    rng = np.random.default_rng(7)
    expected = [amplitude.draw(rng), frequency.draw(rng), phase.draw(rng)]
    assert isinstance(expected[0], float) and isinstance(expected[1], np.ndarray) and expected[1].shape == (N,)
    assert d.param("amplitude") == expected[0] and d.param("phase") == expected[2]
    np.testing.assert_array_equal(d.param("frequency"), expected[1])
    assert d.param("offset") == 0.0 and d.param("joints") is None


def test_every_registered_parameter_is_described_with_its_unit():
    import dataclasses

    for name, cls in DISTURBANCES.items():
        text = cls.describe_parameters()
        for f in dataclasses.fields(cls):
            assert f"{f.name} (" in text and f"{f.name} (default" not in text, (name, f.name)


def test_a_new_disturbance_gets_checks_draws_and_report_from_the_base():
    import dataclasses

    from armbench.envs.disturbances.base import parameter

    @dataclasses.dataclass
    class Gain(Disturbance):
        """Scales the command.

        :param factor: dimensionless, > 0 (default 1.0).
        """

        factor: float | Range = parameter(1.0, "dimensionless, > 0", minimum=0.0, strict=True)
        name = "gain"
        kind = "command"

        def command(self, t, tau):
            return self.param("factor") * tau

    assert Gain.describe_parameters() == "factor (dimensionless, > 0; default 1.0)"
    with pytest.raises(ValueError, match=r"^disturbance 'gain': parameter 'factor' must be > 0; got 0\.0\. "
                                         r"Accepted parameters of 'gain': factor \(dimensionless"):
        Gain(0.0)
    with pytest.raises(ValueError, match=r"parameter 'factor' must be a single number"):
        Gain([1.0, 2.0])
    d = Gain(Range(2.0, 3.0))
    d.reset(np.random.default_rng(1), ctx_for())
    assert d.episode_parameters() == {"factor": Range(2.0, 3.0).draw(np.random.default_rng(1))}
    np.testing.assert_array_equal(d.command(0.0, np.ones(N)), d.param("factor"))
