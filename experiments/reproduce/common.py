"""What every reproduction shares: the run budget, one closed-loop episode recorded at every physics step, the
papers' "40% noise" amplitude rule, and a few small metrics the papers define themselves.

An episode (:func:`run_episode`) is ``gym.make("armbench/Puma560-v0" | "armbench/PRob-v0", backend=..., ...)`` with
the controller attached as the env's torque hook (:func:`armbench.baselines.attach_controller`): the
controller runs at every physics step (1 ms) from the measured state and the env's reference, the agent's action
is zero; :func:`armbench.core.episodes.record_episode` records every physics step: its start time t_k, the
state q(t_k), the reference q_d(t_k) and the controller's torque τ_k (held over the step). Nothing else differs
from any other use of the environments.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from armbench.core.episodes import EpisodeRecord, record_episode
from armbench.core.robots import robot_spec
from armbench.core.scenarios import NOISE_LEVEL, NOISE_SAMPLE_TIME

#: the two plants every reproduction runs on: the papers' own closed-form model, and the URDF arm in PyBullet
BACKENDS = ("analytic", "pybullet")
#: what each backend is, for the tables
BACKEND_LABELS = {"analytic": "analytic (seed model)", "pybullet": "PyBullet (URDF)"}
#: physics step of every reproduction (s); the controller runs at every physics step
PHYSICS_DT = 1e-3
#: env control period (s): the agent's (zero) action is held over it; it only sets how often the env returns
CONTROL_DT = 1e-2


@dataclasses.dataclass(frozen=True)
class Budget:
    """How much a reproduction runs. :data:`FULL` is the documented one; :data:`TINY` is for the tests.

    :param name: label printed in the report.
    :param seconds_factor: factor on every episode length (1: the lengths each module documents).
    :param n_seeds: random seeds of every noisy or uncertain case (seeds 0 … n_seeds − 1).
    :param max_rows: at most this many gain rows per paper table (``None``: all).
    :param tune_iterations: iterations of the fuzzy-hybrid reproduction's tuner (``None``: the module's default).
    :param backends: the plants to run on.
    """

    name: str = "full"
    seconds_factor: float = 1.0
    n_seeds: int = 5
    max_rows: int | None = None
    tune_iterations: int | None = None
    backends: tuple[str, ...] = BACKENDS

    def __post_init__(self) -> None:
        if not (math.isfinite(self.seconds_factor) and self.seconds_factor > 0):
            raise ValueError(f"seconds_factor must be > 0, got {self.seconds_factor!r}")
        if self.n_seeds < 1:
            raise ValueError(f"n_seeds must be >= 1, got {self.n_seeds!r}")
        if self.max_rows is not None and self.max_rows < 1:
            raise ValueError(f"max_rows must be >= 1 or None, got {self.max_rows!r}")
        bad = [b for b in self.backends if b not in BACKENDS]
        if bad or not self.backends:
            raise ValueError(f"backends must be a non-empty subset of {list(BACKENDS)}, got {list(self.backends)}")

    def seconds(self, nominal: float) -> float:
        """An episode length: ``nominal`` × :attr:`seconds_factor`, rounded to a whole number of control periods
        (at least one)."""
        steps = max(1, int(round(nominal * self.seconds_factor / CONTROL_DT)))
        return steps * CONTROL_DT

    @property
    def seeds(self) -> tuple[int, ...]:
        """The random seeds of noisy or uncertain cases."""
        return tuple(range(self.n_seeds))

    def rows(self, rows: Sequence[Any]) -> list[Any]:
        """The first :attr:`max_rows` of ``rows`` (all if ``None``)."""
        return list(rows if self.max_rows is None else rows[: self.max_rows])


FULL = Budget()
TINY = Budget(name="tiny", seconds_factor=0.06, n_seeds=2, max_rows=1, tune_iterations=1)


@dataclasses.dataclass(frozen=True)
class Options:
    """Options of a reproduction other than the budget.

    :param tuned_gains: fuzzy-gdo: a gains file written by ``armbench tune`` (``gains.yaml``) to use as the tuned
        gains instead of running the tuner.
    :param progress: show the tuner's own progress bars.
    """

    tuned_gains: str | None = None
    progress: bool = True


def run_episode(
    robot: str,
    backend: str,
    controller: Any,
    *,
    episode_seconds: float,
    seed: int = 0,
    clip: bool = False,
    extra: Callable[[Any], Mapping[str, np.ndarray]] | None = None,
    **env_kwargs: Any,
) -> EpisodeRecord:
    """Run ``controller`` on ``robot`` for one episode and record every physics step (module docstring).

    :param robot: ``"puma560"`` or ``"prob"``.
    :param backend: ``"analytic"`` (the seed model) or ``"pybullet"``.
    :param controller: an :class:`armbench.baselines.Controller` (reset here).
    :param episode_seconds: episode length, s (a whole number of :data:`CONTROL_DT`).
    :param seed: the env's reset seed (every random draw of the episode comes from it).
    :param clip: clip the torque to the drives' limits (``attach_controller``'s ``clip``).
    :param extra: ``controller -> {name: (n,) array}`` read after every call (e.g. an observer's estimate).
    :param env_kwargs: further arguments of the env (reference, q_final, active_joints, disturbance, ...).
    """
    import gymnasium as gym  # the armbench envs are registered on ``import armbench`` (a parent of this package)
    from armbench.baselines import attach_controller

    env = gym.make(robot_spec(robot).env_id, backend=backend, episode_seconds=episode_seconds, physics_dt=PHYSICS_DT,
                   control_dt=CONTROL_DT, disable_env_checker=True, **env_kwargs)
    try:
        attach_controller(controller, env, clip=clip)
        return record_episode(env, None, seed=seed, extra=None if extra is None else (lambda: extra(controller)))
    finally:
        env.close()


# ------------------------------------------------------------------------------------------ the 40% noise


def input_rms(record: EpisodeRecord, joints: Sequence[int]) -> np.ndarray:
    """RMS of the controller torque of a run on ``joints``, N·m: the "input signal" of the papers' 40% noise."""
    tau = record.tau[:, list(joints)]
    return np.sqrt(np.mean(tau**2, axis=0))


def noise_spec(amplitude: np.ndarray, joints: Sequence[int]) -> dict[str, Any]:
    """The env's ``band-limited-noise`` spec with σ = 40% of ``amplitude`` (N·m, one per joint of ``joints``; the
    reproductions' reading: the controller's own torque RMS, :data:`armbench.core.scenarios.NOISE_LEVEL`), held
    0.1 s."""
    return {"name": "band-limited-noise", "level": NOISE_LEVEL, "amplitude": [float(a) for a in amplitude],
            "sample_time": NOISE_SAMPLE_TIME, "joints": [int(j) for j in joints]}


# ------------------------------------------------------------------------------------- small metrics
def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value)."""
    arr = np.asarray(values, dtype=float)
    return float(np.mean(arr)), float(np.std(arr, ddof=1)) if arr.size > 1 else 0.0




# ------------------------------------------------------------------------------------------------- jobs
@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work of a reproduction (one episode, or one tuning run), for the progress bar.

    :param key: unique name; its result is stored under it.
    :param run: ``results -> result``; ``results`` holds every earlier job's result by key (a job may read the
        result of an earlier one, e.g. a noisy run the torque RMS of its noise-free twin).
    """

    key: str
    run: Callable[[dict[str, Any]], Any]


def unique_jobs(jobs: Sequence[Job]) -> list[Job]:
    """``jobs`` without repeated keys (the first of each is kept, order preserved)."""
    seen: set[str] = set()
    out = []
    for job in jobs:
        if job.key not in seen:
            seen.add(job.key)
            out.append(job)
    return out


__all__ = ["BACKENDS", "BACKEND_LABELS", "Budget", "CONTROL_DT", "FULL", "Job",
           "Options", "PHYSICS_DT", "TINY", "input_rms",
           "mean_std", "noise_spec", "run_episode", "unique_jobs"]
