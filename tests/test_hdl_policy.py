"""The "policy" front end (SB3 → MlpSpec, Dag) and the fixed-point MLP (golden model, VHDL, GHDL bit-exactness)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from armbench.hdl.frontends.policy import load_policy, mlp_dag

N_OBS, N_ACT = 6, 3


class _BoxEnv(gym.Env):
    """A tiny continuous env: 6 observations in ±5 (offset), 3 actions in [-2, 2]; random dynamics."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (N_OBS,), np.float32)
    action_space = gym.spaces.Box(-2.0, 2.0, (N_ACT,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs(), {}

    def _obs(self):
        return (self.np_random.normal(0.0, 1.5, N_OBS) + np.arange(N_OBS) * 0.5).astype(np.float32).clip(-5, 5)

    def step(self, action):
        return self._obs(), 0.0, False, False, {}


def _save_run(tmp_path, algo: str, activation=None, normalise=True, net_arch=(32, 32)):
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = DummyVecEnv([_BoxEnv])
    venv.seed(0)
    if normalise:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=3.0)
        venv.reset()
        for _ in range(300):  # collect observation statistics
            venv.step(np.zeros((1, N_ACT), np.float32))
    kwargs = dict(net_arch=list(net_arch))
    if activation is not None:
        kwargs["activation_fn"] = activation
    model = getattr(sb3, algo)("MlpPolicy", venv, policy_kwargs=kwargs, seed=0, device="cpu")
    with torch.no_grad():  # spread the untrained outputs over the action box (else they all sit near 0)
        for p in model.policy.parameters():
            p.mul_(3.0)
        if algo in ("PPO", "A2C"):  # SB3 initialises the action head with gain 0.01
            model.policy.action_net.weight.mul_(100.0)
    run = tmp_path / algo.lower()
    run.mkdir()
    model.save(run / "model.zip")
    if normalise:
        venv.save(str(run / "vecnormalize.pkl"))
    return run, model, venv


def _observations(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.normal(0.0, 2.0, (n, N_OBS)) + np.arange(N_OBS) * 0.5).astype(np.float32)


@pytest.mark.parametrize("algo", ["SAC", "TD3", "PPO"])
def test_spec_forward_equals_predict(tmp_path, algo):
    run, model, venv = _save_run(tmp_path, algo)
    spec = load_policy(run)
    assert spec.algorithm == algo and spec.obs_mean is not None
    obs = _observations(1000, 1)
    ref, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    got = spec.forward(obs)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-5)
    assert np.ptp(ref, axis=0).min() > 0.5  # the actions vary: the comparison is not between constants
    out = mlp_dag(spec).evaluate({f"obs{i}": obs[:, i] for i in range(N_OBS)})
    np.testing.assert_allclose(np.stack([out[f"act{j}"] for j in range(N_ACT)], -1), got, rtol=0, atol=1e-9)


def test_ppo_relu_without_normalisation(tmp_path):
    import torch

    run, model, _ = _save_run(tmp_path, "PPO", activation=torch.nn.ReLU, normalise=False)
    spec = load_policy(run / "model.zip")
    assert spec.obs_mean is None and [la.activation for la in spec.layers] == ["relu", "relu", "identity"]
    obs = _observations(500, 2)
    np.testing.assert_allclose(spec.forward(obs), model.predict(obs, deterministic=True)[0], atol=1e-5)


def test_unsupported_activation_is_named(tmp_path):
    import torch

    run, _, _ = _save_run(tmp_path, "TD3", activation=torch.nn.ELU, normalise=False, net_arch=(8,))
    with pytest.raises(ValueError, match="ELU"):
        load_policy(run)


def test_missing_normalisation_file_is_an_error(tmp_path):
    run, _, _ = _save_run(tmp_path, "SAC", normalise=False, net_arch=(8,))
    (run / "config.yaml").write_text("algo: sac\nnormalize: true\n")
    with pytest.raises(ValueError, match="vecnormalize.pkl is missing"):
        load_policy(run)
    with pytest.raises(ValueError, match="no policy model"):
        load_policy(tmp_path / "nowhere")
