"""The seeds' controllers: exact closed loops where theory predicts them, the disturbance observer, chattering,
bounded adaptation, every controller as a policy in both envs, and the checks on names and gains.

Plants are the analytic backend on the seed model (``plant = controller model`` unless a test perturbs it), one
physics step of 1 ms with the torque held (zero-order hold), as in the envs. Chattering index and RMS error are
those of :mod:`armbench.core.metrics` (``chattering_rate``: Σ|Δτ| / duration, N·m/s).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from armbench.baselines import (
    CONTROLLERS,
    ComputedTorqueController,
    ControllerPolicy,
    DOBIntegralSMC,
    FuzzyHybridController,
    PIDController,
    SlidingModeController,
    accepted_gains,
    attach_controller,
    default_gains,
    make_controller,
)
from armbench.core.metrics import chattering_rate, dob_convergence_time, rms_error_overall
from armbench.core.robots import ROBOTS, robot_of_env_id
from armbench.envs.backends import make_backend
from armbench.envs.disturbances import DisturbanceContext, make_disturbance
from armbench.envs.dynamics import load_model
from armbench.envs.references import quintic, sine
from scipy.linalg import expm

DT = 1e-3


def _scenario(robot: str):
    """The env's default task of each robot: PUMA a 2 s quintic move from q = 0; P-Rob seed 002's
    θd = sin(πt) from θ0 = 0.5 rad (initial error −0.5 rad)."""
    if robot == "puma560":
        return np.zeros(6), quintic(np.zeros(6), np.array([0.5, -0.5, 0.5, 0.3, 0.3, 0.3]), 2.0)
    return np.full(6, 0.5), sine(6)


def _simulate(robot, controller, reference, q0, seconds, *, qd0=None, dt=DT, plant_model=None, disturbance=None,
              clip=True, record=None, integrator="rk4"):
    """Closed loop on the analytic plant; returns times, errors e = q_d − q, torques and ``record(controller)``
    per step (all sampled at the start of each step, where the controller is called)."""
    model = load_model(robot)
    plant = make_backend("analytic", robot=robot, model=plant_model or model, dt=dt, integrator=integrator)
    plant.reset(q0, np.zeros(6) if qd0 is None else qd0)
    controller.reset()
    limit = model.limits.torque
    steps = int(round(seconds / dt))
    t = np.arange(steps) * dt
    errors, torques, extra = np.empty((steps, 6)), np.empty((steps, 6)), []
    for k in range(steps):
        q, qd = plant.state()
        ref = reference(t[k])
        tau = controller.compute(t[k], q, qd, ref)
        if clip:  # what the env's action clipping delivers
            tau = np.clip(tau, -limit, limit)
        errors[k], torques[k] = ref[0] - q, tau
        if record is not None:
            extra.append(record(controller))
        plant.step(tau if disturbance is None else tau + disturbance(t[k], q, qd))
    return t, errors, torques, extra


# ------------------------------------------------------------------------------------------ computed torque
def _linear_error_solution(t, e0, ed0, kp, kv, ki):
    """Closed-form solution of ë + Kv ė + Kp e (+ Ki ∫e) = 0 per joint at the times t (uniform grid):
    x(t) = exp(A t) x(0) for x = (∫e, e, ė), stepped with the exact transition matrix exp(A Δt)."""
    out = np.empty((t.size, e0.size))
    for j in range(e0.size):
        a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki[j], -kp[j], -kv[j]]])
        phi = expm(a * (t[1] - t[0]))
        x = np.array([0.0, e0[j], ed0[j]])
        for k in range(t.size):
            out[k, j] = x[1]
            x = phi @ x
    return out


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("integral", [False, True], ids=["ctc-pd", "ctc-pid"])
def test_ctc_with_exact_model_follows_the_linear_error_ode(robot, integral):
    """With M̂ = M, CTC's error obeys ë + Kv ė + Kp e (+ Ki ∫e) = 0 (seed 001 eq 56).

    Tolerance: the torque is held for Δt = 1 ms (zero-order hold), which to first order is a delay of Δt/2 in the
    loop, so the sampled error lags the ODE's by about Δt/2 · |ė|. We assert ‖e − e_ode‖∞ ≤ Δt · ‖ė_ode‖∞ (twice
    that) and that the deviation is first order in Δt (halving Δt halves it, ratio 0.5 ± 0.1): any error in the
    law (a wrong sign, a missing Coriolis term, a gain off by 10%) shows up as a deviation that does not vanish
    with Δt."""
    model = load_model(robot)
    kp = np.array([30.0, 100.0, 50.0, 80.0, 60.0, 40.0])  # joint 1: seed 001's PD-CTC Kp = 30, Kv = 4
    kv = np.array([4.0, 20.0, 10.0, 8.0, 15.0, 6.0])
    ki = np.array([20.0, 150.0, 60.0, 100.0, 80.0, 30.0]) if integral else np.zeros(6)
    assert np.all(kv * kp > ki)  # Routh–Hurwitz: the PID error dynamics are stable
    q_set = np.zeros(6) if robot == "puma560" else np.full(6, 0.5)
    e0 = np.array([0.1, -0.1, 0.05, 0.2, -0.15, 0.1])
    ed0 = np.array([0.0, 0.3, -0.2, 0.0, 0.5, -0.4])
    hold = (q_set, np.zeros(6), np.zeros(6))
    deviations = []
    for dt in (DT, DT / 2):
        ctc = ComputedTorqueController(model, kp=kp, kv=kv, ki=ki)
        t, e, _, _ = _simulate(robot, ctc, lambda t: hold, q_set - e0, 1.5, qd0=-ed0, dt=dt, clip=False)
        e_ode = _linear_error_solution(t, e0, ed0, kp, kv, ki)
        deviation = np.abs(e - e_ode).max()
        if dt == DT:
            rate = np.abs(np.gradient(e_ode, t, axis=0)).max()
            assert deviation <= DT * rate, (deviation, DT * rate)
            assert np.abs(e[-1]).max() < 0.1 * np.abs(e0).max()  # and it did converge
        deviations.append(deviation)
    assert 0.4 <= deviations[1] / deviations[0] <= 0.6, deviations


# ------------------------------------------------------------------------------------------ DOB + ISMC
@pytest.fixture(scope="module", params=ROBOTS)
def dob_run(request):
    """dob-ismc (seed 002 gains) on each robot's default task with d = 3 N·m on every joint (seed 002's d1)."""
    robot = request.param
    model = load_model(robot)
    ctrl = make_controller("dob-ismc", model)
    q0, reference = _scenario(robot)
    d = np.full(6, 3.0)
    t, e, tau, rec = _simulate(robot, ctrl, reference, q0, 2.0, disturbance=lambda t, q, qd: d,
                               record=lambda c: (c.d_hat.copy(), c.s.copy()))
    d_hat = np.array([r[0] for r in rec])
    s = np.array([r[1] for r in rec])
    return robot, ctrl, t, e, tau, d_hat, s, d


def test_dob_estimate_converges_to_a_constant_disturbance_within_2pct_in_under_1s(dob_run):
    robot, ctrl, t, e, tau, d_hat, s, d = dob_run
    conv = dob_convergence_time(t, d_hat, d, tol=0.02)  # last exit from the ±2% band
    assert np.all(conv < 1.0), conv
    assert np.abs(d_hat[t >= 1.0] - d).max() <= 0.02 * 3.0
    assert np.all(np.abs(tau) < load_model(robot).limits.torque)  # the observer saw the torque it asked for


def test_dob_ismc_keeps_s_in_its_quasi_sliding_band_after_reaching(dob_run):
    """s(0) = 0 (eq 77). Reaching phase: the observer converges (< 0.25 s) and then μ sgn(s) drives s to 0 in
    |s|/(μ − |M⁻¹ d̃|); we allow 1 s. Boundary: with sign switching sampled every Δt, s moves by μ Δt per step, so
    the ideal discrete sliding mode is the period-2 cycle |s| = μ Δt / 2; ζ s, the residual M⁻¹ d̃ and the change of
    M and ĥ within a step widen it. The boundary asserted is |s_i| ≤ 1.5 μ_i Δt for t ≥ 1 s."""
    robot, ctrl, t, e, tau, d_hat, s, d = dob_run
    np.testing.assert_array_equal(s[0], np.zeros(6))
    boundary = 1.5 * ctrl.mu * DT
    after = np.abs(s[t >= 1.0]).max(axis=0)
    assert np.all(after <= boundary), (after, boundary)
    assert np.abs(s).max() > 3 * boundary.max()  # the reaching phase did leave the band: the test is not vacuous


def test_disturbance_observer_x_is_symmetric_positive_definite():
    for robot in ROBOTS:
        obs = make_controller("dob-ismc", load_model(robot)).observer
        np.testing.assert_allclose(obs.x, obs.x.T)
        assert np.all(np.linalg.eigvalsh(obs.x) > 0)
        assert np.all(np.diag(obs.x) > 0)  # seed 002 eq 71: c_ii > 0


# ------------------------------------------------------------------------------------------ SMC chattering
def _uncertain_plant(robot: str, factor: float):
    """The seed model with every link mass scaled by ``factor`` (PUMA: I1…I23 and g1…g5; P-Rob: m2…m6)."""
    model = load_model(robot)
    if robot == "puma560":
        names = [n for n in model.params.names if (n[0] == "I" and not n.startswith("Im")) or n[0] == "g"]
    else:
        names = [n for n in model.params.names if n.startswith("m")]
    return model.with_params(model.params.scaled({n: factor for n in names}))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("mass_factor", [1.0, 1.2], ids=["nominal", "mass+20%"])
def test_smc_cf_chatters_at_most_a_fifth_of_sign_smc_at_comparable_rms(robot, mass_factor):
    """Seed 000: the chattering-free SMC (default gains, eq 136's boundary layer) vs the classical SMC with sign
    switching, both with each robot's default gains, on the default task (PUMA from 0.1 rad off the reference),
    with the exact model and with 20% heavier links. Chattering index: Σ_joints chattering_rate (N·m/s); RMS over
    all joints. smc-cf must chatter ≤ 1/5 as much, with an RMS error no more than 20% above smc's."""
    model = load_model(robot)
    q0, reference = _scenario(robot)
    if robot == "puma560":
        q0 = q0 + 0.1
    plant = _uncertain_plant(robot, mass_factor)
    result = {}
    for name in ("smc", "smc-cf"):
        ctrl = make_controller(name, model)
        t, e, tau, _ = _simulate(robot, ctrl, reference, q0, 3.0, plant_model=plant)
        result[name] = (rms_error_overall(e), chattering_rate(t, tau).sum())
    (rms_smc, chat_smc), (rms_cf, chat_cf) = result["smc"], result["smc-cf"]
    assert chat_smc > 1e3  # sign switching does chatter (kN·m/s)
    assert chat_cf <= chat_smc / 5, result
    assert rms_cf <= 1.2 * rms_smc, result


def test_smc_surfaces_converge_with_exact_model():
    """Every sliding surface and both switching functions drive the PUMA to its reference with the exact model."""
    model = load_model("puma560")
    q_set = np.array([0.2, -0.3, 0.4, 0.1, -0.1, 0.2])
    hold = (q_set, np.zeros(6), np.zeros(6))
    for surface in ("pd", "pi", "pid"):
        for switching in ("sign", "sat"):
            ctrl = SlidingModeController(model, lam=5.0, k=[10, 20, 10, 2, 2, 2], surface=surface,
                                         switching=switching, phi=0.05)
            _, e, _, _ = _simulate("puma560", ctrl, lambda t: hold, np.zeros(6), 3.0)
            assert np.abs(e[-1]).max() < 0.01, (surface, switching, e[-1])


# ------------------------------------------------------------------------------------------ fuzzy hybrid
def _noise_run(robot: str, seconds: float = 20.0, **gains):
    """fuzzy-hybrid under seed 001/003's 40% band-limited noise (σ = 0.4 × torque limit, held 0.1 s), armbench's
    BandLimitedNoise class on the analytic plant; returns max |θ| per joint over the run, max |S| per joint, and
    whether the state stayed finite and bounded. The plant uses semi-implicit Euler (PyBullet's scheme) to keep
    the 20 s runs short; boundedness does not depend on the integrator's order."""
    model = load_model(robot)
    ctrl = make_controller("fuzzy-hybrid", model, **gains)
    noise = make_disturbance({"name": "band-limited-noise", "level": 0.4})
    ctx = DisturbanceContext(robot, "analytic", 6, DT, model.limits.torque.copy(), lambda q: np.zeros((6, 6)),
                             model.params)
    noise.reset(np.random.default_rng(4), ctx)
    q0, reference = _scenario(robot)
    theta_max, s_max = np.zeros(6), np.zeros(6)

    def record(c):
        np.maximum(theta_max, np.abs(c.theta).max(axis=(0, 2, 3)), out=theta_max)
        np.maximum(s_max, np.abs(c.s), out=s_max)

    t, e, tau, _ = _simulate(robot, ctrl, reference, q0, seconds, disturbance=noise.torque, record=record,
                             integrator="semi-implicit-euler")
    ok = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(tau)) and np.abs(e).max() < 10.0)
    return ctrl, theta_max, s_max, ok


@pytest.mark.parametrize("robot", ROBOTS)
def test_fuzzy_hybrid_weights_stay_within_projection_bound_under_40pct_noise(robot):
    ctrl, theta_max, _, ok = _noise_run(robot)
    assert ok
    assert np.all(theta_max <= ctrl.theta_max + 1e-12), (theta_max, ctrl.theta_max)


def test_fuzzy_hybrid_leakage_alone_bounds_weights_and_plain_law_drifts():
    """σ-modification without projection: θ̇ = Γ(S ε − σ θ) with Γσ Δt ≤ 1 keeps |θ_j| ≤ sup|S_j| / σ_j (ε ∈ [0, 1]).
    The plain law of eq 68 (no projection, no leakage) under the same noise drifts beyond the default projection
    bound, so the bounding is what keeps the weights bounded."""
    robot = "puma560"
    unbounded = 1e9
    sigma = 0.5
    ctrl, theta_leak, s_max, ok = _noise_run(robot, theta_max=unbounded, sigma=sigma)
    assert ok
    assert np.all(ctrl.gamma * sigma * DT <= 1.0)
    assert np.all(theta_leak <= s_max / sigma), (theta_leak, s_max / sigma)
    _, theta_plain, _, _ = _noise_run(robot, 10.0, theta_max=unbounded, sigma=0.0)
    bound = default_gains(robot, "fuzzy-hybrid")["theta_max"]
    assert np.any(theta_plain > np.asarray(bound)), (theta_plain, bound)


def test_fuzzy_basis_functions_are_a_partition_of_unity():
    ctrl = make_controller("fuzzy-hybrid", load_model("prob"))
    rng = np.random.default_rng(0)
    for scale in (0.1, 1.0, 100.0, 1e6):  # far outside the centres too: no 0/0
        z = rng.normal(scale=scale, size=(4, 6))
        eps = ctrl.basis(z)
        assert eps.shape == (3, 6, 3, 3) and np.all(eps >= 0)
        np.testing.assert_allclose(eps.sum(axis=(2, 3)), 1.0, rtol=1e-12)


# ------------------------------------------------------------------------------------------ policies in the envs
@pytest.mark.parametrize("env_id", [spec.env_id for spec in ROBOTS.values()])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_drives_both_envs_as_a_policy(env_id, name):
    env = gym.make(env_id, episode_seconds=0.2)  # default backend: PyBullet plant, seed nominal model
    policy = ControllerPolicy(make_controller(name, load_model(robot_of_env_id(env_id))), env)
    for episode in range(2):
        obs, _ = env.reset(seed=episode)
        done, steps = False, 0
        while not done:
            action = policy(obs)
            assert action.shape == env.action_space.shape and action.dtype == np.float32
            assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
            obs, _, terminated, truncated, info = env.step(action)
            assert not info["diverged"]
            done, steps = terminated or truncated, steps + 1
        assert steps == 200
        assert np.abs(info["tracking_error"]).max() < 0.7  # it tracks (P-Rob starts 0.5 rad off)
    env.close()


def test_policy_with_locked_joints_expands_the_active_joints():
    """Seed 001's set-up: joints 1–3 active; the locked joints keep their start pose."""
    env = gym.make("armbench/Puma560-v0", backend="analytic", active_joints=(0, 1, 2), episode_seconds=0.5,
                   reference="step", q_final=[0.3, -0.3, 0.3, 0.0, 0.0, 0.0])
    ctrl = make_controller("ctc-pid", load_model("puma560"))
    policy = ControllerPolicy(ctrl, env)
    obs, _ = env.reset(seed=0)
    while True:
        action = policy(obs)
        assert action.shape == (3,)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    q = env.unwrapped.measured_state[0]
    np.testing.assert_array_equal(q[3:], np.zeros(3))
    assert np.abs(info["tracking_error"][:3]).max() < 0.05
    env.close()


def test_policy_needs_the_state_and_reference_terms():
    env = gym.make("armbench/PRob-v0", backend="analytic", observation=("q", "qd", "e"))
    with pytest.raises(ValueError, match=r"lacks term\(s\) \['q_ref', 'qd_ref', 'qdd_ref'\]"):
        ControllerPolicy(make_controller("pd", load_model("prob")), env)
    env.close()


def test_policy_resets_the_controller_at_each_episode():
    env = gym.make("armbench/PRob-v0", backend="analytic", episode_seconds=0.05)
    ctrl = make_controller("pid", load_model("prob"))
    policy = ControllerPolicy(ctrl, env)
    integrals = []
    for seed in (0, 0):
        obs, _ = env.reset(seed=seed)
        first = True
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if first:
                np.testing.assert_array_equal(ctrl.integral, np.zeros(6))  # the first call did not integrate
                first = False
            if terminated or truncated:
                break
        integrals.append(ctrl.integral.copy())
    np.testing.assert_array_equal(integrals[0], integrals[1])  # same episode twice: the state was reset
    env.close()


@pytest.mark.parametrize("env_id", [spec.env_id for spec in ROBOTS.values()])
def test_attached_controller_runs_at_every_physics_substep(env_id):
    """The residual agents' base: attached as the env's sub-step controller with a zero action, the controller alone
    tracks."""
    robot = robot_of_env_id(env_id)
    env = gym.make(env_id, backend="analytic", control_dt=0.01, episode_seconds=1.0)
    ctrl = make_controller("ctc-pd" if robot == "puma560" else "dob-ismc", load_model(robot))
    calls = []
    inner = ctrl.compute
    ctrl.compute = lambda t, q, qd, ref: calls.append(t) or inner(t, q, qd, ref)  # count the calls
    attach_controller(ctrl, env)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(2):
        calls.clear()
        env.reset(seed=0)
        while True:
            _, _, terminated, truncated, info = env.step(zero)
            assert np.all(np.isfinite(info["commanded_torque"]))
            if terminated or truncated:
                break
        assert len(calls) == 1000  # 100 control steps × 10 physics sub-steps
        np.testing.assert_allclose(np.diff(calls), 1e-3, atol=1e-12)
        assert np.abs(info["tracking_error"]).max() < 0.05
    env.close()


# ------------------------------------------------------------------------------------------ time and state
def test_state_is_integrated_with_the_time_between_calls_and_reset():
    model = load_model("puma560")
    pid = PIDController(model, kp=0.0, kv=0.0, ki=1.0)
    ref = (np.full(6, 0.5), np.zeros(6), np.zeros(6))
    q, qd = np.zeros(6), np.zeros(6)
    np.testing.assert_array_equal(pid.compute(3.0, q, qd, ref), np.zeros(6))  # first call: no integration
    np.testing.assert_allclose(pid.compute(3.01, q, qd, ref), np.full(6, 0.5 * 0.01))
    np.testing.assert_allclose(pid.compute(3.03, q, qd, ref), np.full(6, 0.5 * 0.03))
    with pytest.raises(ValueError, match="earlier than the previous call"):
        pid.compute(3.0, q, qd, ref)
    pid.reset()
    np.testing.assert_array_equal(pid.compute(0.0, q, qd, ref), np.zeros(6))


def test_gravity_compensation_is_off_by_default_and_adds_the_nominal_gravity():
    model = load_model("puma560")
    q = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    ref = (q, np.zeros(6), np.zeros(6))
    assert not make_controller("pd", model).gravity_compensation
    tau = make_controller("pd", model, gravity_compensation=True).compute(0.0, q, np.zeros(6), ref)
    np.testing.assert_allclose(tau, model.gravity(q))


def test_fuzzy_reference_coriolis_form_matches_slotine_li():
    """coriolis="reference": with zero weights the law is M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + K_D S + W sw(S)."""
    model = load_model("puma560")
    ctrl = FuzzyHybridController(model, lam=3.0, kd=2.0, w=0.0, gamma1=0.0, gamma2=0.0, gamma3=0.0,
                                 theta_max=1.0, coriolis="reference")
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=6), rng.normal(size=6)
    q_d, qd_d, qdd_d = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
    e, ed = q_d - q, qd_d - qd
    expected = (model.mass_matrix(q) @ (qdd_d + 3.0 * ed) + model.coriolis(q, qd) @ (qd_d + 3.0 * e)
                + model.gravity(q) + 2.0 * (ed + 3.0 * e))
    np.testing.assert_allclose(ctrl.compute(0.0, q, qd, (q_d, qd_d, qdd_d)), expected, rtol=1e-12)


# ------------------------------------------------------------------------------------------ names and gains
def test_unknown_controller_lists_the_accepted_names():
    with pytest.raises(ValueError, match=r"unknown controller 'lqr'; accepted: \['pd', 'pid', 'ctc-pd'"):
        make_controller("lqr", load_model("puma560"))


def test_unknown_gain_lists_the_accepted_gains():
    message = r"unknown gain\(s\) \['ki'\] for controller 'ctc-pd'; accepted: \['kp', 'kv'\]"
    with pytest.raises(ValueError, match=message):
        make_controller("ctc-pd", load_model("puma560"), ki=3.0)
    with pytest.raises(ValueError, match=r"unknown gain\(s\) \['k'\] for controller 'smc-cf'; accepted: \['lam', 'ka'"):
        make_controller("smc-cf", load_model("prob"), k=3.0)


@pytest.mark.parametrize(
    ("name", "gains", "message"),
    [
        ("pd", {"kp": -1.0}, r"gain 'kp' must be a real number or 6 per-joint real numbers >= 0 \(N·m/rad\)"),
        ("pid", {"ki": [1.0, 2.0]}, r"gain 'ki' must be .* got an array of shape \(2,\)"),
        ("ctc-pid", {"kv": float("nan")}, r"gain 'kv' must be finite"),
        ("ctc-pd", {"kp": "high"}, r"gain 'kp' must be .* got str 'high'"),
        ("smc", {"lam": 0.0}, r"gain 'lam' must be a real number or 6 per-joint real numbers > 0 \(1/s\)"),
        ("smc", {"surface": "pdd"}, r"unknown surface 'pdd'; accepted: \['pd', 'pi', 'pid'\]"),
        ("smc-cf", {"switching": "tanh"}, r"unknown switching 'tanh'; accepted: \['sign', 'sat'\]"),
        ("smc-cf", {"phi": 0.0}, r"gain 'phi' must be .* > 0"),
        ("fuzzy-hybrid", {"theta_max": 0.0}, r"gain 'theta_max' must be .* > 0 \(N·m\)"),
        ("fuzzy-hybrid", {"coriolis": "exact"}, r"unknown coriolis 'exact'; accepted: \['measured', 'reference'\]"),
        ("dob-ismc", {"omega_o": -5.0}, r"gain 'omega_o' must be .* > 0 \(rad/s\)"),
        ("dob-ismc", {"observer_pose": [0.0, 1.0]}, r"observer_pose must be 6 finite joint angles"),
        ("pd", {"gravity_compensation": "yes"}, r"gravity_compensation must be True or False"),
    ],
)
def test_bad_gains_raise_value_error_saying_what_is_accepted(name, gains, message):
    with pytest.raises(ValueError, match=message):
        make_controller(name, load_model("puma560"), **gains)


def test_model_must_be_a_robot_model():
    with pytest.raises(ValueError, match="model must be a RobotModel"):
        make_controller("pd", "puma560")


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_default_gain_set_builds_and_is_per_joint(robot):
    model = load_model(robot)
    for name in CONTROLLERS:
        gains = default_gains(robot, name)
        assert set(gains) == set(accepted_gains(name)), name  # gains.yaml gives every gain of every controller
        ctrl = make_controller(name, model)
        tau = ctrl.compute(0.0, np.zeros(6), np.zeros(6), (np.full(6, 0.1), np.zeros(6), np.zeros(6)))
        assert tau.shape == (6,) and np.all(np.isfinite(tau))


def test_seed_gains_in_the_defaults():
    assert default_gains("puma560", "ctc-pd") == {"kp": 30.0, "kv": 4.0}  # seed 001 Tables 5-6
    assert default_gains("puma560", "ctc-pid") == {"kp": 70.0, "kv": 15.0, "ki": 75.0}  # seed 001 Table 3
    cf = default_gains("puma560", "smc-cf")
    assert cf["kb"] == 60.0 and cf["kb"] * cf["lam"] == pytest.approx(250.0)  # seed 000: Kv = 60, Kp = 250
    for robot in ROBOTS:
        dob = default_gains(robot, "dob-ismc")
        assert (dob["mu"], dob["c"], dob["k"], dob["zeta"]) == (10.0, 8.0, 5.0, 6.0)  # seed 002 Section IV
    ismc = make_controller("dob-ismc", load_model("prob"))
    assert isinstance(ismc, DOBIntegralSMC) and np.all(ismc.mu == 10.0)


@pytest.mark.parametrize("source", ["urdf", "seed"])
@pytest.mark.parametrize("ki", [0.0, 75.0])
def test_ctc_fast_path_gives_the_general_path_bits(source, ki):
    """float64 arrays take the compiled outer loop (and, on the generated URDF model, M and h in place); a list
    reference takes the general route: both give the same torque and integral, bit for bit."""
    model = load_model("puma560", source)
    fast, general = (ComputedTorqueController(model, kp=70.0, kv=15.0, ki=ki) for _ in range(2))
    rng = np.random.default_rng(8)
    for i in range(200):
        q, qd = rng.uniform(-2.0, 2.0, 6), rng.normal(0.0, 2.0, 6)
        ref = (rng.uniform(-2.0, 2.0, 6), rng.normal(0.0, 2.0, 6), rng.normal(0.0, 10.0, 6))
        t = i * 1e-3
        got, want = fast.compute(t, q, qd, ref), general.compute(t, q, qd, list(ref))
        assert got.tobytes() == want.tobytes()
        assert fast.integral.tobytes() == general.integral.tobytes()
    with pytest.raises(ValueError, match="q_d is not finite"):
        fast.compute(1.0, q, qd, (np.full(6, np.nan), ref[1], ref[2]))
