"""Evaluating a controller's gains on a tuning task: the batched differentiable torch rollout, and the environment's
plants (analytic RK4 or PyBullet) with the numpy controller.

Both give the cost of :mod:`armbench.baselines.tuning.cost` per seed, with the same set-up: the controller runs at
every physics step (dt of the task) from the true state, its torque is clipped to ± the joint torque limits
(a drive's saturation, as :func:`armbench.baselines.policy.attach_controller` does), and the task's
disturbances are added after the clip.

- :class:`TorchRollout` integrates B = (number of gain vectors) × (number of seeds) arms at once with
  :class:`armbench.envs.backends.TorchBatchedBackend` (float64; semi-implicit Euler by default, RK4 on request),
  the torch law of :mod:`~armbench.baselines.tuning.torch_laws` and the seeds' disturbance sequences drawn in
  advance (:meth:`TuningTask.draw`). The simulated plant is a nominal model (``plant``: the seed model, or the
  URDF model the PyBullet plant integrates), perturbed per seed under ``plant_uncertainty``. The cost is
  differentiable in the gains. When the plant is the law's own model unperturbed, the plant's M(q) and h(q, q̇)
  at the start of a step are the ones the law has just computed for M̂ and ĥ: they are reused (exact, and it
  halves the work with Euler).
- :func:`env_costs` runs :class:`armbench.envs.tracking_env.TrackingEnv` (``backend="analytic"``: the seed model,
  RK4; ``"pybullet"``: the URDF plant) with the controller from ``make_controller`` as the env's torque hook.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from armbench.baselines.tuning.cost import DIVERGED_PENALTY, CostWeights, episode_cost
from armbench.baselines.tuning.tasks import TuningTask
from armbench.baselines.tuning.torch_laws import TorchLaw
from armbench.envs.backends import TorchBatchedBackend
from armbench.envs.dynamics import RobotModel

#: divergence bound on |q̇|, as a multiple of the speed limits (the env's default)
DIVERGENCE_SPEED_FACTOR = 5.0


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)`` (``None``: unchanged), restoring the previous value.

    The rollout is thousands of small tensor operations; on this project's 2-core machine one thread is 20 %
    faster than two (intra-op parallelism costs more than it saves on (B, 6) tensors; figures in the tuner's
    docstring)."""
    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


class _ReusingBackend(TorchBatchedBackend):
    """A :class:`TorchBatchedBackend` whose forward dynamics reuses the law's M̂(q), ĥ(q, q̇) when it is asked for
    the very state the law evaluated them at (only valid when the plant is the nominal model)."""

    law: TorchLaw | None = None

    def forward_dynamics(self, q: torch.Tensor, qd: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        law = self.law
        if law is not None and law.last_state is not None and law.last_state[0] is q and law.last_state[1] is qd:
            rhs = tau - law.last_bias
            return torch.linalg.solve(law.last_mass, rhs.unsqueeze(-1)).squeeze(-1)
        return super().forward_dynamics(q, qd, tau)


@dataclasses.dataclass
class RolloutResult:
    """Costs of a batch of episodes: ``cost`` (B,) and each term (B,), ``diverged`` (B,) bool; arm b is gain
    vector b // S on seed b % S (S seeds)."""

    cost: torch.Tensor
    terms: dict[str, torch.Tensor]
    diverged: torch.Tensor
    q: torch.Tensor | None = None
    tau: torch.Tensor | None = None


class TorchRollout:
    """The task's episodes for a set of seeds, in torch.

    :param task: a torch-compatible :class:`TuningTask`.
    :param seeds: the seeds (one arm per seed and gain vector).
    :param law: the controller's torch law.
    :param weights: cost weights.
    :param integrator: ``"semi-implicit-euler"`` (default) or ``"rk4"``.
    :param threads: torch threads during the rollout (``None``: unchanged).
    :param plant: the nominal model of the simulated plant (a :class:`~armbench.envs.dynamics.seed_model.
        SymbolicRobotModel`: the seed model or the generated URDF model; default: the law's model).
    """

    def __init__(self, task: TuningTask, seeds: Sequence[int], law: TorchLaw, weights: CostWeights | None = None,
                 integrator: str = "semi-implicit-euler", threads: int | None = 1, plant: RobotModel | None = None):
        self.task = task
        self.seeds = tuple(int(s) for s in seeds)
        self.law = law
        self.weights = weights or CostWeights()
        self.integrator = integrator
        self.threads = threads
        self.model = law.model if plant is None else plant
        for what, m in (("law's model", law.model), ("plant", self.model)):
            if m.robot != task.robot:
                raise ValueError(f"the {what} is the {m.robot!r}'s but the task's robot is {task.robot!r}")
        dt = torch.float64
        q_d, qd_d, qdd_d = task.reference_arrays()
        self._ref = tuple(torch.as_tensor(a, dtype=dt) for a in (q_d, qd_d, qdd_d))
        draws = [task.draw(s, self.model) for s in self.seeds]
        self._dist = torch.as_tensor(np.stack([d for d, _ in draws], axis=1), dtype=dt)  # (T, S, n)
        plant = [p for _, p in draws]
        self._plant_params = None if all(p is None for p in plant) else torch.as_tensor(
            np.stack([self.model.params.array if p is None else p for p in plant]), dtype=dt)  # (S, P)
        self.tau_max = np.array(self.model.limits.torque, dtype=np.float64)  # a writable copy for torch
        self._tau_max = torch.as_tensor(self.tau_max, dtype=dt)
        self._speed_bound = torch.as_tensor(DIVERGENCE_SPEED_FACTOR * self.model.limits.velocity, dtype=dt)
        self._q0 = torch.as_tensor(np.asarray(task.q_start, dtype=np.float64), dtype=dt)

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    def __call__(self, gains: Mapping[str, torch.Tensor], n_copies: int = 1, keep: bool = False) -> RolloutResult:
        """Run the episodes.

        :param gains: tuned gains by name, each (n,) (one gain vector for every arm) or (n_copies, n) (one per
            copy); the other gains are the law's fixed ones.
        :param n_copies: number of gain vectors; the batch is n_copies × (number of seeds) arms.
        :param keep: also return the trajectories q (T, B, n) and torques (T, B, n).
        """
        s = self.n_seeds
        b = n_copies * s
        arm_gains = {}
        for name, g in gains.items():
            g = torch.as_tensor(g, dtype=torch.float64)
            if g.ndim == 2:
                if g.shape[0] != n_copies:
                    raise ValueError(f"gain {name!r} has {g.shape[0]} rows, expected n_copies = {n_copies}")
                g = g.repeat_interleave(s, dim=0)
            arm_gains[name] = g
        params = None if self._plant_params is None else self._plant_params.repeat(n_copies, 1)
        with torch_threads(self.threads):
            return self._run(arm_gains, b, params, keep)

    def _run(self, gains: dict[str, torch.Tensor], b: int, params: torch.Tensor | None, keep: bool) -> RolloutResult:
        sc = self.task
        backend = _ReusingBackend(self.model, b, dt=sc.dt, integrator=self.integrator, params=params)
        if params is None and self.model is self.law.model:
            backend.law = self.law
        backend.reset(self._q0)
        law = self.law
        law.reset()
        n_copies = b // self.n_seeds
        dist = self._dist
        q_d, qd_d, qdd_d = self._ref
        lim = self._tau_max
        errors, torques = [], []
        fast = torch.zeros(b, dtype=torch.bool)
        for k in range(sc.n_steps):
            q, qd = backend.q, backend.qd
            tau = law(k * sc.dt, q, qd, (q_d[k], qd_d[k], qdd_d[k]), gains)
            tau = torch.maximum(torch.minimum(tau, lim), -lim)
            d = dist[k] if n_copies == 1 else dist[k].repeat(n_copies, 1)
            q1, qd1 = backend.step(tau + d, check=False)
            errors.append(q_d[k + 1] - q1)
            torques.append(tau)
            fast = fast | (qd1.detach().abs() > self._speed_bound).any(-1)
        e = torch.stack(errors)
        taus = torch.stack(torques)
        finite = torch.isfinite(e).all(0).all(-1) & torch.isfinite(taus).all(0).all(-1)
        diverged = fast | ~finite
        if not bool(finite.all()):  # keep the cost finite (no gradient flows from a non-finite arm)
            e = torch.where(finite[None, :, None], e, torch.zeros_like(e))
            taus = torch.where(finite[None, :, None], taus, torch.zeros_like(taus))
        cost, terms = episode_cost(e, taus, self.tau_max, sc.dt, self.weights, diverged.to(e.dtype))
        return RolloutResult(cost, terms, diverged, e if keep else None, taus if keep else None)


# ------------------------------------------------------------------------------------------------- env plants
@dataclasses.dataclass
class EnvEvaluation:
    """Costs of the episodes on one of the env's plants: per seed ``cost`` (S,), ``terms`` (each (S,)),
    ``diverged`` (S,), and per seed the time (T,), errors (T, n) and torques (T, n) of the run."""

    cost: np.ndarray
    terms: dict[str, np.ndarray]
    diverged: np.ndarray
    records: list[dict[str, np.ndarray]]

    @property
    def mean(self) -> float:
        """The task's cost: the mean of J over the seeds."""
        return float(np.mean(self.cost))


def env_costs(controller: Callable[[], Any], task: TuningTask, seeds: Sequence[int], backend: str = "analytic",
              weights: CostWeights | None = None, env: Any = None) -> EnvEvaluation:
    """Run ``controller()`` (a factory of a fresh :class:`armbench.baselines.Controller`) on the env's plant.

    :param controller: zero-argument factory, e.g. ``lambda: make_controller("ctc-pd", model, kp=30, kv=4)``.
    :param task: the tuning task.
    :param seeds: one episode per seed (``env.reset(seed=seed)``).
    :param backend: ``"analytic"`` (seed model, RK4) or ``"pybullet"`` (URDF plant).
    :param weights: cost weights.
    :param env: a ready env of this task and backend (from :func:`make_env`) to reuse; else one is built and
        closed.
    """
    from armbench.baselines.policy import attach_controller

    weights = weights or CostWeights()
    own = env is None
    env = make_env(task, backend) if own else env
    try:
        base = env.unwrapped
        tau_max = np.asarray(base.limits.torque, dtype=np.float64)
        zero = np.zeros(base.action_space.shape, dtype=np.float32)
        costs, diverged, records, all_terms = [], [], [], []
        for seed in seeds:
            attach_controller(controller(), env, clip=True)
            env.reset(seed=int(seed))
            errs, taus, times = [], [], []
            div = False
            for _ in range(task.n_steps):
                _, _, terminated, _, info = env.step(zero)
                errs.append(info["tracking_error"])
                taus.append(info["commanded_torque"])
                times.append(info["time"])
                if terminated:
                    div = bool(info["diverged"])
                    break
            e = np.array(errs)[:, None, :]
            tau = np.array(taus)[:, None, :]
            j, terms = episode_cost(e, tau, tau_max, task.dt, weights)
            costs.append(float(j[0]) + (DIVERGED_PENALTY if div else 0.0))
            all_terms.append({k: float(v[0]) for k, v in terms.items()})
            diverged.append(div)
            records.append({"t": np.array(times), "e": e[:, 0], "tau": tau[:, 0]})
        base.set_substep_controller(None)
    finally:
        if own:
            env.close()
    terms = {k: np.array([t[k] for t in all_terms]) for k in all_terms[0]}
    return EnvEvaluation(np.array(costs), terms, np.array(diverged), records)


def make_env(task: TuningTask, backend: str = "analytic") -> Any:
    """The :class:`TrackingEnv` of ``task`` on ``backend`` (``"analytic"`` or ``"pybullet"``)."""
    from armbench.envs.tracking_env import TrackingEnv

    if backend not in ("analytic", "pybullet"):
        raise ValueError(f"unknown evaluation plant {backend!r}; accepted: ['analytic', 'pybullet']")
    return TrackingEnv(backend=backend, **task.env_kwargs())


__all__ = ["DIVERGENCE_SPEED_FACTOR", "EnvEvaluation", "RolloutResult", "TorchRollout", "env_costs", "make_env",
           "torch_threads"]
