"""The residual agent's env on N arms at once: :class:`VecResidualWrapper` and :func:`make_vec_residual_env`.

:class:`~armbench.agents.residual.ResidualWrapper` (read its module docstring for the law) on the batched
:class:`~armbench.envs.vector_env.TrackingVectorEnv`: a Gymnasium ``VectorWrapper`` whose arm i is, step for step,
the single ``ResidualWrapper`` on ``TrackingEnv(backend="analytic", model_source="urdf")`` reset with seed s + i:

- the base runs as the vector env's sub-step controller at every physics step (1 ms), in its batched form
  (:func:`armbench.baselines.batched.batched_controller`: ``pd``, ``pid``, ``ctc-pd``, ``ctc-pid``; another base
  raises ``ValueError``), each joint's torque clipped at its limit;
- the agent's action a ∈ [-1, 1]^k (N, k) is held over the control period, τ_res = alpha · τ_max · a · g with the
  gate g = min(1, (|e| + |E| / T_i) / gate) of the error e observed at the period's start and E, the running sum
  of those errors × control_dt (per arm, cleared at the arm's reset); τ_total = clip(τ_base + τ_res, ±τ_max);
- the observation is the scaled one (the vector env's terms, then τ_base / τ_max, fixed scales and asinh on e, ė,
  ∫e: :data:`~armbench.agents.residual.OBSERVATION_SCALES`), τ_base of a reset arm being the base's torque at its
  reset state; the reward is the log one (:func:`~armbench.agents.residual.tracking_cost` of the true error,
  minus the action's effort and rate costs) with the divergence charge at
  :data:`~armbench.agents.residual.DIVERGED_ERROR` for the diverging step and the episode's remaining ones.

Everything a single residual env derives once (alpha, the gate, ``gate="auto"`` from the base's stiffness, the
observation's terms and space, the base controller and its gains) is taken from one ``ResidualWrapper`` built on
the vector env's own template ``TrackingEnv`` (:attr:`VecResidualWrapper.template`), so both check and compute it
the same way. ``observation="raw"``, ``reward="quadratic"`` and ``base="none"`` are refused.

``reward="log-relative"`` adds to the log reward the base's own log cost at the same step of the episode,
b_t = mean over probe arms of log(1 + mean_j (e_j / e0)²) with the base alone (:func:`base_log_cost`, one episode
of ``baseline_arms`` arms seeded from :data:`~armbench.core.seeds.REWARD_BASELINE_SEED0`), so the base scores
about 0 at every step and the agent scores what it gains on it: r_t = b_t − log(1 + mean_j (e_j / e0)²) − the
action costs. b_t depends on time only, so every policy's ranking is unchanged (the divergence charge aside);
what changes is the scale the critic has to learn: from the base's −13 per step under a constant disturbance
(PUMA, ctc-pd) to the agent's gain, about 0.

Autoreset is the vector env's (``NEXT_STEP``): on the step after an arm's end the arm resets (its action is
ignored), reward 0, not terminated or truncated; ``reset(options={"reset_mask": mask})`` resets the masked arms, so
:class:`armbench.agents.vec_env.SB3VecEnv` adapts this wrapper for Stable-Baselines3.

Exactness: every operation is the single wrapper's, elementwise on (N, n) arrays or row by row, so observations,
rewards and terminated/truncated are bit for bit the single env's (``tests/test_vec_residual.py``). One exception:
the τ_base term of the observation returned on the step where an arm diverges. The vector env keeps calling the
sub-step controller on a diverged arm's frozen state until the control period ends, so that term is the base's
torque at the period's last physics step, where the single env stops at the diverging one. That observation ends
a terminated episode, so no value target uses it.

Info: the vector env's step info plus ``residual_torque`` (N·m, (N, n), held over the period, gate applied) and
``residual_gate`` ((N, n)) with their ``_key`` masks (the arms that stepped). The single wrapper's per-physics-step
torque logs are not kept.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from armbench.agents.residual import (
    DEFAULT_ERROR_SCALE,
    DEFAULT_GATE,
    DEFAULT_GATE_INTEGRAL_TIME,
    DIVERGED_ERROR,
    LOG_SCALED_TERMS,
    OBSERVATION_SCALES,
    ResidualWrapper,
    action_costs,
    tracking_cost,
    tracking_costs,
)
from armbench.baselines.batched import BATCHED_FORMS, BatchedDrive, batched_controller
from armbench.core.errors import is_integer
from armbench.core.seeds import REWARD_BASELINE_SEED0
from gymnasium.vector.utils import batch_space

__all__ = ["BATCHED_BASES", "VEC_REWARDS", "BatchedResidualDrive", "VecResidualWrapper", "base_log_cost",
           "make_vec_residual_env"]


def _batched_base_names() -> tuple[str, ...]:
    from armbench.baselines import CONTROLLERS

    return tuple(name for name, spec in CONTROLLERS.items() if spec.cls in BATCHED_FORMS)


#: the rewards of the batched residual env (module docstring)
VEC_REWARDS = ("log", "log-relative")

#: the registry names of the bases that have a batched form
BATCHED_BASES: tuple[str, ...] = _batched_base_names()


class BatchedResidualDrive:
    """The vector wrapper's sub-step controller (:class:`~armbench.envs.vector_env.BatchedSubStepController`):
    the base's batched drive plus the held residual, clipped at the limits; it keeps the per-arm episode state of
    the residual (held residual, gate integral, previous action), cleared when an arm resets.

    :param base: the base's :class:`~armbench.baselines.batched.BatchedDrive`.
    :param torque_limit: each joint's limit, N·m (n,).
    :param n_actions: k, the number of active joints.
    """

    def __init__(self, base: BatchedDrive, torque_limit: np.ndarray, n_actions: int):
        self.base = base
        self._limit = np.asarray(torque_limit, dtype=np.float64)
        shape = (base.num_envs, self._limit.size)
        #: the residual torque held over the control period (gate applied), N·m (N, n)
        self.residual = np.zeros(shape)
        #: the base's torque of the last physics step (after its clip), N·m (N, n)
        self.tau_base = np.zeros(shape)
        #: the gate's running ∫e, rad·s (N, n)
        self.gate_integral = np.zeros(shape)
        #: the previous action of each arm (N, k)
        self.prev_action = np.zeros((base.num_envs, int(n_actions)))
        #: the arms reset since the wrapper last computed their reset torque (N,)
        self.pending_reset = np.zeros(base.num_envs, dtype=bool)

    @property
    def robot(self) -> str | None:
        return self.base.robot

    @property
    def n_dof(self) -> int:
        return self.base.n_dof

    def reset(self, mask: np.ndarray) -> None:
        """Clear the masked arms' base and residual state (the vector env calls this when they reset)."""
        self.base.reset(mask)
        self.residual[mask] = 0.0
        self.tau_base[mask] = 0.0
        self.gate_integral[mask] = 0.0
        self.prev_action[mask] = 0.0
        self.pending_reset |= mask

    def torque(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: Any) -> np.ndarray:
        """clip(τ_base + τ_res, ±τ_max), N·m (N, n)."""
        tau_base = self.base.torque(t, q, qd, ref)
        self.tau_base = tau_base
        return np.clip(tau_base + self.residual, -self._limit, self._limit)


class VecResidualWrapper(gym.vector.VectorWrapper):
    """A bounded, gated residual torque on a batched base controller for every arm of a
    :class:`~armbench.envs.vector_env.TrackingVectorEnv` (module docstring).

    The arguments are :class:`~armbench.agents.residual.ResidualWrapper`'s, restricted to what has a batched form:

    :param env: a ``TrackingVectorEnv`` (``gym.make_vec(..., vectorization_mode="vector_entry_point")``); its
        sub-step controller becomes this wrapper's :class:`BatchedResidualDrive`.
    :param base: a registry name of :data:`BATCHED_BASES` or a Controller object of such a class.
    :param alpha: residual bound, fraction of each joint's torque limit, in (0, 1]; ``None`` → 0.2.
    :param gains: overrides of the base's default gains.
    :param model: the base's model, ``"plant"`` or ``"paper"``.
    :param residual: ``"gated"`` (default) or ``"torque"``.
    :param gate: the gate's full-authority error: ``"auto"`` or rad.
    :param gate_integral_time: T_i of the gate's integral term, s.
    :param observation: ``"scaled"`` only.
    :param reward: ``"log"`` or ``"log-relative"`` (module docstring).
    :param error_scale: e0 of the log reward, rad.
    :param base_cost: b_t of ``"log-relative"`` ((episode steps,), :func:`base_log_cost`); required by it only.
    """

    def __init__(self, env: gym.vector.VectorEnv, base: Any = "ctc-pd", alpha: float | None = None,
                 gains: Mapping[str, Any] | None = None, model: str = "plant", *, residual: str | None = None,
                 gate: float | str = DEFAULT_GATE, gate_integral_time: float = DEFAULT_GATE_INTEGRAL_TIME,
                 observation: str = "scaled", reward: str = "log", error_scale: float = DEFAULT_ERROR_SCALE,
                 base_cost: np.ndarray | None = None):
        if not isinstance(env, gym.vector.VectorEnv):
            raise ValueError(f"VecResidualWrapper: env must be a TrackingVectorEnv (gym.make_vec(..., "
                             f"vectorization_mode='vector_entry_point')), got {type(env).__name__}")
        super().__init__(env)
        inner = env.unwrapped
        for attr in ("template", "set_substep_controller", "num_envs", "limits", "active", "reference", "time"):
            if not hasattr(inner, attr):
                raise ValueError(f"VecResidualWrapper: env must be a TrackingVectorEnv (missing {attr!r}), got "
                                 f"{type(inner).__name__}")
        if observation != "scaled":
            raise ValueError(f"VecResidualWrapper: observation must be 'scaled' (the raw observation needs "
                             f"VecNormalize and the episode phase; use ResidualWrapper), got {observation!r}")
        if reward not in VEC_REWARDS:
            raise ValueError(f"VecResidualWrapper: reward must be one of {list(VEC_REWARDS)} (use ResidualWrapper "
                             f"for 'quadratic'), got {reward!r}")
        if reward == "log-relative":
            cost = np.asarray(base_cost if base_cost is not None else [], dtype=np.float64)
            if cost.shape != (inner.episode_steps,) or not np.all(np.isfinite(cost)):
                raise ValueError(f"VecResidualWrapper: reward 'log-relative' needs base_cost, the base's log cost "
                                 f"at each of the episode's {inner.episode_steps} steps (base_log_cost), got "
                                 f"{None if base_cost is None else cost.shape}")
            self._base_cost: np.ndarray | None = cost
        elif base_cost is not None:
            raise ValueError(f"VecResidualWrapper: base_cost is for reward 'log-relative' only (reward {reward!r})")
        else:
            self._base_cost = None
        if isinstance(base, str) and base not in BATCHED_BASES:
            raise ValueError(f"VecResidualWrapper: base {base!r} has no batched form; accepted: "
                             f"{list(BATCHED_BASES)} (run another base on single envs with ResidualWrapper)")
        if not isinstance(base, str) and type(base) not in BATCHED_FORMS:
            raise ValueError(f"VecResidualWrapper: base must be one of {list(BATCHED_BASES)} or a controller of a "
                             f"class with a batched form ({sorted(c.__name__ for c in BATCHED_FORMS)}), got "
                             f"{type(base).__name__}")
        tpl_env = inner.template
        previous = tpl_env.substep_controller
        try:
            # every derived setting (alpha, gate, spaces, controller) exactly as the single residual env has it
            tpl = ResidualWrapper(tpl_env, base=base, alpha=alpha, gains=gains, model=model, residual=residual,
                                  gate=gate, gate_integral_time=gate_integral_time, observation=observation,
                                  reward="log", error_scale=error_scale)
        finally:
            tpl_env.set_substep_controller(previous)
        if "s" in getattr(tpl.controller, "signals", ()):
            raise ValueError(f"VecResidualWrapper: base {tpl.base_name!r} has a sliding variable; not supported")
        #: the single residual wrapper on the vector env's template env: the source of every derived setting
        self.template = tpl
        self.base_name, self.controller = tpl.base_name, tpl.controller
        self.alpha, self.residual_mode, self.gate = tpl.alpha, tpl.residual_mode, tpl.gate
        self.gate_integral_time, self.error_scale = tpl.gate_integral_time, tpl.error_scale
        self.observation_mode, self.reward_mode = tpl.observation_mode, reward
        #: the observation's terms, in order (each over the active joints)
        self.observation_terms = tpl.observation_terms
        self._inner = inner
        N = inner.num_envs
        n = inner.n_dof
        self._active = np.asarray(inner.active, dtype=np.intp)
        k = self._active.size
        self._limit = np.asarray(inner.limits.torque, dtype=np.float64)
        self._res_scale = np.zeros(n)
        self._res_scale[self._active] = self.alpha * self._limit[self._active]
        self.single_observation_space = tpl.observation_space
        self.single_action_space = tpl.action_space
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self._bound = self.single_observation_space.high[0]
        self._div = np.concatenate([np.full(k, OBSERVATION_SCALES[t]) for t in self.observation_terms])
        self._log = np.concatenate([np.full(k, t in LOG_SCALED_TERMS) for t in self.observation_terms])
        self._zero_action = np.zeros(inner.action_space.shape, dtype=inner.action_space.dtype)
        self._diverged_cost = tracking_cost(np.full(1, DIVERGED_ERROR), self.error_scale)
        limit = inner.limits.torque
        self.drive = BatchedResidualDrive(BatchedDrive(batched_controller(self.controller, N), limit), limit, k)
        # a second batched base for the reset torques, so the drive's own per-arm state is never touched
        self._probe = BatchedDrive(batched_controller(self.controller, N), limit)
        self._pending = np.zeros(N, dtype=bool)  # arms that ended: the next step resets them
        inner.set_substep_controller(self.drive)

    # -- pieces -------------------------------------------------------------------------------------------------
    def _measured(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q, q̇) every arm's last observation was made from, rad and rad/s (N, n)."""
        return self._inner._qm, self._inner._qdm

    def _reset_torques(self) -> None:
        """τ_base of the arms reset since the last call: the base's torque at their reset state (t = 0), computed
        by the reset probe (the single wrapper calls its base once there and resets it again)."""
        rows = self.drive.pending_reset
        if not rows.any():
            return
        N = self.num_envs
        ref = self._inner.reference(np.zeros(N))
        qm, qdm = self._measured()
        q = np.where(rows[:, None], qm, ref[0])  # rows not reset: a finite dummy, discarded
        qd = np.where(rows[:, None], qdm, ref[1])
        self._probe.reset(np.ones(N, dtype=bool))
        tau = self._probe.torque(np.zeros(N), q, qd, ref)
        self.drive.tau_base[rows] = tau[rows]
        self.drive.pending_reset[:] = False

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        a = self._active
        x = np.concatenate([np.asarray(obs, dtype=np.float64), self.drive.tau_base[:, a] / self._limit[a]], axis=1)
        x = x / self._div
        out = np.where(self._log, np.arcsinh(x), x)
        return np.clip(out, -self._bound, self._bound).astype(np.float32)

    def _check_actions(self, actions: Any) -> np.ndarray:
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            a = np.full(1, np.nan)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"VecResidualWrapper: actions must be an array of shape {self.action_space.shape} of "
                             f"finite values in [-1, 1] (residual torque / (alpha · torque limit) of joints "
                             f"{self._active.tolist()}, per arm), got {getattr(actions, 'shape', actions)!r}")
        return np.clip(a, -1.0, 1.0)

    # -- gym API ------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every arm (or those of ``options["reset_mask"]``), arm i seeded ``seed + i``; ``(obs (N, m)
        float32, info)``."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._pending &= ~self.drive.pending_reset
        self._reset_torques()
        return self._observation(obs), info

    def step(self, actions: Any):
        """One control step of every arm (the arms that ended reset instead): ``(obs, reward, terminated,
        truncated, info)``, arrays over the N arms."""
        a = self._check_actions(actions)
        inner, drive, act = self._inner, self.drive, self._active
        stepping = ~self._pending
        residual = np.zeros_like(drive.residual)
        residual[:, act] = a * self._res_scale[act]
        gate = np.ones_like(residual)
        if self.residual_mode == "gated":  # from the error observed at the period's start
            error = inner.reference(inner.time)[0] - self._measured()[0]
            drive.gate_integral = drive.gate_integral + error * inner.control_dt
            size = np.abs(error[:, act])
            if self.gate_integral_time > 0:
                size = size + np.abs(drive.gate_integral[:, act]) / self.gate_integral_time
            gate[:, act] = np.minimum(1.0, size / self.gate[act])
        drive.residual = residual * gate
        obs, _, terminated, truncated, info = self.env.step(self._zero_action)
        error = np.asarray(info["tracking_error"], dtype=np.float64)[:, act]
        reward = -tracking_costs(error, self.error_scale) - action_costs(a, drive.prev_action, inner.reward_weights)
        elapsed = np.rint(inner.time / inner.control_dt)  # control steps into each arm's episode
        if self._base_cost is not None:
            step = np.clip(elapsed.astype(np.intp) - 1, 0, inner.episode_steps - 1)
            reward = reward + self._base_cost[step]
        diverged = np.asarray(terminated & info["diverged"], dtype=bool)
        if diverged.any():
            remaining = np.maximum(inner.episode_steps - elapsed, 0)
            reward[diverged] -= (remaining[diverged] + 1) * self._diverged_cost
        reward[~stepping] = 0.0
        drive.prev_action[stepping] = a[stepping]
        self._pending = np.asarray(terminated | truncated, dtype=bool)
        self._reset_torques()
        info = dict(info)
        info["residual_torque"], info["_residual_torque"] = drive.residual.copy(), stepping
        info["residual_gate"], info["_residual_gate"] = gate, stepping
        return self._observation(obs), reward, terminated, truncated, info

    def close(self, **kwargs: Any) -> None:
        self._inner.set_substep_controller(None)
        super().close(**kwargs)


def make_vec_residual_env(robot: str, scenario: str, num_envs: int, base: Any = "ctc-pd", *,
                          alpha: float | None = None, gains: Mapping[str, Any] | None = None, model: str = "plant",
                          control_dt: float = 0.01, residual: str | None = None, gate: float | str = DEFAULT_GATE,
                          gate_integral_time: float = DEFAULT_GATE_INTEGRAL_TIME, observation: str = "scaled",
                          reward: str = "log", error_scale: float = DEFAULT_ERROR_SCALE, baseline_arms: int = 32,
                          **env_overrides: Any) -> VecResidualWrapper:
    """``num_envs`` arms of ``robot`` under scenario ``scenario`` (:func:`armbench.envs.scenarios.scenario_env_kwargs`,
    ``env_overrides`` win) on the batched URDF plant, wrapped by :class:`VecResidualWrapper`: arm i equals
    ``make_residual_env(robot, scenario, base, backend="analytic", model_source="urdf", ...)`` reset with seed
    s + i. A scenario the vector env does not support (e.g. ``"payload"``) raises its ``ValueError``.
    ``reward="log-relative"``: b_t from ``baseline_arms`` arms of the base alone (:func:`base_log_cost`)."""
    from armbench.envs.scenarios import scenario_env_kwargs
    from armbench.envs.vector_env import TrackingVectorEnv

    kwargs = scenario_env_kwargs(robot, scenario, control_dt=control_dt, **env_overrides)
    robot = kwargs.pop("robot")
    settings = dict(base=base, alpha=alpha, gains=gains, model=model, residual=residual, gate=gate,
                    gate_integral_time=gate_integral_time, observation=observation, error_scale=error_scale)
    base_cost = None
    if reward == "log-relative":
        if not (is_integer(baseline_arms) and baseline_arms >= 1):
            raise ValueError(f"make_vec_residual_env: baseline_arms must be an integer >= 1, got {baseline_arms!r}")
        probe = VecResidualWrapper(TrackingVectorEnv(int(baseline_arms), robot=robot, **kwargs), reward="log",
                                   **settings)
        try:
            base_cost = base_log_cost(probe)
        finally:
            probe.close()
    venv = TrackingVectorEnv(num_envs, robot=robot, **kwargs)
    try:
        return VecResidualWrapper(venv, reward=reward, base_cost=base_cost, **settings)
    except BaseException:
        venv.close()
        raise


def base_log_cost(env: VecResidualWrapper, seed: int = REWARD_BASELINE_SEED0) -> np.ndarray:
    """b_t: the base's log cost log(1 + mean_j (e_j / e0)²) at each step of one episode, averaged over the arms of
    ``env`` (a ``"log"``-reward wrapper; arm i seeded ``seed`` + i) run with action 0; (episode steps,). An arm
    that diverges counts at :data:`~armbench.agents.residual.DIVERGED_ERROR` from then on."""
    inner = env.unwrapped
    steps, arms = inner.episode_steps, env.num_envs
    cost = np.full((steps, arms), env._diverged_cost)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=seed)
    live = np.ones(arms, dtype=bool)
    for t in range(steps):
        _, _, terminated, truncated, info = env.step(zero)
        cost[t, live] = tracking_costs(np.asarray(info["tracking_error"])[:, env._active], env.error_scale)[live]
        live &= ~(terminated | truncated)
        if not live.any():
            break
    return cost.mean(axis=1)
