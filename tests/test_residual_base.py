"""The residual agents start as their base: zero action = base, untrained policy = base on every scenario, base-only
warm-up, critic burn-in, the precision reward and observation, the training mixture, the best-model selection.

Everything runs on the PyBullet plant with short episodes (``episode_seconds``) to stay fast.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from armbench.agents import TrainConfig, train
from armbench.agents.config import DEFAULT_TRAIN_SCENARIO, HELD_OUT_SCENARIOS, draw_scenario, mixture_parts
from armbench.agents.evaluation import Selection, SelectionResult
from armbench.agents.residual import OBSERVATION_SCALES, make_residual_env, tracking_cost
from armbench.agents.training import ScenarioMixture, build_model, make_env
from armbench.core.episodes import record_episode
from armbench.envs.scenarios import SCENARIOS
from stable_baselines3.common.callbacks import BaseCallback

SHORT = 0.3  # s: 30 agent steps
#: a different base per algorithm: one without internal state, one with a sliding variable, one with an observer
BASES = {"sac": "ctc-pd", "td3": "smc", "ppo": "dob-ismc"}


def _base_env(robot: str, scenario: str, base: str):
    from armbench.baselines import attach_controller, make_controller
    from armbench.envs.scenarios import make_scenario_env

    env = make_scenario_env(robot, scenario, control_dt=0.01, episode_seconds=SHORT)
    attach_controller(make_controller(base, env.unwrapped.controller_model()), env)
    return env


def _untrained(cfg: TrainConfig):
    """The model training would start from (build_model on the run's VecNormalize set-up), and its act()."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: make_env(cfg, scenario="nominal", episode_seconds=SHORT)]),
                        norm_obs=cfg.observation == "raw", norm_reward=False)
    model = build_model(cfg, venv)

    def act(obs):
        return model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]

    return model, venv, act


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_untrained_agent_is_its_base_on_every_scenario(algo):
    robot = "puma560" if algo != "ppo" else "prob"
    cfg = TrainConfig(robot=robot, base=BASES[algo], algo=algo, timesteps=1000)
    model, venv, act = _untrained(cfg)
    obs = np.random.default_rng(0).normal(0, 3, (200, venv.observation_space.shape[0])).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], 0.0)  # exactly, on any input
    if algo == "sac":  # the log-std head gives log σ = init_log_std whatever the input
        import torch

        with torch.no_grad():
            _, log_std, _ = model.actor.get_action_dist_params(torch.as_tensor(obs))
        np.testing.assert_array_equal(log_std.numpy(), -3.0)
    if algo == "ppo":
        np.testing.assert_array_equal(model.policy.log_std.detach().numpy(), -3.0)
    for scenario in SCENARIOS:
        agent_env = make_env(cfg, scenario=scenario, episode_seconds=SHORT)
        base_env = _base_env(robot, scenario, BASES[algo])
        rec_a = record_episode(agent_env, act, seed=95_000)
        rec_b = record_episode(base_env, None, seed=95_000)
        rms_a, rms_b = np.sqrt(np.mean(rec_a.e**2)), np.sqrt(np.mean(rec_b.e**2))
        assert rms_b > 0 and abs(rms_a / rms_b - 1) <= 0.01, (scenario, rms_a, rms_b)
        np.testing.assert_array_equal(rec_a.tau, rec_b.tau, err_msg=scenario)  # in fact bit for bit
        agent_env.close()
        base_env.close()
    venv.close()


def test_reset_observation_carries_the_base_torque():
    env = make_residual_env("prob", "nominal", "smc", episode_seconds=SHORT)  # sine reference: S(0) ≠ 0
    terms = env.observation_terms
    assert terms[-2:] == ("tau_base", "s") and "phase" not in terms
    k = 6
    at = {t: slice(i * k, (i + 1) * k) for i, t in enumerate(terms)}
    obs, _ = env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(k))
    first = info["base_torque_steps"][0] / env.unwrapped.limits.torque  # the base's torque of the first physics step
    assert np.abs(first).max() > 0.05  # gravity and the reference's speed: not the zeros of a base yet to run
    np.testing.assert_allclose(obs[at["tau_base"]], first, rtol=1e-6)
    assert np.all(obs[at["s"]] != 0)
    env.close()


def test_scaled_observation_and_log_reward_resolve_sub_mrad_errors():
    env = make_residual_env("puma560", "nominal", "ctc-pd", episode_seconds=SHORT)
    at = {t: slice(i * 6, (i + 1) * 6) for i, t in enumerate(env.observation_terms)}
    env.reset(seed=2)
    for _ in range(25):
        obs, reward, _, _, info = env.step(np.zeros(6))
    e = info["tracking_error"]
    assert np.max(np.abs(e)) < 1e-3  # nominal under ctc-pd: sub-mrad
    np.testing.assert_allclose(obs[at["e"]], np.arcsinh(e / OBSERVATION_SCALES["e"]), rtol=1e-5, atol=1e-6)
    assert np.max(np.abs(obs[at["e"]])) > 0.3  # visible to the network
    assert reward == pytest.approx(-tracking_cost(e))  # zero action: no effort or rate cost
    env.close()
    # halving a 0.1 mrad error is worth ~1 per joint and step; under the quadratic cost −100‖e‖², ~1e-6
    assert tracking_cost(np.full(6, 1e-4)) - tracking_cost(np.full(6, 5e-5)) > 0.4
    costs = [tracking_cost(np.full(6, x)) for x in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)]
    assert all(b > a for a, b in zip(costs, costs[1:], strict=False))


@pytest.mark.parametrize("integral_time", [0.5, 0.0])
def test_gated_residual_vanishes_with_the_error(integral_time):
    env = make_residual_env("puma560", "nominal", "ctc-pd", episode_seconds=SHORT, gate_integral_time=integral_time)
    assert env.residual_mode == "gated"
    inner = env.unwrapped
    env.reset(seed=0)
    bound = env.alpha * inner.limits.torque
    a = np.linspace(-1.0, 1.0, 6)
    running = np.zeros(6)
    for _ in range(5):
        e = inner.reference(inner.time)[0] - inner.measured_state[0]  # what the agent observes
        running += e * inner.control_dt
        _, _, _, _, info = env.step(a)
        size = np.abs(e) + (np.abs(running) / integral_time if integral_time else 0.0)
        expected = a * bound * np.minimum(1.0, size / env.gate)
        np.testing.assert_allclose(info["residual_torque"], expected, rtol=1e-12, atol=1e-12)
        assert np.all(np.abs(info["residual_torque"]) < 0.01 * bound)  # ~0.03 mrad errors: far below the gate
        np.testing.assert_allclose(info["total_torque_steps"], np.clip(
            info["base_torque_steps"] + expected, -inner.limits.torque, inner.limits.torque))
    env.close()


def test_auto_gate_bounds_the_residual_gain_by_the_base_stiffness():
    """gate="auto": K of pd is its kp exactly; of ctc-pd M̂_jj(q0)·kp up to gravity; below the gate the residual's torque
    is at most κ K (|e| + |E|/T_i) whatever the action; under a constant disturbance the authority keeps
    growing after the error settled."""
    from armbench.agents.residual import GATE_STIFFNESS
    from armbench.baselines import default_gains

    pd = make_residual_env("puma560", "nominal", "pd", episode_seconds=SHORT)
    np.testing.assert_allclose(pd.base_stiffness(), default_gains("puma560", "pd")["kp"], rtol=1e-9)
    np.testing.assert_allclose(pd.gate, pd.alpha * pd.unwrapped.limits.torque / (GATE_STIFFNESS * pd.base_stiffness()))
    pd.close()
    env = make_residual_env("puma560", "constant", "ctc-pd", episode_seconds=1.0)
    inner = env.unwrapped
    m = inner.controller_model("plant").mass_matrix(inner.reference(0.0)[0])
    # M̂_jj·kp and the model's gravity gradient −∂ĝ_j/∂q_j (PUMA joints 2 and 3: +4 % and +24 %)
    np.testing.assert_allclose(env.base_stiffness(), np.diag(m) * default_gains("puma560", "ctc-pd")["kp"],
                               rtol=0.25)
    env.reset(seed=0)
    k, ti, running = env.base_stiffness(), env.gate_integral_time, np.zeros(6)
    rng = np.random.default_rng(0)
    for _ in range(80):  # ~86 mrad of error from the constant torque
        e = inner.reference(inner.time)[0] - inner.measured_state[0]
        running += e * inner.control_dt
        _, _, _, _, info = env.step(rng.choice([-1.0, 1.0], 6))
        below = info["residual_gate"] < 1.0
        gain_bound = GATE_STIFFNESS * k * (np.abs(e) + np.abs(running) / ti)
        assert np.all(np.abs(info["residual_torque"])[below] <= gain_bound[below] * (1 + 1e-12))
    env.reset(seed=0)
    seen = []
    for i in range(121):  # zero action: the error settles where ctc-pd leaves it, the authority keeps growing
        e = inner.reference(inner.time)[0] - inner.measured_state[0]
        _, _, _, _, info = env.step(np.zeros(6))
        if i in (60, 120):
            seen.append((np.abs(e), info["residual_gate"]))
    (e60, g60), (e120, g120) = seen
    assert np.all(e120 < e60) and np.all(g120 > 1.2 * g60), seen
    env.close()


def test_auto_gate_refuses_a_base_without_stiffness():
    class Null:
        def compute(self, t, q, qd, ref):
            return np.zeros(6)

        def reset(self):
            pass

    with pytest.raises(ValueError, match="no positive position stiffness"):
        make_residual_env("puma560", "nominal", Null(), episode_seconds=SHORT)


class Capture(BaseCallback):
    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.final = self.model


def _sac_run(tmp_path, name, **overrides):
    cfg = TrainConfig(robot="puma560", base="ctc-pd", algo="sac", scenario="uncertainty+payload", timesteps=300,
                      overrides=dict(learning_starts=150, batch_size=32, buffer_size=1000, eval_freq=10**9,
                                     checkpoint_freq=300, **overrides))
    cap = Capture()
    run = train(cfg, tmp_path / name, progress=False, callbacks=[cap])
    return run, cap.final


def test_warmup_is_the_base_and_the_burn_in_trains_the_critic_only(tmp_path):
    import torch
    from armbench.agents import load_agent

    run, model = _sac_run(tmp_path, "burn", critic_burn_in=10**6)
    actions = model.replay_buffer.actions[:150, 0]
    assert np.max(np.abs(actions)) < 0.3  # σ ≈ e^-3 around 0; SB3's uniform warm-up reaches ~1
    assert np.std(actions) > 0.01  # but it explores
    assert model.target_entropy == pytest.approx(6 * (0.5 * np.log(2 * np.pi * np.e) - 3.0))
    mu, log_std = model.actor.mu, model.actor.log_std
    assert torch.all(mu.weight == 0) and torch.all(mu.bias == 0)  # the actor did not move
    assert torch.all(log_std.weight == 0) and torch.all(log_std.bias == -3.0)
    critic = torch.cat([p.flatten() for p in model.critic.parameters()])
    target = torch.cat([p.flatten() for p in model.critic_target.parameters()])
    assert not torch.equal(critic, target)  # they start equal: the critic learnt
    best = load_agent(run / "best_model.zip")  # the fallback best: the untrained, base-equivalent policy
    assert best.vecnormalize.norm_obs is False
    obs = np.random.default_rng(1).normal(0, 2, (50, best.model.observation_space.shape[0])).astype(np.float32)
    np.testing.assert_array_equal(best.predict(obs)[0], 0.0)

    _, model = _sac_run(tmp_path, "random", warmup="random", critic_burn_in=0)
    assert np.max(np.abs(model.replay_buffer.actions[:150, 0])) > 0.9  # SB3's uniform warm-up
    assert torch.any(model.actor.mu.weight != 0)  # no burn-in: the actor learnt


def test_training_mixture_is_drawn_from_the_seed_and_holds_scenarios_out():
    parts = mixture_parts(DEFAULT_TRAIN_SCENARIO)
    assert not set(parts) & set(HELD_OUT_SCENARIOS)
    held_out_parts = {"time-varying", "noise40", "sensor-noise"}
    assert not any(set(p.split("+")) & held_out_parts for p in parts)
    draws = [draw_scenario(DEFAULT_TRAIN_SCENARIO, s) for s in range(2000)]
    assert draws == [draw_scenario(DEFAULT_TRAIN_SCENARIO, s) for s in range(2000)]
    counts = {p: draws.count(p) for p in parts}
    assert min(counts.values()) > 300, counts  # uniform: 400 each
    assert draw_scenario("noise40", 7) == "noise40"
    with pytest.raises(ValueError, match="unknown scenario 'storm'"):
        mixture_parts("nominal|storm")
    cfg = TrainConfig(robot="puma560", scenario="nominal|payload")
    env = make_env(cfg, episode_seconds=SHORT)
    assert isinstance(env, ScenarioMixture)
    for seed in range(6):
        _, info = env.reset(seed=seed)
        assert info["scenario"] == draw_scenario(cfg.scenario, seed)
        assert ("payload" in info["disturbance_parameters"]) == (info["scenario"] == "payload")
    env.close()


def test_selection_rejects_a_model_worse_than_its_base_on_nominal():
    cfg = TrainConfig(robot="puma560", base="ctc-pd", residual="torque", scenario="nominal|payload")
    sel = Selection(cfg, seeds=[90_000, 90_001], episode_seconds=SHORT)
    zero = sel.evaluate(lambda obs: np.zeros(6, dtype=np.float32))
    assert zero.scores == [0.0, 0.0] and zero.nominal_ratio == 1.0 and zero.accepted
    push = sel.evaluate(lambda obs: np.full(6, 0.5, dtype=np.float32))  # a constant 10% of the limits
    assert push.nominal_ratio > 1 and not push.accepted and push.score < 0
    sel.close()


def test_selection_callback_keeps_the_best_accepted_model(tmp_path):
    from armbench.agents.training import SelectionCallback

    results = iter([SelectionResult([0.5, 0.5], [30, 30], 1.2, False),  # better but worse on nominal: rejected
                    SelectionResult([0.2, 0.1], [30, 30], 0.9, True),   # accepted, better than the base
                    SelectionResult([0.05, 0.1], [30, 30], 1.0, True)])  # accepted, not better than the best

    class FakeSelection:
        def evaluate(self, act):
            return next(results)

    class FakeModel:
        num_timesteps = 0
        saved = 0

        class logger:
            @staticmethod
            def record(*args, **kwargs):
                pass

        def get_vec_normalize_env(self):
            return {"statistics": 1}

        def save(self, fh):
            FakeModel.saved += 1
            fh.write(b"model")

    (tmp_path / "eval").mkdir()
    cb = SelectionCallback(tmp_path, FakeSelection(), best_floor=0.0, deferred=contextlib.nullcontext)
    cb.init_callback(FakeModel())
    for steps in (100, 200, 300):
        FakeModel.num_timesteps = steps
        cb.on_step()
    assert FakeModel.saved == 1 and cb.best_mean_reward == pytest.approx(0.15)
    log = np.load(tmp_path / "eval" / "evaluations.npz")
    assert log["timesteps"].tolist() == [100, 200, 300] and log["accepted"].tolist() == [False, True, True]
    np.testing.assert_allclose(log["nominal_ratio"], [1.2, 0.9, 1.0])
    from armbench.agents.training import _evaluation_state

    assert _evaluation_state(tmp_path)["best_mean_reward"] == pytest.approx(0.15)  # what a resume restores
