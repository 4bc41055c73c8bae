"""The tracking environments: API checks, determinism, bad input, divergence, rendering, vectorisation."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import armbench  # noqa: F401  (registers the environments)

ENV_IDS = ["armbench/Puma560-v0", "armbench/PRob-v0"]
BACKENDS = ["pybullet", "analytic"]
SHORT = dict(episode_seconds=0.2, control_dt=0.01)


def _rollout(env, seed, steps, actions_seed=123):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(actions_seed)
    observations, infos = [obs], [info]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        observations.append(obs)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), infos


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("disturbed", [False, True], ids=["clean", "disturbed"])
def test_env_checkers_pass_without_warnings(env_id, backend, disturbed):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    disturbance = ["constant", {"name": "band-limited-noise", "std": 1.0}, {"name": "sensor-noise", "q_std": 1e-4,
                                                                          "qd_std": 1e-3}] if disturbed else None
    env = gym.make(env_id, backend=backend, disturbance=disturbance, **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_episode_different_seed_differs(env_id, backend):
    kwargs = dict(backend=backend, disturbance=[{"name": "band-limited-noise", "std": 2.0, "sample_time": 0.02},
                                                {"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2}], **SHORT)
    env = gym.make(env_id, **kwargs)
    obs_a, infos_a = _rollout(env, seed=7, steps=20)
    obs_b, infos_b = _rollout(env, seed=7, steps=20)
    np.testing.assert_array_equal(obs_a, obs_b)
    for ia, ib in zip(infos_a[1:], infos_b[1:], strict=True):
        np.testing.assert_array_equal(ia["applied_torque"], ib["applied_torque"])
        for k in ia["disturbances"]:
            np.testing.assert_array_equal(ia["disturbances"][k], ib["disturbances"][k])
    obs_c, _ = _rollout(env, seed=8, steps=20)
    assert not np.array_equal(obs_a, obs_c)
    env.close()


def test_episode_truncates_at_the_end_of_the_reference():
    env = gym.make("armbench/Puma560-v0", backend="analytic", episode_seconds=0.1, control_dt=0.01)
    env.reset(seed=0)
    for k in range(10):
        _, _, terminated, truncated, info = env.step(np.zeros(6))
        assert not terminated
        assert truncated == (k == 9)
    assert info["time"] == pytest.approx(0.1)


def test_bad_actions_raise_and_out_of_range_is_clipped_and_counted():
    env = gym.make("armbench/PRob-v0", backend="analytic", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))
    _, _, _, _, info = env.step(np.array([2.0, -3.0, 0.5, 0, 0, 0]))
    assert info["action_clipped"] == 2
    np.testing.assert_allclose(info["commanded_torque"][:2], [30.0, -60.0])  # the P-Rob's torque limits
    env.close()


def test_bad_construction_arguments_list_what_is_accepted():
    with pytest.raises(ValueError, match="accepted"):
        gym.make("armbench/Puma560-v0", backend="mujoco")
    with pytest.raises(ValueError, match="accepted"):
        gym.make("armbench/Puma560-v0", disturbance="earthquake")
    with pytest.raises(ValueError, match="accepted"):
        gym.make("armbench/Puma560-v0", observation=("q", "jerk"))
    with pytest.raises(ValueError, match="whole multiple"):
        gym.make("armbench/Puma560-v0", control_dt=0.0015)
    with pytest.raises(ValueError, match="active_joints"):
        gym.make("armbench/Puma560-v0", active_joints=(0, 7))


@pytest.mark.parametrize("backend", BACKENDS)
def test_divergence_terminates_with_finite_outputs(backend):
    env = gym.make("armbench/PRob-v0", backend=backend, divergence_speed_factor=0.5, episode_seconds=2.0,
                   control_dt=0.01)
    env.reset(seed=0)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(np.ones(6))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated:
            break
    assert terminated and info["diverged"] and not truncated
    env.close()


def test_locked_joints_stay_put_and_action_covers_active_joints():
    env = gym.make("armbench/Puma560-v0", backend="analytic", active_joints=(0, 1, 2), reference="step",
                   q_final=[0.3, -0.3, 0.3, 0.5, 0.5, 0.5], **SHORT)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (3,)
    assert obs.shape == (3 * 8,)
    for _ in range(10):
        _, _, _, _, info = env.step(np.full(3, 0.2))
    np.testing.assert_array_equal(info["tracking_error"][3:], 0.0)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_rgb_array_is_a_picture_of_the_arm(env_id, tmp_path):
    import matplotlib.image

    env = gym.make(env_id, backend="analytic", render_mode="rgb_array", render_width=160, render_height=120,
                   **SHORT)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 50  # shaded links, not a blank canvas
    background = np.median(frame.reshape(-1, 3), axis=0)
    arm_pixels = np.any(np.abs(frame.astype(int) - background) > 30, axis=-1).mean()
    assert 0.01 < arm_pixels < 0.9
    path = tmp_path / "frame.png"
    matplotlib.image.imsave(path, frame)
    assert matplotlib.image.imread(path).shape[:2] == (120, 160)
    env.close()


def test_gymnasium_vector_envs_sync_and_async():
    for cls in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        envs = cls([lambda: gym.make("armbench/PRob-v0", backend="analytic", **SHORT) for _ in range(2)])
        obs, _ = envs.reset(seed=3)
        assert obs.shape == (2, 48)
        obs, rewards, _, _, _ = envs.step(np.zeros((2, 6), dtype=np.float32))
        assert np.all(np.isfinite(rewards))
        envs.close()


def test_sb3_dummy_and_subproc_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    # "armbench:…" makes gym.make import armbench (and so register the envs) in the subprocesses as well
    for cls in (DummyVecEnv, SubprocVecEnv):
        venv = make_vec_env("armbench:armbench/Puma560-v0", n_envs=2, seed=0, vec_env_cls=cls,
                            env_kwargs=dict(backend="pybullet", **SHORT))
        obs = venv.reset()
        assert obs.shape == (2, 48)
        obs, rewards, dones, infos = venv.step(np.zeros((2, 6), dtype=np.float32))
        assert np.all(np.isfinite(rewards)) and "tracking_error" in infos[0]
        venv.close()


def test_the_controller_model_is_the_plants_own_unless_the_paper_is_asked_for():
    """``plant``: the URDF model on PyBullet (generated code, equal to the plant's own M to 1e-12 here), the
    analytic plant's model otherwise; ``paper``: the seed paper's closed form."""
    from armbench.envs.dynamics import controller_model
    from armbench.envs.dynamics.urdf_generated import GeneratedUrdfModel
    from armbench.envs.dynamics.urdf_model import UrdfRobotModel

    bullet = gym.make("armbench/PRob-v0", disable_env_checker=True).unwrapped
    analytic = gym.make("armbench/PRob-v0", backend="analytic", disable_env_checker=True).unwrapped
    analytic_urdf = gym.make("armbench/PRob-v0", backend="analytic", model_source="urdf",
                             disable_env_checker=True).unwrapped
    assert isinstance(bullet.controller_model(), GeneratedUrdfModel)
    assert isinstance(analytic_urdf.controller_model("plant"), GeneratedUrdfModel)
    for env in (bullet, analytic, analytic_urdf):
        assert env.controller_model("paper").source == "seed"
    assert analytic.controller_model().source == "seed"
    q = np.random.default_rng(0).uniform(-1, 1, 6)
    np.testing.assert_allclose(bullet.controller_model().mass_matrix(q), UrdfRobotModel("prob").mass_matrix(q),
                               rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="unknown controller model 'exact'"):
        bullet.controller_model("exact")
    with pytest.raises(ValueError, match="unknown backend"):
        controller_model("prob", "plant", backend="mujoco")
    for env in (bullet, analytic, analytic_urdf):
        env.close()


def test_analytic_integrator_option():
    """The semi-implicit Euler option steps the analytic plant differently from RK4; PyBullet refuses it."""
    ends = []
    for integrator in ("rk4", "semi-implicit-euler"):
        env = gym.make("armbench/Puma560-v0", backend="analytic", integrator=integrator, episode_seconds=0.05,
                       disable_env_checker=True)
        env.reset(seed=0)
        for _ in range(50):
            obs, *_ = env.step(np.full(6, 0.1, dtype=np.float32))
        ends.append(obs)
        env.close()
    assert not np.array_equal(ends[0], ends[1]) and np.allclose(ends[0], ends[1], atol=1e-3)
    with pytest.raises(ValueError, match="analytic backend's option"):
        gym.make("armbench/Puma560-v0", integrator="semi-implicit-euler", disable_env_checker=True)
    with pytest.raises(ValueError, match="unknown integrator"):
        gym.make("armbench/Puma560-v0", backend="analytic", integrator="euler", disable_env_checker=True)


@pytest.mark.parametrize("robot", ["puma560", "prob"])
@pytest.mark.parametrize("locked", [False, True])
def test_compiled_reference_is_the_references_own_bits(robot, locked):
    """The env's compiled evaluation of an affine reference (sine, quintic) gives the bytes of the reference's
    call (locks applied), at the physics times of an episode and at odd ones, the quintic's end included."""
    from armbench.envs.references import REFERENCE_NAMES

    for name in [r for r in ("sine", "quintic") if r in REFERENCE_NAMES]:
        active = (0, 2, 3, 4, 5) if locked else None  # joint 1 locked
        extra = {"q_final": [0.3, -0.2, 0.25, -0.1, 0.15, 0.05]} if name == "quintic" else {}
        env = gym.make(f"armbench/{'Puma560' if robot == 'puma560' else 'PRob'}-v0", reference=name,
                       backend="analytic", active_joints=active, check_reference_limits=False, **extra).unwrapped
        assert env._affine is not None
        times = [k * env.physics_dt for k in range(0, 6001, 7)] + [1e-9, 0.1234567, 2.0, 2.0 + 1e-12, 99.0]
        for t in times:
            fast = env._reference_at(float(t))
            env._ref_t = None
            expected = env.reference(float(t))
            for x, y in zip(fast, expected, strict=True):
                assert x.tobytes() == y.tobytes(), (name, t)
        env.close()


def _random_states(rng, count):
    """``count`` random (q, qd) float64 pairs of 6 joints (rad, rad/s), some of them fast."""
    return [(rng.uniform(-3.2, 3.2, 6), rng.normal(0.0, 3.0, 6) * rng.uniform(0.0, 5.0)) for _ in range(count)]


@pytest.mark.parametrize("robot", ["puma560", "prob"])
def test_mass_matrix_bias_into_is_mass_matrix_and_bias_bit_for_bit(robot):
    from armbench.envs.dynamics import load_model

    model = load_model(robot, "urdf")
    m, h = np.empty((1, 6, 6)), np.empty((1, 6))
    for q, qd in _random_states(np.random.default_rng(5), 300):
        model.mass_matrix_bias_into(q[None], qd[None], m, h)
        assert m[0].tobytes() == model.mass_matrix(q).tobytes()
        assert h[0].tobytes() == model.bias(q, qd).tobytes()


def test_fused_step_kernels_are_the_numpy_operations_bit_for_bit():
    """The compiled pieces of the step give the bits of the numpy lines they replace."""
    from armbench.envs.fused import (
        add_disturbance,
        add_noise,
        affine_reference,
        finish_step,
        finish_step_affine,
        friction_torque,
    )

    rng = np.random.default_rng(9)
    n = 6
    for _ in range(200):
        tau, added = rng.normal(0.0, 50.0, n), rng.normal(0.0, 5.0, n)
        added[0] = -0.0
        out = np.empty((3, n))
        add_disturbance(tau, added, out)
        for got, want in zip(out, (tau + added, np.add(added, 0.0), (tau + added) + np.zeros(n)), strict=True):
            assert got.tobytes() == want.tobytes()

        q, qd, z = rng.normal(size=n), rng.normal(size=n), rng.standard_normal((2, n))
        std = np.stack([rng.uniform(0.0, 1e-3, n), rng.uniform(0.0, 1e-2, n)])
        noisy = np.empty((2, n))
        add_noise(q, qd, std, z, noisy)
        noise = std * z
        assert noisy[0].tobytes() == (q + noise[0]).tobytes() and noisy[1].tobytes() == (qd + noise[1]).tobytes()

        b, c, inv_vs = rng.uniform(0.0, 2.0, n), rng.uniform(0.0, 3.0, n), rng.uniform(10.0, 200.0, n)
        smooth = np.tanh(qd * inv_vs)
        friction = np.empty(n)
        friction_torque(-b, qd, c, smooth, friction)
        assert friction.tobytes() == (-b * qd - c * smooth).tobytes()

        rows = rng.normal(size=(4, n))
        p, v, w = rng.normal(size=3)
        lock, q_lock = np.array([1, 4], dtype=np.intp), rng.normal(size=n)
        ie, a, prev = rng.normal(size=n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
        qm, qdm = q + 1e-3, qd - 1e-2
        terms, active = np.arange(8, dtype=np.intp), np.array([0, 2, 3, 5], dtype=np.intp)
        size = len(terms) * len(active)
        dt, low, high = np.full(n, 1e-3), np.full(size, -1.5), np.full(size, 1.5)
        weights = (100.0, 1e-3, 1e-2)
        ref, error, obs, ie_fused = np.empty((3, n)), np.empty(n), np.empty(size), ie.copy()
        consts = np.concatenate([dt, low, high, weights])
        reward = finish_step_affine(q, qm, qdm, ie_fused, a, prev, rows, p, v, w, lock, q_lock, consts, terms,
                                    active, ref, error, obs)
        ref_want, error_want, obs_want = np.empty((3, n)), np.empty(n), np.empty(size)
        affine_reference(rows[0], rows[1], rows[2], rows[3], p, v, w, lock, q_lock, ref_want)
        reward_want = finish_step(q, qm, qdm, ref_want[0], ref_want[1], ref_want[2], ie, dt, a, prev, *weights, terms,
                                  active, low, high, error_want, obs_want)
        assert np.float64(reward).tobytes() == np.float64(reward_want).tobytes()
        for got, want in ((ref, ref_want), (error, error_want), (obs, obs_want), (ie_fused, ie)):
            assert got.tobytes() == want.tobytes()


def test_disturbances_fast_paths_match_their_general_expressions():
    """JointFriction and SensorNoise give the same bits on float64 arrays (compiled) as on lists (numpy)."""
    from armbench.envs.disturbances import DisturbanceContext, JointFriction, SensorNoise
    from armbench.envs.dynamics import load_model

    model = load_model("puma560")
    ctx = DisturbanceContext("puma560", "pybullet", 6, 1e-3, model.limits.torque.copy(), lambda q: None,
                             model.params)
    friction = JointFriction(viscous=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], coulomb=0.7, velocity_scale=0.02)
    friction.reset(np.random.default_rng(0), ctx)
    fast_noise, slow_noise = SensorNoise(q_std=1e-3, qd_std=[1e-2] * 6), SensorNoise(q_std=1e-3, qd_std=[1e-2] * 6)
    fast_noise.reset(np.random.default_rng(3), ctx)
    slow_noise.reset(np.random.default_rng(3), ctx)
    for q, qd in _random_states(np.random.default_rng(4), 100):
        assert friction.torque(0.0, q, qd).tobytes() == friction.torque(0.0, q.tolist(), qd.tolist()).tobytes()
        got, want = fast_noise.measure(q, qd), slow_noise.measure(q.tolist(), qd.tolist())
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want, strict=True))
