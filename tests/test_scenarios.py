"""The named scenarios (armbench.core.scenarios; envs: armbench.envs.scenarios) and the episode recorder."""

from __future__ import annotations

import numpy as np
import pytest
from armbench.baselines import attach_controller, make_controller
from armbench.core.episodes import record_episode
from armbench.core.robots import ROBOTS
from armbench.core.scenarios import EPISODE_SECONDS, SCENARIOS, scenario_names
from armbench.envs.dynamics import load_model
from armbench.envs.scenarios import make_scenario_env, reference_torque_rms, scenario_disturbances


def test_the_issue_s_scenarios_are_all_there():
    assert set(SCENARIOS) == {"nominal", "constant", "time-varying", "noise40", "uncertainty", "payload",
                              "sensor-noise", "realistic"}


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("name", [*SCENARIOS, "uncertainty+payload"])
def test_every_scenario_builds_and_steps_on_both_plants(robot, name):
    for backend in ("analytic", "pybullet"):
        env = make_scenario_env(robot, name, backend=backend, control_dt=0.01)
        obs, info = env.reset(seed=7)
        for _ in range(5):
            obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert np.all(np.isfinite(obs)) and not terminated
        env.close()


def test_joined_names_are_the_union_and_unknown_parts_are_named():
    joined = scenario_disturbances("puma560", "uncertainty+payload")
    assert joined == scenario_disturbances("puma560", "uncertainty") + scenario_disturbances("puma560", "payload")
    assert scenario_names("nominal") == ["nominal"]
    with pytest.raises(ValueError, match="'windy'.*accepted"):
        scenario_names("payload+windy")
    with pytest.raises(ValueError, match="unknown robot"):
        scenario_disturbances("kuka", "nominal")


def test_noise40_is_forty_percent_of_the_reference_torque_rms():
    spec = scenario_disturbances("puma560", "noise40")[0]
    assert spec["level"] == 0.4 and spec["joints"] == [0, 1, 2]
    np.testing.assert_allclose(spec["amplitude"], reference_torque_rms("puma560")[:3], atol=1e-4)
    # the PUMA's joint 2 holds the upper arm against gravity: its reference torque dominates
    rms = reference_torque_rms("puma560")
    assert rms[1] == rms.max() and rms[1] > 10.0


def test_reference_torque_rms_is_the_inverse_dynamics_of_the_reference():
    """Independent check: a controller tracking the reference on the nominal plant needs about that torque.

    (The PUMA starts at rest on its reference; the P-Rob starts 0.5 rad off seed 002's sine, so its transient would
    dominate the controller's torque.)"""
    env = make_scenario_env("puma560", "nominal", backend="analytic", control_dt=0.01)
    attach_controller(make_controller("ctc-pd", load_model("puma560"), kp=400.0, kv=40.0), env)
    rec = record_episode(env, None, seed=0)
    env.close()
    measured = np.sqrt(np.mean(rec.tau**2, axis=0))
    np.testing.assert_allclose(measured, reference_torque_rms("puma560"), rtol=0.02, atol=0.005)


def test_same_seed_same_episode_and_the_draws_differ_between_seeds():
    def run(seed):
        env = make_scenario_env("puma560", "realistic", backend="pybullet", control_dt=0.01)
        attach_controller(make_controller("ctc-pd", load_model("puma560")), env)
        rec = record_episode(env, None, seed=seed)
        env.close()
        return rec

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.allclose(a.q, c.q)


def test_record_episode_samples_every_physics_step_with_the_true_state():
    env = make_scenario_env("puma560", "sensor-noise", backend="analytic", control_dt=0.01)
    attach_controller(make_controller("ctc-pd", load_model("puma560")), env)
    rec = record_episode(env, None, seed=1)
    n_steps = int(round(EPISODE_SECONDS / 1e-3))
    assert rec.t.shape == (n_steps,) and rec.q.shape == rec.q_ref.shape == rec.tau.shape == (n_steps, 6)
    np.testing.assert_allclose(np.diff(rec.t), 1e-3, atol=1e-12)
    # the state recorded is the plant's, not the noisy measurement: it is smooth (sensor noise σ = 1 mrad would
    # make the second difference ~1e-3 rad)
    assert np.max(np.abs(np.diff(rec.q, 2, axis=0))) < 1e-4
    # the torque applied equals the commanded one when no torque disturbance acts
    np.testing.assert_allclose(rec.tau_applied, rec.tau)
    env.close()


def test_record_episode_accepts_a_policy_and_rejects_foreign_envs():
    env = make_scenario_env("prob", "constant", backend="analytic", control_dt=0.01)
    rec = record_episode(env, lambda obs: np.full(6, 0.01, np.float32), seed=0)
    limit = load_model("prob").limits.torque
    np.testing.assert_allclose(rec.tau, np.broadcast_to(0.01 * limit, rec.tau.shape), rtol=1e-6)
    np.testing.assert_allclose(rec.tau_applied - rec.tau, 3.0)  # the constant 3 N·m disturbance
    env.close()

    import gymnasium as gym

    with pytest.raises(ValueError, match="armbench TrackingEnv"):
        record_episode(gym.make("Pendulum-v1"), None, seed=0)
