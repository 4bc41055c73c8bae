"""The batched vector env (armbench.envs.vector_env), the batched control laws (armbench.baselines.batched) and the
SB3 adapter (armbench.agents.vec_env): registration, spaces, determinism, per-arm seeding, NEXT_STEP autoreset,
bit-for-bit equality of each arm with the single analytic URDF env, and finiteness under random actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from armbench.agents.vec_env import SB3VecEnv
from armbench.baselines import attach_controller, make_controller
from armbench.baselines.batched import batched_controller, batched_drive
from armbench.envs.dynamics import load_model
from armbench.envs.tracking_env import TrackingEnv
from armbench.envs.vector_env import TrackingVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st
from vector_helpers import random_actions, run_single_with_autoreset, run_vector

ROBOTS = ["puma560", "prob"]
ENV_IDS = {"puma560": "armbench/Puma560-v0", "prob": "armbench/PRob-v0"}
SHORT = {"episode_seconds": 0.02}  # 20 control steps of 1 ms
NOISY = [{"name": "sensor-noise"}, {"name": "band-limited-noise"}]


def _single(robot, **kw):
    return TrackingEnv(robot, backend="analytic", model_source="urdf", **kw)


@pytest.mark.parametrize("robot", ROBOTS)
def test_make_vec_returns_the_vector_env_with_the_single_spaces(robot):
    venv = gym.make_vec(ENV_IDS[robot], num_envs=3, vectorization_mode="vector_entry_point", **SHORT)
    single = _single(robot, **SHORT)
    assert isinstance(venv, TrackingVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space.shape == (3, *single.observation_space.shape)
    assert venv.action_space.shape == (3, *single.action_space.shape)
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs) and info["_time"].all()
    obs, reward, te, tr, info = venv.step(venv.action_space.sample())
    assert venv.observation_space.contains(obs)
    assert reward.shape == te.shape == tr.shape == (3,)
    assert info["tracking_error"].shape == (3, venv.n_dof) and info["_tracking_error"].all()


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("integrator", ["rk4", "semi-implicit-euler"])
def test_each_arm_is_the_single_env_bit_for_bit_through_autoreset(robot, integrator):
    """Arm i with reset(seed=s) is TrackingEnv(backend="analytic", model_source="urdf") with reset(seed=s + i),
    over two episodes (NEXT_STEP autoreset), with per-arm sensor and torque noise draws."""
    opts = {**SHORT, "integrator": integrator, "disturbance": NOISY}
    venv = TrackingVectorEnv(3, robot, **opts)
    actions = random_actions(45, 3, venv.single_action_space.shape[0])
    got = run_vector(venv, actions, seed=10)
    for i in range(3):
        ref = run_single_with_autoreset(_single(robot, **opts), actions[:, i], seed=10 + i)
        for key in got:
            np.testing.assert_array_equal(got[key][:, i], ref[key], err_msg=f"arm {i} {key}")
    assert not np.array_equal(got["obs"][:, 0], got["obs"][:, 1])  # the arms' draws differ


def test_parameter_uncertainty_draws_one_plant_per_arm():
    from armbench.envs.disturbances import Range

    opts = {**SHORT, "disturbance": {"name": "parameter-uncertainty", "mass_scale": Range(0.8, 1.2)}}
    venv = TrackingVectorEnv(2, "puma560", **opts)
    actions = random_actions(10, 2, 6)
    got = run_vector(venv, actions, seed=3)
    for i in range(2):
        ref = run_single_with_autoreset(_single("puma560", **opts), actions[:, i], seed=3 + i)
        np.testing.assert_array_equal(got["obs"][:, i], ref["obs"])
    assert not np.array_equal(got["obs"][-1, 0], got["obs"][-1, 1])  # two plants


def test_same_seed_same_bits_and_info_masks_on_autoreset():
    venv = TrackingVectorEnv(4, "prob", **SHORT, disturbance=NOISY)
    actions = random_actions(25, 4, 6, seed=1)
    a, b = run_vector(venv, actions, seed=7), run_vector(venv, actions, seed=7)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert a["truncated"][19].all() and not a["truncated"][20].any()  # 20 steps, then the reset step
    assert (a["reward"][20] == 0).all()
    venv.reset(seed=7)
    for step in actions[:20]:
        venv.step(step)
    obs, reward, te, tr, info = venv.step(actions[20])
    assert not info["_tracking_error"].any() and info["_time"].all() and (info["time"] == 0).all()
    assert info["_disturbance_parameters"].all()
    obs, reward, te, tr, info = venv.step(actions[21])
    assert info["_tracking_error"].all() and np.allclose(info["time"], 1e-3)


def test_reset_mask_resets_only_those_arms():
    venv = TrackingVectorEnv(3, "puma560", **SHORT)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.full((3, 6), 0.3, np.float32))
    mask = np.array([False, True, False])
    venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(venv.time, [0.005, 0.0, 0.005])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.zeros(3, dtype=bool)})


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", ["pd", "pid", "ctc-pd", "ctc-pid"])
def test_batched_laws_are_the_single_laws_row_by_row(robot, name):
    model = load_model(robot, source="urdf")
    n_arms, rng = 8, np.random.default_rng(5)
    batched = batched_controller(make_controller(name, model), n_arms)
    singles = [make_controller(name, model) for _ in range(n_arms)]
    for k in range(4):
        t = np.full(n_arms, 1e-3 * k)
        if k == 3:  # an arm reset midway restarts its clock and integral
            batched.reset(np.arange(n_arms) == 2)
            singles[2].reset()
        q, qd, q_d, qd_d, qdd_d = rng.normal(size=(5, n_arms, 6))
        got = batched.compute(t, q, qd, (q_d, qd_d, qdd_d))
        want = np.array([c.compute(float(t[i]), q[i], qd[i], (q_d[i], qd_d[i], qdd_d[i]))
                         for i, c in enumerate(singles)])
        np.testing.assert_array_equal(got, want)


def test_batched_form_refuses_a_controller_without_one():
    smc = make_controller("smc", load_model("puma560", source="urdf"))
    with pytest.raises(ValueError, match="no batched form"):
        batched_controller(smc, 4)


@pytest.mark.parametrize("robot", ROBOTS)
def test_ctc_drive_in_the_batch_is_the_single_env_drive(robot):
    venv = TrackingVectorEnv(2, robot, **SHORT)
    venv.set_substep_controller(batched_drive(make_controller("ctc-pd", load_model(robot, source="urdf")), venv))
    env = _single(robot, **SHORT)
    attach_controller(make_controller("ctc-pd", env.controller_model()), env)
    actions = random_actions(25, 2, 6, seed=2) * 0.05
    got = run_vector(venv, actions, seed=0)
    ref = run_single_with_autoreset(env, actions[:, 1], seed=1)
    for key in got:
        np.testing.assert_array_equal(got[key][:, 1], ref[key])


def test_refusals_name_the_alternative():
    with pytest.raises(ValueError, match="vectorization_mode='sync'"):
        TrackingVectorEnv(2, "puma560", disturbance={"name": "payload", "mass": 1.0})
    with pytest.raises(ValueError, match="locked joints"):
        TrackingVectorEnv(2, "puma560", active_joints=(0, 1, 2))
    with pytest.raises(ValueError, match="backend"):
        TrackingVectorEnv(2, "puma560", backend="pybullet")
    with pytest.raises(ValueError, match="num_envs"):
        TrackingVectorEnv(0, "puma560")
    with pytest.raises(ValueError, match="physics_dt"):  # the single env's own checks
        TrackingVectorEnv(2, "puma560", physics_dt=0)
    venv = TrackingVectorEnv(2, "puma560", **SHORT)
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 6), np.float32))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 6), np.nan))
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=-1)


def test_sb3_adapter_resets_at_once_and_trains():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecNormalize

    venv = gym.make_vec("armbench/Puma560-v0", num_envs=4, vectorization_mode="vector_entry_point", **SHORT)
    adapter = SB3VecEnv(venv)
    adapter.seed(3)
    obs = adapter.reset()
    assert obs.shape == (4, 48)
    for _ in range(19):
        adapter.step_async(np.zeros((4, 6), np.float32))
        _, _, dones, infos = adapter.step_wait()
        assert not dones.any()
    adapter.step_async(np.zeros((4, 6), np.float32))
    obs, rewards, dones, infos = adapter.step_wait()
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    assert all(info["terminal_observation"].shape == (48,) for info in infos)
    np.testing.assert_array_equal(obs, adapter.reset())  # the reset observations, at once
    wrapped = VecNormalize(VecCheckNan(adapter, raise_exception=True))
    model = PPO("MlpPolicy", wrapped, n_steps=512, batch_size=512, n_epochs=1, device="cpu", seed=0)
    model.learn(2048)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31), robot=st.sampled_from(ROBOTS), scale=st.floats(0.0, 5.0))
def test_random_actions_give_finite_values(seed, robot, scale):
    venv = TrackingVectorEnv(16, robot, episode_seconds=0.05)
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(60):
        obs, reward, te, tr, info = venv.step((scale * rng.uniform(-1, 1, (16, 6))).astype(np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        assert np.isfinite(info["tracking_error"]).all()
