"""One closed-loop episode recorded at every physics step, whatever drives the arm.

:class:`EpisodeRecord` is what the metrics, the reproductions and the study read. :func:`record_episode` runs any
policy on any armbench env (a baseline as the env's sub-step controller with a zero action, a residual agent on
its wrapper, a pure RL agent) and records, as one of the env's physics observers (``add_physics_observer``), the
true state at the start of every physics step, the reference there, and the commanded and applied torques held
over the step. So every cell of a study is sampled the same way (1 ms) whatever its control period.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np


@dataclasses.dataclass
class EpisodeRecord:
    """One closed-loop episode sampled at every physics step k (t_k = k·dt, the step's start).

    :param t: times, s (T,).
    :param q: joint positions, rad (T, n).
    :param q_ref: reference positions, rad (T, n).
    :param tau: commanded torque (controller, plus the agent's action), N·m (T, n).
    :param diverged: the env ended the episode by divergence.
    :param extra: per-step signals a caller asked for (e.g. the observer's estimate), each (T, n).
    :param torque_limit: the robot's torque limits, N·m (n,).
    :param tau_applied: the torque the plant received after every disturbance, N·m (T, n) (empty if unknown).
    """

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    diverged: bool
    extra: dict[str, np.ndarray]
    torque_limit: np.ndarray
    tau_applied: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = q_d − q (rad), (T, n): the seeds' convention."""
        return self.q_ref - self.q

    def peak_torque_ratio(self, joints: Sequence[int] | None = None) -> float:
        """The largest |τ_j| / τ_max,j over the run and the joints (1 = at a drive's limit)."""
        idx = slice(None) if joints is None else list(joints)
        return float(np.max(np.abs(self.tau[:, idx]) / self.torque_limit[idx]))


class PhysicsLog:
    """A physics observer of the env (:mod:`armbench.envs.substep`) that keeps, for every physics step, the time,
    the true q, the reference q_d there, the commanded and applied torques, and the ``extra()`` signals."""

    def __init__(self, reference: Callable[[float], Any], extra: Callable[[], Mapping[str, np.ndarray]] | None):
        self._reference, self._extra = reference, extra
        self.rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.extras: list[Mapping[str, np.ndarray]] = []

    def observe(self, t: float, q: np.ndarray, qd: np.ndarray, tau_commanded: np.ndarray,
                tau_applied: np.ndarray) -> None:
        self.rows.append((t, np.array(q, dtype=np.float64), np.array(self._reference(t)[0], dtype=np.float64),
                          np.array(tau_commanded, dtype=np.float64), np.array(tau_applied, dtype=np.float64)))
        if self._extra is not None:
            self.extras.append({k: np.array(v, dtype=np.float64) for k, v in self._extra().items()})


def _act(policy: Any, obs: np.ndarray) -> np.ndarray:
    if hasattr(policy, "predict"):
        action, _ = policy.predict(obs, deterministic=True)
        return np.asarray(action)
    return np.asarray(policy(obs))


def record_episode(
    env: Any,
    policy: Any = None,
    *,
    seed: int,
    extra: Callable[[], Mapping[str, np.ndarray]] | None = None,
) -> EpisodeRecord:
    """Run one episode of ``env`` (reset with ``seed``) under ``policy`` and record every physics step.

    :param env: an armbench env, possibly wrapped (the recorder observes ``env.unwrapped``; removed after).
    :param policy: ``obs -> action``, an object with SB3's ``predict(obs, deterministic=True)``, or ``None`` for a
        zero action (a controller attached as the env's sub-step controller then does all the work).
    :param seed: the env's reset seed.
    :param extra: ``() -> {name: (n,) array}`` read before every physics step (e.g. an observer's estimate).
    """
    base = env.unwrapped
    if not callable(getattr(base, "add_physics_observer", None)):
        raise ValueError(f"env must be an armbench TrackingEnv (with add_physics_observer), got "
                         f"{type(base).__name__}")
    log = PhysicsLog(base.reference, extra)
    base.add_physics_observer(log)
    try:
        obs, _ = env.reset(seed=int(seed))
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        diverged = False
        while True:
            action = zero if policy is None else _act(policy, obs)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                diverged = bool(info.get("diverged", False))
                break
    finally:
        base.remove_physics_observer(log)
    rows, extras = log.rows, log.extras
    limit = np.asarray(base.limits.torque, dtype=np.float64).copy()
    out_extra = {k: np.array([x[k] for x in extras]) for k in (extras[0] if extras else {})}
    t, q, q_ref, tau, tau_applied = (np.array([r[i] for r in rows]) for i in range(5))
    return EpisodeRecord(t, q, q_ref, tau, diverged, out_extra, limit, tau_applied)


__all__ = ["EpisodeRecord", "PhysicsLog", "record_episode"]
