"""The "policy" front end (SB3 → MlpSpec, Dag) and the fixed-point MLP (golden model, VHDL, GHDL bit-exactness)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from armbench.hdl import mlp
from armbench.hdl.frontends.policy import load_policy, mlp_dag
from armbench.hdl.sim.runner import GHDL_MISSING, ghdl_available

N_OBS, N_ACT = 6, 3


def _box_env(n_obs: int = N_OBS, n_act: int = N_ACT):
    """A tiny continuous env class: observations around an offset ramp (clipped to ±5), actions in [-2, 2]."""

    class BoxEnv(gym.Env):
        observation_space = gym.spaces.Box(-5.0, 5.0, (n_obs,), np.float32)
        action_space = gym.spaces.Box(-2.0, 2.0, (n_act,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self._obs(), {}

        def _obs(self):
            return (self.np_random.normal(0.0, 1.5, n_obs) + np.arange(n_obs) * 0.5).astype(np.float32).clip(-5, 5)

        def step(self, action):
            return self._obs(), 0.0, False, False, {}

    return BoxEnv


def _save_run(tmp_path, algo: str, activation=None, normalise=True, net_arch=(32, 32), n_obs=N_OBS, n_act=N_ACT):
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = DummyVecEnv([_box_env(n_obs, n_act)])
    venv.seed(0)
    if normalise:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=3.0)
        venv.reset()
        for _ in range(300):  # collect observation statistics
            venv.step(np.zeros((1, n_act), np.float32))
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


def _observations(n: int, seed: int, n_obs: int = N_OBS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.normal(0.0, 2.0, (n, n_obs)) + np.arange(n_obs) * 0.5).astype(np.float32)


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
    (run / "config.yaml").write_text("algo: sac\nrobot: puma560\n")  # an armbench run is always normalised
    with pytest.raises(ValueError, match="vecnormalize.pkl is missing"):
        load_policy(run)
    with pytest.raises(ValueError, match="no policy model"):
        load_policy(tmp_path / "nowhere")


def test_best_model_pairs_with_its_own_statistics(tmp_path):
    import shutil

    run, model, venv = _save_run(tmp_path, "SAC", net_arch=(8,))
    shutil.copy(run / "model.zip", run / "best_model.zip")
    with pytest.raises(ValueError, match="best_vecnormalize.pkl is missing"):
        (run / "config.yaml").write_text("algo: sac\nrobot: puma560\n")
        load_policy(run / "best_model.zip")
    (run / "vecnormalize.pkl").rename(run / "best_vecnormalize.pkl")
    obs = _observations(200, 9)
    got = load_policy(run / "best_model.zip").forward(obs)
    np.testing.assert_allclose(got, model.predict(venv.normalize_obs(obs), deterministic=True)[0], atol=1e-5)


# -- fixed point ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["SAC", "PPO"])
def test_quantised_policy_is_close_to_the_float_policy(tmp_path, algo):
    run, _, _ = _save_run(tmp_path, algo)
    spec = load_policy(run)
    obs = _observations(3000, 4)
    q = mlp.quantise_mlp(spec, obs[:2000])
    rep = q.report(obs[2000:])  # held-out observations
    assert rep["sqnr_db"] > 35.0, rep
    assert rep["max_abs_error"] < 0.1  # of actions in [-2, 2]
    assert [s["signal"] for s in rep["signals"]][:2] == ["input", "norm.weight"]


def test_golden_model_matches_its_definition(tmp_path):
    """The integer model against a direct float evaluation of the quantised net (same formats, exact rational
    arithmetic in float64 at these widths): catches a wrong shift, bias alignment or table index."""
    run, _, _ = _save_run(tmp_path, "TD3", net_arch=(16,))
    q = mlp.quantise_mlp(load_policy(run), _observations(2000, 5))
    ints = mlp.bit_exact_vectors(q, 2000, seed=1)
    out, trace = mlp.golden_mlp(q, ints, trace=True)
    x = q.in_fmt.to_float(ints)
    saturated = 0
    for layer, got in zip(q.layers, trace["outputs"], strict=True):
        w = layer.w_fmt.to_float(layer.dense_weight())
        acc = x @ w.T + np.ldexp(layer.bias.astype(np.float64), -layer.acc_frac)
        raw = np.floor(np.ldexp(acc, layer.out_fmt.frac) + 0.5)
        saturated += int(np.count_nonzero((raw < layer.lo) | (raw > layer.hi)))
        y = np.clip(raw, layer.lo, layer.hi).astype(np.int64)
        if layer.table is not None:
            y = layer.table[y - layer.out_fmt.min_int]
        np.testing.assert_array_equal(got, y)
        x = layer.result_fmt.to_float(got)
    assert saturated > 0  # the extreme vectors do saturate somewhere


def test_reuse_too_small_for_the_device_names_the_layer(tmp_path):
    run, _, _ = _save_run(tmp_path, "SAC", net_arch=(64, 64))
    q = mlp.quantise_mlp(load_policy(run), _observations(500, 6))
    with pytest.raises(ValueError, match=r"dense1 with 64 .*raise reuse to at least"):
        mlp.emit_mlp_vhdl(q, reuse=64, out_dir=tmp_path)
    em = mlp.emit_mlp_vhdl(q, reuse=256, out_dir=tmp_path)
    assert em.dsp_blocks <= mlp.ECP5_45F_MULTIPLIERS
    assert em.latency == sum(s.cycles + 8 + (la.n_out + 2 if la.table is not None else 0)
                             for s, la in zip(em.schedule, q.layers, strict=True))
    assert f"Latency: {em.latency} clock cycles" in em.path.read_text()


def test_range_beyond_the_allowed_bits_is_an_error(tmp_path):
    run, _, _ = _save_run(tmp_path, "TD3", normalise=False, net_arch=(8,))
    spec = load_policy(run)
    with pytest.raises(ValueError, match="input: its values reach"):
        mlp.quantise_mlp(spec, _observations(100, 7) * 1e6, in_width=12)


@pytest.mark.skipif(not ghdl_available(), reason=GHDL_MISSING)
@pytest.mark.parametrize("algo, net_arch, reuse, n_random, relative", [("TD3", (6, 6), 8, 10000, False),
                                                                        ("TD3", (6, 6), 2, 500, False),
                                                                        ("PPO", (8,), 8, 2000, True)])
def test_ghdl_mlp_is_bit_exact(tmp_path, monkeypatch, algo, net_arch, reuse, n_random, relative):
    """The generated VHDL in GHDL equals the golden model on every vector (TD3: ReLU + squash ROM; PPO: tanh
    ROM + output clip), and done comes exactly at the documented latency (checked inside the cocotb test).
    Reuse 8: multipliers that feed several accumulators (selected by a pipelined index); reuse 2: several
    multipliers per accumulator and per-group input selects. The PPO case simulates in a relative directory (the
    simulator runs in its own)."""
    run, _, _ = _save_run(tmp_path, algo, net_arch=net_arch, n_obs=4, n_act=2)
    spec = load_policy(run)
    obs = _observations(1000, 8, n_obs=4)
    q = mlp.quantise_mlp(spec, obs)
    em = mlp.emit_mlp_vhdl(q, reuse=reuse, out_dir=tmp_path / "hdl")
    if reuse == 2:  # the structure this case is for
        assert any(s.multipliers > la.n_out for s, la in zip(em.schedule, q.layers, strict=True))
    vectors = mlp.bit_exact_vectors(q, n_random, obs[:200], seed=2)
    if relative:
        monkeypatch.chdir(tmp_path)
    got = mlp.simulate_mlp(em, vectors, spec.n_act, Path("sim") if relative else tmp_path / "sim")
    want = mlp.golden_mlp(q, vectors)
    bad = np.nonzero(np.any(got != want, axis=1))[0]
    assert bad.size == 0, f"{bad.size} of {len(vectors)} vectors differ, first {vectors[bad[:3]]}: " \
                          f"GHDL {got[bad[:3]]} vs golden {want[bad[:3]]}"
    assert len(vectors) >= n_random + 200


@pytest.mark.skipif(not ghdl_available(), reason=GHDL_MISSING)
def test_export_policy_checks_outputs_flags_and_counters(tmp_path):
    """``export-hdl --controller policy:RUN`` end to end without synthesis: its GHDL check compares the outputs,
    the overflow flags and both counters with the golden model, and the reports say so (the flag logic itself, with
    saturating vectors and broken copies, is tested in test_hdl_mlp_handshake)."""
    from armbench.hdl.export import ExportConfig, export

    run, _, _ = _save_run(tmp_path, "TD3", net_arch=(6, 6), n_obs=4, n_act=2)
    report = export(ExportConfig(controller=f"policy:{run}", out=str(tmp_path / "hdl"), reuse=8, vectors=64,
                                 synth=False), progress=lambda _: None)
    be = report["bit_exact"]
    assert be["passed"] and be["outputs_differing"] == 0 and be["outputs_compared"] >= 64 * 2
    assert be["overflow_flags_differing"] == 0 and be["counters_differing"] == 0
    assert "overflow flags" in (tmp_path / "hdl" / "report.md").read_text()
