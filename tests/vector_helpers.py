"""Helpers shared by the vector-env tests (imported as a plain module: pytest puts tests/ on sys.path): run a
vector env and the single envs it must equal under Gymnasium's ``NEXT_STEP`` autoreset."""

from __future__ import annotations

import numpy as np

KEYS = ("obs", "reward", "terminated", "truncated")


def random_actions(n_steps, n_envs, k, seed=0):
    """(n_steps, n_envs, k) float32 actions in [-1.2, 1.2] (out of range ones included: they are clipped)."""
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n_steps, n_envs, k)).astype(np.float32)


def run_vector(venv, actions, seed):
    """``venv`` reset with ``seed``, then stepped with each row of ``actions``: arrays of :data:`KEYS`."""
    obs, _ = venv.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, r, te, tr, _ = venv.step(a)
        for key, value in zip(KEYS, (obs, r, te, tr), strict=True):
            out[key].append(value)
    return {k: np.array(v) for k, v in out.items()}


def run_single_with_autoreset(env, actions, seed):
    """The single env under the NEXT_STEP convention: the step after an episode's end resets it."""
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    done = False
    for a in actions:
        if done:
            obs, r, te, tr = env.reset()[0], 0.0, False, False
        else:
            obs, r, te, tr, _ = env.step(a)
        done = te or tr
        for key, value in zip(KEYS, (obs, r, te, tr), strict=True):
            out[key].append(value)
    return {k: np.array(v) for k, v in out.items()}
