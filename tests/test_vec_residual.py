"""The batched residual env (armbench.agents.vec_residual): arm i equals the single residual env on the analytic
URDF plant seeded s + i, bit for bit, through autoresets (nominal, a torque disturbance, sensor noise) and through
divergences; a zero action is the base alone; the SB3 adapter; the refusals."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from armbench.agents.residual import DIVERGED_ERROR, make_residual_env, tracking_cost
from armbench.agents.vec_env import MixtureVecEnv, SB3VecEnv, StaggeredStart
from armbench.agents.vec_residual import BATCHED_BASES, VecResidualWrapper, make_vec_residual_env
from armbench.baselines import make_controller
from armbench.baselines.batched import batched_drive
from armbench.envs.scenarios import scenario_env_kwargs
from armbench.envs.vector_env import TrackingVectorEnv
from stable_baselines3.common.vec_env import DummyVecEnv
from vector_helpers import random_actions, run_single_with_autoreset, run_vector

ROBOT = "puma560"
SHORT = {"episode_seconds": 0.05}  # 5 control steps of 10 ms: 12 steps cross two autoresets
N_ARMS, N_STEPS, SEED = 3, 12, 11
TAU_BASE = slice(48, 54)  # the τ_base columns of the PUMA's scaled observation (8 env terms × 6 joints first)


def _compare(scenario, n_steps=N_STEPS, **kw):
    venv = make_vec_residual_env(ROBOT, scenario, N_ARMS, **kw)
    actions = random_actions(n_steps, N_ARMS, venv.single_action_space.shape[0])
    vec = run_vector(venv, actions, SEED)
    venv.close()
    singles = []
    for i in range(N_ARMS):
        env = make_residual_env(ROBOT, scenario, backend="analytic", model_source="urdf", **kw)
        singles.append(run_single_with_autoreset(env, actions[:, i], SEED + i))
        env.close()
    return vec, singles


@pytest.mark.parametrize("scenario", ["nominal", "constant", "sensor-noise"])
def test_each_arm_is_the_single_residual_env_bit_for_bit(scenario):
    vec, singles = _compare(scenario, **SHORT)
    for i, single in enumerate(singles):
        assert single["truncated"].sum() == 2  # two episode ends, so two autoresets
        for key in single:
            np.testing.assert_array_equal(vec[key][:, i], single[key], err_msg=f"{scenario} arm {i} {key}")
    assert vec["obs"].dtype == np.float32 and vec["reward"].dtype == np.float64


def test_a_masked_reset_puts_the_arms_at_different_times():
    # arm 1 restarts at step 3 (its generator continued, as the single env's unseeded reset), so the arms' clocks
    # differ afterwards: the gate's reference and the reset torque are per arm
    venv = make_vec_residual_env(ROBOT, "constant", N_ARMS, **SHORT)
    actions = random_actions(N_STEPS, N_ARMS, 6, seed=2)
    mask = np.array([False, True, False])
    obs_v, _ = venv.reset(seed=SEED)
    vec, done = [obs_v], np.zeros(N_ARMS, dtype=bool)
    for j, a in enumerate(actions):
        if j == 3:
            obs_v, _ = venv.reset(options={"reset_mask": mask})
            vec.append(obs_v)
        obs_v, r, te, tr, _ = venv.step(a)
        vec.append(obs_v)
    venv.close()
    for i in range(N_ARMS):
        env = make_residual_env(ROBOT, "constant", backend="analytic", model_source="urdf", **SHORT)
        obs, _ = env.reset(seed=SEED + i)
        single, done = [obs], False
        for j, a in enumerate(actions[:, i]):
            if j == 3:
                if mask[i]:
                    obs, done = env.reset()[0], False
                single.append(obs)
            if done:
                obs, done = env.reset()[0], False
            else:
                obs, _, te, tr, _ = env.step(a)
                done = te or tr
            single.append(obs)
        env.close()
        np.testing.assert_array_equal(np.array(vec)[:, i], np.array(single), err_msg=f"arm {i}")


def test_divergence_is_charged_as_the_single_env_charges_it():
    # a tiny speed bound and the ungated residual make every episode diverge on its first step
    vec, singles = _compare("nominal", n_steps=6, residual="torque", divergence_speed_factor=0.01, **SHORT)
    for i, single in enumerate(singles):
        assert single["terminated"].sum() == 3
        for key in ("reward", "terminated", "truncated"):
            np.testing.assert_array_equal(vec[key][:, i], single[key])
        charge = 5 * tracking_cost(np.full(1, DIVERGED_ERROR))  # (remaining + 1) steps at the π/2 error
        assert np.all(single["reward"][single["terminated"]] < -charge)
        # every observation but the τ_base term of the diverging steps' (module docstring: the vector env keeps
        # calling the base on a diverged arm until the control period ends)
        ended = np.concatenate([[False], single["terminated"]])
        np.testing.assert_array_equal(vec["obs"][:, i][~ended], single["obs"][~ended])
        np.testing.assert_array_equal(vec["obs"][:, i][ended][:, :TAU_BASE.start],
                                      single["obs"][ended][:, :TAU_BASE.start])


def test_the_gate_and_spaces_are_the_single_envs():
    venv = make_vec_residual_env(ROBOT, "constant", 2, **SHORT)
    single = make_residual_env(ROBOT, "constant", backend="analytic", model_source="urdf", **SHORT)
    np.testing.assert_array_equal(venv.gate, single.gate)
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space.shape == (2, *single.observation_space.shape)
    assert venv.observation_terms == single.observation_terms
    assert venv.observation_terms[TAU_BASE.start // 6] == "tau_base"
    venv.close()
    single.close()


@pytest.mark.parametrize("base", ["ctc-pd", "pd"])
def test_zero_action_is_the_base_alone(base):
    n = 3
    venv = make_vec_residual_env(ROBOT, "constant", n, base=base, **SHORT)
    kwargs = scenario_env_kwargs(ROBOT, "constant", control_dt=0.01, **SHORT)
    kwargs.pop("robot")
    plain = TrackingVectorEnv(n, robot=ROBOT, **kwargs)
    plain.set_substep_controller(batched_drive(make_controller(base, plain.controller_model("plant")), plain))
    venv.reset(seed=SEED)
    plain.reset(seed=SEED)
    zero = np.zeros((n, venv.single_action_space.shape[0]), dtype=np.float32)
    for _ in range(N_STEPS):
        _, _, te, tr, info = venv.step(zero)
        _, _, pte, ptr, pinfo = plain.step(zero)
        np.testing.assert_array_equal(venv.unwrapped.state[0], plain.state[0])
        np.testing.assert_array_equal(venv.unwrapped.state[1], plain.state[1])
        for key in ("tracking_error", "commanded_torque", "applied_torque"):
            np.testing.assert_array_equal(info[key], pinfo[key])
        np.testing.assert_array_equal(te, pte)
        np.testing.assert_array_equal(tr, ptr)
        assert not np.any(info["residual_torque"])
    venv.close()
    plain.close()


def test_sb3_adapter_resets_finished_arms_at_once():
    venv = make_vec_residual_env(ROBOT, "nominal", 2, **SHORT)
    sb3 = SB3VecEnv(venv)
    sb3.seed(SEED)
    first = sb3.reset()
    assert first.shape == (2, venv.single_observation_space.shape[0]) and first.dtype == np.float32
    actions = random_actions(5, 2, 6, seed=1)
    for j, a in enumerate(actions):
        obs, reward, dones, infos = sb3.step(a)
        assert np.all(np.isfinite(reward))
        assert dones.all() == (j == 4)
    assert all(info["TimeLimit.truncated"] for info in infos)
    # nominal has no draws: the immediate reset observation is the first one (τ_base at the reset state included)
    np.testing.assert_array_equal(obs, first)
    single = make_residual_env(ROBOT, "nominal", backend="analytic", model_source="urdf", **SHORT)
    final = run_single_with_autoreset(single, actions[:, 0], SEED)["obs"][-1]
    np.testing.assert_array_equal(infos[0]["terminal_observation"], final)
    sb3.close()
    single.close()


def test_refusals():
    with pytest.raises(ValueError, match="no batched form.*ctc-pd"):
        make_vec_residual_env(ROBOT, "nominal", 2, base="smc", **SHORT)
    with pytest.raises(ValueError, match="no batched form"):
        make_vec_residual_env(ROBOT, "nominal", 2, base="none", **SHORT)
    with pytest.raises(ValueError, match="observation must be 'scaled'"):
        make_vec_residual_env(ROBOT, "nominal", 2, observation="raw", **SHORT)
    with pytest.raises(ValueError, match="reward must be one of"):
        make_vec_residual_env(ROBOT, "nominal", 2, reward="quadratic", **SHORT)
    with pytest.raises(ValueError, match="payload"):  # the vector env's own refusal
        make_vec_residual_env(ROBOT, "payload", 2, **SHORT)
    with pytest.raises(ValueError, match="TrackingVectorEnv"):
        VecResidualWrapper(make_residual_env(ROBOT, "nominal", backend="analytic", **SHORT))
    venv = make_vec_residual_env(ROBOT, "nominal", 2, **SHORT)
    venv.reset(seed=0)
    for bad in (np.zeros((2, 5)), np.full((2, 6), np.nan), "x"):
        with pytest.raises(ValueError, match="actions must be"):
            venv.step(bad)
    venv.close()
    assert set(BATCHED_BASES) == {"pd", "pid", "ctc-pd", "ctc-pid"}


def test_mixture_rows_are_their_own_envs():
    # two scenarios side by side: row i seeded s + i, each block stepping as its env alone
    def block(scenario, n):
        return SB3VecEnv(make_vec_residual_env(ROBOT, scenario, n, **SHORT))

    mix = MixtureVecEnv([block("sensor-noise", 2), block("constant", 1)])
    alone = [block("sensor-noise", 2), block("constant", 1)]
    assert mix.num_envs == 3 and mix.observation_space == alone[0].observation_space
    mix.seed(SEED)
    alone[0].seed(SEED)
    alone[1].seed(SEED + 2)
    np.testing.assert_array_equal(mix.reset(), np.concatenate([alone[0].reset(), alone[1].reset()]))
    for a in random_actions(7, 3, 6, seed=3):  # through one autoreset
        got = mix.step(a)
        want = [alone[0].step(a[:2]), alone[1].step(a[2:])]
        for j in range(3):
            np.testing.assert_array_equal(got[j], np.concatenate([w[j] for w in want]))
        assert [sorted(i) for i in got[3]] == [sorted(i) for w in want for i in w[3]]
    assert mix.get_attr("num_envs", [0, 2]) == [2, 1]
    mix.close()
    for e in alone:
        e.close()
    other = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    with pytest.raises(ValueError, match="the first's spaces"):
        MixtureVecEnv([block("nominal", 1), other])
    with pytest.raises(ValueError, match="non-empty list"):
        MixtureVecEnv([])


def test_relative_reward_is_the_log_reward_plus_the_bases_cost_at_that_step():
    rel = make_vec_residual_env(ROBOT, "sensor-noise", N_ARMS, reward="log-relative", baseline_arms=4, **SHORT)
    log = make_vec_residual_env(ROBOT, "sensor-noise", N_ARMS, **SHORT)
    b = rel._base_cost
    assert b.shape == (5,) and np.all(b > 0)
    actions = random_actions(N_STEPS, N_ARMS, 6, seed=4)
    got, want = run_vector(rel, actions, SEED), run_vector(log, actions, SEED)
    step = np.zeros(N_ARMS, dtype=int)
    for j in range(N_STEPS):  # the arms' step in their episode; the step after an end is a reset (reward 0)
        reset = want["terminated"][j - 1] | want["truncated"][j - 1] if j else np.zeros(N_ARMS, dtype=bool)
        step = np.where(reset, 0, step + 1)
        expected = np.where(reset, 0.0, want["reward"][j] + b[np.maximum(step, 1) - 1])
        np.testing.assert_array_equal(got["reward"][j], expected)
    np.testing.assert_array_equal(got["obs"], want["obs"])
    rel.close()
    log.close()
    # the base alone scores 0 at every step of a deterministic scenario
    base = make_vec_residual_env(ROBOT, "constant", 2, reward="log-relative", baseline_arms=2, **SHORT)
    run = run_vector(base, np.zeros((N_STEPS, 2, 6), dtype=np.float32), SEED)
    np.testing.assert_allclose(run["reward"], 0.0, atol=1e-12)
    base.close()
    venv = TrackingVectorEnv(2, robot=ROBOT, **SHORT)
    with pytest.raises(ValueError, match="needs base_cost"):
        VecResidualWrapper(venv, reward="log-relative", base_cost=np.zeros(4))
    with pytest.raises(ValueError, match="for reward 'log-relative' only"):
        VecResidualWrapper(venv, base_cost=np.zeros(5))
    with pytest.raises(ValueError, match="baseline_arms"):
        make_vec_residual_env(ROBOT, "nominal", 2, reward="log-relative", baseline_arms=0, **SHORT)
    venv.close()


def test_staggered_start_spreads_the_arms_over_the_episode():
    venv = make_vec_residual_env(ROBOT, "sensor-noise", 4, **SHORT)  # 5 control steps per episode
    staggered = StaggeredStart(SB3VecEnv(venv))
    staggered.seed(SEED)
    obs = staggered.reset()
    np.testing.assert_allclose(venv.unwrapped.time, np.array([0, 1, 2, 3]) * 0.01)
    assert obs.shape == (4, venv.single_observation_space.shape[0])
    staggered.close()
    with pytest.raises(ValueError, match="SB3VecEnv"):
        StaggeredStart(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))


def test_a_batched_training_run(tmp_path):
    from armbench.agents import TrainConfig, load_agent, train

    cfg = TrainConfig(robot=ROBOT, base="ctc-pd", algo="ppo", backend="batched", n_envs=4,
                      scenario="nominal|constant", reward="log-relative", timesteps=128,
                      overrides={"eval_freq": 128, "checkpoint_freq": 128, "n_steps": 16, "batch_size": 32})
    run = train(cfg, tmp_path / "run", progress=False)
    agent = load_agent(run)
    assert agent.config.backend == "batched" and agent.model.num_timesteps == 128
    env = agent.make_env("constant")  # the batch's own plant, the plain log reward
    assert env.unwrapped.backend_name == "analytic" and env.reward_mode == "log"
    action, _ = agent.predict(env.reset(seed=95000)[0], deterministic=True)
    assert action.shape == (6,) and np.all(np.isfinite(action))
    env.close()
    from armbench.agents.training import check_batched_scenarios

    default = TrainConfig(algo="ppo", backend="batched", n_envs=3)  # the batched default mixture runs batched
    assert default.scenario == "nominal|constant|uncertainty"
    check_batched_scenarios(default)
    with pytest.raises(ValueError, match="payload"):
        check_batched_scenarios(TrainConfig(algo="ppo", backend="batched", n_envs=2, scenario="nominal|payload"))
