"""Residual agents (armbench.agents): smoke trainings, save/load, resume, residual bound, bad inputs.

The trainings run on the PyBullet plant: the analytic backend integrates the seed model in numpy at ~45 agent steps
per second (10 physics steps each), PyBullet at ~1000, and the agents' code path is the same on both.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml
from armbench.agents import ResidualWrapper, TrainConfig, load_agent, train
from armbench.agents.residual import DIVERGED_ERROR, tracking_cost
from armbench.agents.training import EpisodeSeeds, TrainingInterrupted, latest_checkpoint, read_run_config
from armbench.core.seeds import AGENT_EVAL_SEEDS, TRAIN_SEED_END
from stable_baselines3.common.callbacks import BaseCallback

#: hyperparameters that keep a 2,000-step training to a few seconds (no periodic evaluation except where asked)
FAST = {
    "sac": dict(learning_starts=200, batch_size=64, eval_freq=10**9, checkpoint_freq=1000, buffer_size=5000),
    "td3": dict(learning_starts=200, batch_size=64, eval_freq=10**9, checkpoint_freq=1000, buffer_size=5000),
    "ppo": dict(n_steps=500, batch_size=100, n_epochs=2, eval_freq=10**9, checkpoint_freq=1000),
}
BASES = {"sac": "ctc-pd", "td3": "none", "ppo": "smc"}


class Capture(BaseCallback):
    """Keeps the in-memory model at the end of training."""

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.final = self.model


class StopAt(BaseCallback):
    """Raises KeyboardInterrupt (as Ctrl-C does) once ``steps`` timesteps are done."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = steps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.steps:
            raise KeyboardInterrupt
        return True


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One 2,000-step training per algorithm (SAC on ctc-pd, TD3 pure RL, PPO on smc): {algo: (run dir, model)}."""
    out = {}
    for algo, base in BASES.items():
        cfg = TrainConfig(robot="puma560", base=base, algo=algo, scenario="uncertainty+payload", timesteps=2000,
                          seed=0, overrides=FAST[algo])
        cap = Capture()
        run = train(cfg, tmp_path_factory.mktemp(algo), progress=False, callbacks=[cap])
        out[algo] = (run, cap.final)
    return out


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_smoke_training_writes_a_complete_run(runs, algo):
    run, model = runs[algo]
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "best_model.zip", "best_vecnormalize.pkl"):
        assert (run / name).is_file(), name
    assert latest_checkpoint(run)[0] >= 1000
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    saved = read_run_config(run)
    assert saved["config"]["algo"] == algo and saved["config"]["base"] == BASES[algo]
    assert saved["status"] == {"finished": True, "num_timesteps": model.num_timesteps}
    assert model.num_timesteps >= 2000
    assert saved["versions"]["stable_baselines3"] and saved["resolved"]["hyperparameters"]["timesteps"]
    if BASES[algo] != "none":
        assert saved["resolved"]["base_gains"]  # the base's gains are recorded


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_save_load_gives_identical_deterministic_actions(runs, algo):
    run, model = runs[algo]
    agent = load_agent(run)
    env = agent.make_env()
    norm = model.get_vec_normalize_env()
    obs, _ = env.reset(seed=95_000)
    for _ in range(50):
        expected, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
        action, _ = agent.predict(obs, deterministic=True)
        np.testing.assert_array_equal(action, expected[0])
        obs, *_ = env.step(action)
    env.close()


def test_interrupted_run_resumes_to_the_same_total(tmp_path, capsys):
    cfg = TrainConfig(robot="puma560", base="ctc-pd", algo="sac", timesteps=1200, seed=1,
                      overrides={**FAST["sac"], "checkpoint_freq": 400, "eval_freq": 600})
    run = tmp_path / "run"
    with pytest.raises(TrainingInterrupted, match="resume"):
        train(cfg, run, progress=False, callbacks=[StopAt(700)])
    steps, _ = latest_checkpoint(run)
    assert steps == 700  # the interrupt's own checkpoint, beyond the periodic one at 400
    assert (run / "checkpoints" / "rl_model_replay_buffer_700_steps.pkl").is_file()
    assert (run / "checkpoints" / "rl_model_700_steps.manifest.json").is_file()  # written last: the checkpoint is whole
    assert not (run / "model.zip").exists()
    with pytest.raises(ValueError, match="already holds a run"):
        train(cfg, run, progress=False)
    cap = Capture()
    train(cfg, run, resume=True, progress=False, callbacks=[cap])
    assert cap.final.num_timesteps == 1200
    # the buffer was restored, not restarted (the interrupt hit before its step's transition was stored: 1 less)
    assert cap.final.replay_buffer.size() == 1199
    assert read_run_config(run)["status"] == {"finished": True, "num_timesteps": 1200}
    log = np.load(run / "eval" / "evaluations.npz")  # the evaluation before the interrupt is kept
    assert log["timesteps"].tolist() == [600, 1200] and log["results"].shape == (2, len(AGENT_EVAL_SEEDS))
    assert (run / "best_model.zip").is_file() and (run / "best_vecnormalize.pkl").is_file()
    mtime = (run / "model.zip").stat().st_mtime_ns
    train(cfg, run, resume=True, progress=False)  # a finished run: nothing happens
    assert "already finished" in capsys.readouterr().out
    assert (run / "model.zip").stat().st_mtime_ns == mtime
    with pytest.raises(ValueError, match="differs from the saved one"):
        train(TrainConfig(**{**cfg.to_dict(), "seed": 2}), run, resume=True, progress=False)


@pytest.mark.parametrize("base, alpha", [("smc", 0.2), ("ctc-pd", 0.05), ("none", None)])
def test_residual_bound_holds_on_every_physics_step(base, alpha):
    from armbench.agents import make_residual_env

    env = make_residual_env("puma560", "uncertainty+payload", base, alpha=alpha, residual="torque")
    limit = env.unwrapped.limits.torque
    bound = env.alpha * limit
    from armbench.core.episodes import PhysicsLog

    log = PhysicsLog(env.unwrapped.reference, None)
    env.unwrapped.add_physics_observer(log)
    rng = np.random.default_rng(0)
    env.reset(seed=3)
    for _ in range(60):
        action = rng.uniform(-1.5, 1.5, 6)  # beyond [-1, 1] too: clipped
        log.rows.clear()
        _, reward, terminated, truncated, info = env.step(action)
        base_tau, total = info["base_torque_steps"], info["total_torque_steps"]
        assert base_tau.shape == total.shape == ((10, 6) if not terminated else total.shape)
        assert np.all(np.abs(np.clip(action, -1, 1) * bound - info["residual_torque"]) < 1e-12)
        unsaturated = base_tau + info["residual_torque"]
        assert np.all(np.abs(unsaturated - base_tau) <= bound + 1e-9)
        assert np.all(np.abs(total) <= limit + 1e-9)
        np.testing.assert_allclose(total, np.clip(unsaturated, -limit, limit))
        np.testing.assert_array_equal(np.array([row[3] for row in log.rows]), total)  # the env adds nothing
        if base == "none":
            assert np.all(base_tau == 0)
        if terminated:  # pure RL at random full torques may diverge; the bound held up to there
            assert base == "none" and info["diverged"]
            remaining = env.unwrapped.episode_steps - round(info["time"] / 0.01)
            worst = tracking_cost(np.full(6, DIVERGED_ERROR))  # the log reward's cost of one step at π/2 rad
            assert remaining > 0 and reward < -(remaining + 1) * worst  # no gain in diverging
            break
    env.close()


def test_zero_residual_is_the_base_alone():
    from armbench.agents import make_residual_env
    from armbench.baselines import attach_controller, make_controller
    from armbench.envs.scenarios import make_scenario_env

    # the raw observation and quadratic reward (the layout of earlier runs): the env's own terms and reward
    wrapped = make_residual_env("prob", "uncertainty+payload", "dob-ismc", observation="raw", reward="quadratic")
    assert wrapped.observation_terms[-3:] == ("tau_base", "s", "phase")
    plain = make_scenario_env("prob", "uncertainty+payload", control_dt=0.01)
    attach_controller(make_controller("dob-ismc", plain.unwrapped.controller_model()), plain)
    obs_w, _ = wrapped.reset(seed=11)
    obs_p, _ = plain.reset(seed=11)
    for _ in range(30):
        obs_w, r_w, *_ , info_w = wrapped.step(np.zeros(6))
        obs_p, r_p, *_ , info_p = plain.step(np.zeros(6))
        np.testing.assert_array_equal(info_w["tracking_error"], info_p["tracking_error"])
        assert r_w == pytest.approx(r_p)
        np.testing.assert_allclose(obs_w[:48], obs_p, rtol=1e-6, atol=1e-6)  # float32 copy of the env's terms
    wrapped.close()
    plain.close()


def test_training_seeds_avoid_the_evaluation_seeds():
    from armbench.agents import make_residual_env

    env = EpisodeSeeds(make_residual_env("puma560", "nominal", "pd"), root=0, rank=0)
    seeds = [env.next_seed() for _ in range(5000)]
    assert all(0 <= s < TRAIN_SEED_END for s in seeds) and not set(seeds) & set(AGENT_EVAL_SEEDS)
    assert len(set(seeds)) > 4800
    again = EpisodeSeeds(env.env, root=0, rank=0)
    assert [again.next_seed() for _ in range(5)] == seeds[:5]
    cycle = EpisodeSeeds(env.env, seeds=AGENT_EVAL_SEEDS)
    assert [cycle.next_seed() for _ in range(len(AGENT_EVAL_SEEDS))] == list(AGENT_EVAL_SEEDS)
    env.close()


def test_model_that_does_not_match_the_env_is_refused(runs, tmp_path):
    sac_run, td3_run = runs["sac"][0], runs["td3"][0]
    agent = load_agent(sac_run / "best_model.zip")
    with pytest.raises(ValueError, match=r"robot: model 'puma560', env 'prob'"):
        agent.make_env(robot="prob")
    mixed = tmp_path / "mixed"
    shutil.copytree(sac_run, mixed)
    config = mixed / "config.yaml"
    config.write_text(config.read_text().replace("base: ctc-pd", "base: none"))  # the run now claims pure RL
    with pytest.raises(ValueError, match=r"observation_space: model Box.*\(54,\).*env Box.*\(48,\)"):
        load_agent(mixed)
    shutil.copy(td3_run / "model.zip", mixed / "model.zip")  # a TD3 model in a SAC run
    with pytest.raises(ValueError, match="cannot be loaded as a sac model"):
        load_agent(mixed)
    (mixed / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="VecNormalize statistics .*vecnormalize.pkl not found"):
        load_agent(mixed)


def test_bad_inputs_raise_clear_errors(tmp_path):
    from armbench.agents import make_residual_env

    with pytest.raises(ValueError, match="unknown algo 'dqn'"):
        TrainConfig(algo="dqn")
    with pytest.raises(ValueError, match="unknown base 'lqr'"):
        TrainConfig(base="lqr")
    with pytest.raises(ValueError, match="unknown scenario"):
        TrainConfig(scenario="storm")
    with pytest.raises(ValueError, match="alpha must be in"):
        TrainConfig(alpha=1.5)
    with pytest.raises(ValueError, match="unknown hyperparameter override"):
        TrainConfig(overrides={"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="gains given with base='none'"):
        TrainConfig(base="none", gains={"kp": 1.0})
    with pytest.raises(ValueError, match="residual 'gated' needs a base controller"):
        TrainConfig(base="none", residual="gated")
    with pytest.raises(ValueError, match="unknown residual 'reference'"):
        TrainConfig(residual="reference")
    with pytest.raises(ValueError, match="unknown observation 'normalised'"):
        TrainConfig(observation="normalised")
    with pytest.raises(ValueError, match="unknown reward 'abs'"):
        TrainConfig(reward="abs")
    with pytest.raises(ValueError, match="gate must be .auto. or a finite number > 0"):
        TrainConfig(gate=0.0)
    with pytest.raises(ValueError, match=r"gamma must be a number in \(0, 1\)"):
        TrainConfig(overrides={"gamma": 1.0})
    with pytest.raises(ValueError, match="critic_burn_in must be an integer >= 0"):
        TrainConfig(overrides={"critic_burn_in": -1})
    with pytest.raises(ValueError, match="warmup must be one of"):
        TrainConfig(overrides={"warmup": "uniform"})
    with pytest.raises(ValueError, match="names a part twice"):
        TrainConfig(scenario="nominal|nominal")
    with pytest.raises(ValueError, match="residual 'gated' needs a base controller"):
        make_residual_env("puma560", "nominal", "none", residual="gated")
    with pytest.raises(ValueError, match="alpha must be a number in"):
        make_residual_env("puma560", "nominal", "ctc-pd", alpha=0.0)
    with pytest.raises(ValueError, match="unknown gain"):
        make_residual_env("puma560", "nominal", "ctc-pd", gains={"kq": 1.0})
    env = make_residual_env("puma560", "nominal", "ctc-pd")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 6 finite values"):
        env.step(np.array([np.nan] * 6))
    env.close()
    with pytest.raises(ValueError, match="not found"):
        load_agent(tmp_path / "nothing" / "model.zip")
    with pytest.raises(ValueError, match="env must be an armbench TrackingEnv"):
        import gymnasium as gym

        ResidualWrapper(gym.make("Pendulum-v1"), base="none")


def test_config_yaml_roundtrip(runs):
    run = runs["ppo"][0]
    data = yaml.safe_load((run / "config.yaml").read_text())
    assert TrainConfig.from_dict(data["config"]) == load_agent(run).config
    with pytest.raises(ValueError, match="unknown TrainConfig key"):
        TrainConfig.from_dict({**data["config"], "lr": 1})


def test_run_configs_without_a_model_were_trained_on_the_paper_model():
    old = TrainConfig().to_dict()
    old.pop("model")
    assert TrainConfig.from_dict(old).model == "paper" and TrainConfig().model == "plant"
    for key in ("residual", "observation", "reward"):  # the set-up of runs made before these options
        old.pop(key)
    legacy = TrainConfig.from_dict(old)
    assert (legacy.residual_mode, legacy.observation, legacy.reward) == ("torque", "raw", "quadratic")
    new = TrainConfig()
    assert (new.residual_mode, new.observation, new.reward) == ("gated", "scaled", "log")
    with pytest.raises(ValueError, match="unknown model 'exact'"):
        TrainConfig(model="exact")
