"""A Gymnasium vector env as a Stable-Baselines3 ``VecEnv``: :class:`SB3VecEnv`.

Made for :class:`armbench.envs.vector_env.TrackingVectorEnv` (``gym.make_vec(id, N,
vectorization_mode="vector_entry_point")``), and for any Gymnasium 1.x vector env in the ``NEXT_STEP`` autoreset
mode that accepts ``reset(options={"reset_mask": mask})`` (Gymnasium's ``SyncVectorEnv`` does).

Autoreset mapping. SB3 resets a finished env within the same ``step_wait``: the returned observation is the new
episode's first and the last one is ``infos[i]["terminal_observation"]``. Gymnasium's ``NEXT_STEP`` returns the
last observation on the final step and resets on the next ``step`` (ignoring that action). The adapter therefore,
after every vector step in which some arms ended, resets exactly those arms at once
(``reset(options={"reset_mask": done})``, which also clears their pending autoreset), puts the reset observations
in their rows and the final ones in ``terminal_observation``; the vector env never sees an action for a finished
arm, so no step is lost. ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated`` (SB3's
bootstrap flag); ``dones = terminated | truncated``.

Infos: one dict per arm with the vector env's step keys for that arm (those whose ``_key`` mask is set; nested
dicts per arm too), limited to ``info_keys`` if given (a cheaper conversion at large N). ``reset()`` returns the
observations only; the reset infos are in :attr:`reset_infos`. Seeding: ``seed(s)`` then ``reset()`` resets the
vector env with ``seed=s`` (arm i: ``s + i``, SB3's convention too).

``get_attr``/``set_attr``/``env_method`` act on the one vector env (the same value for every index).

:class:`MixtureVecEnv` puts several SB3 VecEnvs of the same spaces side by side as one (e.g. one batched env per
training scenario: a scenario mixture in every rollout); :class:`StaggeredStart` spreads an adapter's arms over
the episode at reset (short on-policy rollouts then see every phase of the task).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    VecEnvWrapper,
)

__all__ = ["MixtureVecEnv", "SB3VecEnv", "StaggeredStart", "per_arm_infos"]


def per_arm_infos(info: dict[str, Any], num_envs: int, keys: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Gymnasium's vector info (dict of arrays with ``_key`` masks) as one dict per arm (SB3's form)."""
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, value in info.items():
        if key.startswith("_") or (keys is not None and key not in keys):
            continue
        mask = info.get(f"_{key}")
        rows = range(num_envs) if mask is None else np.flatnonzero(mask)
        if isinstance(value, dict):
            nested = per_arm_infos(value, num_envs)
            for i in rows:
                out[i][key] = nested[i]
        else:
            for i in rows:
                out[i][key] = value[i]
    return out


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a Gymnasium vector env (module docstring).

    :param venv: a Gymnasium 1.x ``VectorEnv`` in ``NEXT_STEP`` autoreset mode.
    :param info_keys: the step info keys copied into each arm's info (default all).
    """

    def __init__(self, venv: gym.vector.VectorEnv, info_keys: Sequence[str] | None = None):
        if not isinstance(venv, gym.vector.VectorEnv):
            raise ValueError(f"SB3VecEnv: venv must be a gymnasium.vector.VectorEnv (e.g. gym.make_vec(...)), got "
                             f"{type(venv).__name__}")
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.NEXT_STEP:
            raise ValueError(f"SB3VecEnv: venv's autoreset mode must be NEXT_STEP, got {mode}")
        if isinstance(info_keys, str):
            raise ValueError(f"SB3VecEnv: info_keys must be a list of info keys, got {info_keys!r}")
        self.venv = venv
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> VecEnvObs:
        seed = self._seeds[0]
        obs, info = self.venv.reset(seed=seed)
        self.reset_infos = per_arm_infos(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("SB3VecEnv: step_wait() without step_async()")
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        infos = per_arm_infos(info, self.num_envs, self.info_keys)
        dones = np.logical_or(terminated, truncated)
        if dones.any():
            final = obs.copy()
            reset_obs, reset_info = self.venv.reset(options={"reset_mask": dones})
            obs = np.where(dones[:, None], reset_obs, obs) if obs.ndim == 2 else reset_obs
            resets = per_arm_infos(reset_info, self.num_envs)
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                self.reset_infos[i] = resets[i]
        return obs, np.asarray(reward, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


class MixtureVecEnv(VecEnv):
    """Several SB3 VecEnvs with the same spaces as one: env k's arms are rows ``offsets[k] … offsets[k+1] − 1``.

    ``seed(s)`` then ``reset()`` seeds env k with ``s + offsets[k]`` (so row i is seeded ``s + i`` whatever env
    holds it). ``get_attr``/``set_attr``/``env_method`` act on every env and return one value per row.

    :param envs: the VecEnvs, in row order.
    """

    def __init__(self, envs: Sequence[VecEnv]):
        envs = list(envs)
        if not envs or not all(isinstance(e, VecEnv) for e in envs):
            raise ValueError(f"MixtureVecEnv: envs must be a non-empty list of SB3 VecEnvs, got {envs!r}")
        first = envs[0]
        for e in envs[1:]:
            if e.observation_space != first.observation_space or e.action_space != first.action_space:
                raise ValueError(f"MixtureVecEnv: every env must have the first's spaces ({first.observation_space}, "
                                 f"{first.action_space}), got ({e.observation_space}, {e.action_space})")
        self.envs = envs
        self.offsets = np.cumsum([0] + [e.num_envs for e in envs])
        super().__init__(int(self.offsets[-1]), first.observation_space, first.action_space)

    def _rows(self, k: int) -> slice:
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def reset(self) -> VecEnvObs:
        seed = self._seeds[0]
        for k, e in enumerate(self.envs):
            if seed is not None:
                e.seed(int(seed) + int(self.offsets[k]))
        obs = np.concatenate([e.reset() for e in self.envs])
        self.reset_infos = [info for e in self.envs for info in e.reset_infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        for k, e in enumerate(self.envs):
            e.step_async(actions[self._rows(k)])

    def step_wait(self) -> VecEnvStepReturn:
        parts = [e.step_wait() for e in self.envs]
        self.reset_infos = [info for e in self.envs for info in getattr(e, "reset_infos", [{}] * e.num_envs)]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                np.concatenate([p[2] for p in parts]), [info for p in parts for info in p[3]])

    def close(self) -> None:
        for e in self.envs:
            e.close()

    def _split(self, indices: VecEnvIndices) -> list[tuple[VecEnv, list[int]]]:
        rows = self._get_indices(indices)
        out = []
        for k, e in enumerate(self.envs):
            lo, hi = int(self.offsets[k]), int(self.offsets[k + 1])
            local = [i - lo for i in rows if lo <= i < hi]
            if local:
                out.append((e, local))
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [v for e, local in self._split(indices) for v in e.get_attr(attr_name, local)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for e, local in self._split(indices):
            e.set_attr(attr_name, value, local)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [v for e, local in self._split(indices)
                for v in e.env_method(method_name, *method_args, indices=local, **method_kwargs)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [v for e, local in self._split(indices) for v in e.env_is_wrapped(wrapper_class, local)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


class StaggeredStart(VecEnvWrapper):
    """An :class:`SB3VecEnv` whose ``reset()`` spreads the arms over the episode: after the seeded reset of every
    arm, action 0 (for a residual env: the base alone) runs until arm i is ⌊i·T/N⌋ control steps into its
    episode (T the episode's steps; an arm is reset, its generator continued, at the step that leaves it that far
    in). Without it every arm is at the same time of the episode and each on-policy rollout of a few steps per arm
    sees one short window of the task only. :attr:`warmup_seconds` is the wall time those steps took (they are not
    training steps).

    :param venv: an :class:`SB3VecEnv` over a vector env with ``episode_steps`` and ``control_dt`` and a ``time``
        per arm (:class:`armbench.envs.vector_env.TrackingVectorEnv` and its wrappers).
    """

    def __init__(self, venv: SB3VecEnv):
        if not isinstance(venv, SB3VecEnv):
            raise ValueError(f"StaggeredStart: venv must be an SB3VecEnv, got {type(venv).__name__}")
        super().__init__(venv)
        self.warmup_seconds = 0.0

    def reset(self) -> VecEnvObs:
        import time

        t0 = time.perf_counter()
        obs = self.venv.reset()
        env = self.venv.venv  # the gymnasium vector env under the SB3 adapter
        inner = env.unwrapped
        n_arms, steps = self.num_envs, int(inner.episode_steps)
        offsets = (np.arange(n_arms) * steps) // n_arms
        last = int(offsets.max())
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        for s in range(last + 1):
            mask = (last - offsets) == s
            if mask.any():
                obs, _ = env.reset(options={"reset_mask": mask})
            if s < last:
                obs, _, terminated, truncated, _ = env.step(zero)
                if np.any(terminated | truncated):
                    raise RuntimeError("StaggeredStart: an arm's episode ended during the staggered start (action 0)")
        self.warmup_seconds += time.perf_counter() - t0
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()
