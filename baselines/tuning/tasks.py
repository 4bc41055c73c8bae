"""Named tuning tasks: robot, reference, episode length, disturbances — as plain data.

A :class:`TuningTask` fixes everything a tuning run evaluates a controller on except the random seed. One *seed*
of a task is one episode: the seed feeds ``np.random.default_rng(seed)``, the generator the environment's
``reset(seed=...)`` builds (gymnasium's ``np_random`` is the same PCG64 stream), so the torch rollout and the
environment see the same band-limited-noise samples for the same seed.

A task is not a scenario of the study (:data:`armbench.core.scenarios.SCENARIOS`, the one scenario registry): it
is the episode a tuner optimises on. Where a task's disturbances are a named scenario, the task names it
(:attr:`TuningTask.scenario`) and takes its disturbances from it on the task's robot
(:func:`armbench.envs.scenarios.scenario_disturbances`).

The tasks (:data:`TUNING_TASKS`):

| name | robot: reference, T | disturbances | what varies with the seed |
|---|---|---|---|
| ``puma-step`` | puma560: step home → (1, −1, 1, 0, 0, 0) rad at t = 0, 2 s | none | nothing (deterministic) |
| ``puma-step-noise-limit40`` | puma560: the same step | band-limited noise σ = 0.4 × torque limit, joints 1–3 | noise |
| ``puma-step-uncertain`` | puma560: the same step | plant constants within tolerance | the plant constants |
| ``prob-sine-d2`` | prob: θd = sin(πt) from 0.5 rad, 2 s | the ``time-varying`` scenario's d2, all joints | nothing |
| ``tiny-puma-step`` | puma560: step to 0.3 × (1, −1, 1, 0, 0, 0) rad, 0.1 s | noise, σ = 0.1 × limit | noise |

(dt = 1 ms everywhere except ``tiny-puma-step``, 2 ms: a 50-step task for the tests; its noise is on joints 1–3,
held 20 ms.)

Joints 4–6 of the PUMA (the computed-torque paper moves joints 1–3 and locks the wrist): the torch backend has no
locked joints, so every task drives all six joints with the same controller and commands the wrist's
reference = its start (the step's final value on joints 4–6 is their home, 0 rad), and the cost counts all six
joints. On the env's plants the same set-up is used (no locked joints), so a cost means the same on every plant.

The computed-torque paper gives no final position for its step ("from home to final position"): armbench uses
1 rad on joints 1 and 3 and −1 rad on joint 2 (the PUMA's joint 2 upper limit is 0.785 rad, so +1 rad would hit
it on PyBullet).

Two readings of the computed-torque papers' "40 %" noise exist in armbench. ``puma-step-noise-limit40`` takes the
band-limited-noise disturbance's own default: σ = 0.4 × each joint's *torque limit* (``level`` 0.4, held 0.1 s;
see :mod:`armbench.envs.disturbances.torque`), a strong disturbance (σ = 74.6 N·m on joint 2). The study's
``noise40`` scenario is another: σ = 0.4 × each joint's *reference torque RMS* (the torque a perfect tracker
needs), a far weaker one. The P-Rob paper's task: every joint starts at rest at 0.5 rad and tracks sin(πt) with
its d2(t) added to every joint's torque (the ``time-varying`` scenario).

Only time-dependent joint-torque disturbances (:data:`TIME_ONLY_DISTURBANCES`) can be used by the torch rollout:
their torque sequence is drawn in advance from the seed. ``plant_uncertainty`` draws the plant's model constants
within their published tolerance (``ParameterSet.sample_within_tolerance``) per seed; the controller keeps the
nominal model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.core.robots import ROBOTS
from armbench.core.scenarios import scenario_names
from armbench.envs.disturbances import DisturbanceContext, make_disturbances
from armbench.envs.dynamics import RobotModel, load_model
from armbench.envs.references import Reference, make_reference

#: disturbance names whose torque depends on time only (so a seed's torque sequence can be drawn in advance)
TIME_ONLY_DISTURBANCES = ("constant", "seed002-d2", "seed002-d3", "step", "impulse", "sinusoid",
                          "band-limited-noise")


@dataclasses.dataclass(frozen=True)
class TuningTask:
    """One tuning task (see the module docstring).

    :param name: registry name.
    :param robot: a name of :data:`armbench.core.robots.ROBOTS` (``"puma560"``, ``"prob"``).
    :param reference: ``"step"``, ``"ramp"``, ``"sine"`` or ``"quintic"``
        (:func:`armbench.envs.references.make_reference`).
    :param q_start: start position at rest, rad (n,).
    :param q_final: final position of step/ramp/quintic, rad (n,) (``None`` for ``"sine"``).
    :param move_seconds: ramp/quintic duration, s.
    :param episode_seconds: episode length, s.
    :param dt: physics and control step, s (the controller runs at every physics step).
    :param scenario: a (possibly "+"-joined) name of :data:`armbench.core.scenarios.SCENARIOS` whose disturbances
        the task has, built on ``robot`` when used (``None``: none).
    :param disturbances: further disturbance specs as for ``TrackingEnv(disturbance=...)`` (plain dicts).
    :param plant_uncertainty: draw the plant's model constants within tolerance per seed.
    :param description: one line for reports.
    """

    name: str
    robot: str
    reference: str
    q_start: tuple[float, ...]
    q_final: tuple[float, ...] | None
    move_seconds: float = 2.0
    episode_seconds: float = 2.0
    dt: float = 1e-3
    scenario: str | None = None
    disturbances: tuple[Mapping[str, Any], ...] = ()
    plant_uncertainty: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_start", tuple(float(v) for v in self.q_start))
        if self.q_final is not None:
            object.__setattr__(self, "q_final", tuple(float(v) for v in self.q_final))
        object.__setattr__(self, "disturbances", tuple(dict(d) for d in self.disturbances))
        if self.robot not in ROBOTS:
            raise ValueError(f"task {self.name!r}: unknown robot {self.robot!r}; accepted: {list(ROBOTS)}")
        if not (self.dt > 0 and self.episode_seconds >= self.dt):
            raise ValueError(f"task {self.name!r}: need dt > 0 (s) and episode_seconds >= dt, got dt={self.dt}, "
                             f"episode_seconds={self.episode_seconds}")
        if self.scenario is not None:
            scenario_names(self.scenario)  # raises ValueError listing the scenarios
        for d in self.disturbances:
            make_disturbances(dict(d))  # validates the spec (raises ValueError listing what is accepted)

    @property
    def n_steps(self) -> int:
        """Number of control (= physics) steps of an episode."""
        return int(round(self.episode_seconds / self.dt))

    @property
    def n_dof(self) -> int:
        """Number of joints of the robot."""
        return len(self.q_start)

    def torque_specs(self) -> list[dict[str, Any]]:
        """The joint-torque disturbance specs: the scenario's (on :attr:`robot`), then :attr:`disturbances`."""
        derived = []
        if self.scenario is not None:
            from armbench.envs.scenarios import scenario_disturbances

            derived = scenario_disturbances(self.robot, self.scenario)
        return [dict(d) for d in derived] + [dict(d) for d in self.disturbances]

    @property
    def torch_compatible(self) -> bool:
        """Whether the torch rollout can simulate this task (time-only joint-torque disturbances)."""
        return not self._state_dependent()

    def _state_dependent(self) -> list[Any]:
        return [d.get("name") for d in self.torque_specs() if d.get("name") not in TIME_ONLY_DISTURBANCES]

    def make_reference(self) -> Reference:
        """The reference ``t -> (q_d, qd_d, qdd_d)`` (rad, rad/s, rad/s²)."""
        q_final = None if self.q_final is None else np.asarray(self.q_final, dtype=np.float64)
        return make_reference(self.reference, self.n_dof, np.asarray(self.q_start, dtype=np.float64), q_final,
                              self.move_seconds)

    def reference_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference sampled at t_k = k·dt, k = 0 … T: three arrays (T + 1, n) in rad, rad/s, rad/s²."""
        ref = self.make_reference()
        rows = [ref(k * self.dt) for k in range(self.n_steps + 1)]
        return tuple(np.array([r[i] for r in rows], dtype=np.float64) for i in range(3))  # type: ignore[return-value]

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`armbench.envs.tracking_env.TrackingEnv` for this task (backend
        excluded): all joints active, controller at every physics step."""
        return dict(robot=self.robot, reference=self.reference,
                    q_final=None if self.q_final is None else list(self.q_final), move_seconds=self.move_seconds,
                    episode_seconds=self.episode_seconds, physics_dt=self.dt, control_dt=self.dt,
                    initial_state=np.asarray(self.q_start, dtype=np.float64),
                    disturbance=self.disturbance_specs())

    def disturbance_specs(self) -> list[dict[str, Any]]:
        """Every disturbance spec of an episode, in the env's order: :meth:`torque_specs`, then
        ``{"name": "parameter-uncertainty"}`` if :attr:`plant_uncertainty`."""
        return self.torque_specs() + ([{"name": "parameter-uncertainty"}] if self.plant_uncertainty else [])

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for the tuned-gains YAML); ``TuningTask(**task.to_dict())`` rebuilds an equal task."""
        out = dataclasses.asdict(self)
        out["disturbances"] = [dict(d) for d in self.disturbances]
        out["q_start"] = list(self.q_start)
        out["q_final"] = None if self.q_final is None else list(self.q_final)
        return out

    # -- per-seed draws for the torch rollout ------------------------------------------------------------------
    def draw(self, seed: int, model: RobotModel | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """The seed's joint-torque disturbance sequence d (T, n), N·m (d[k] acts during step k, from t_k = k·dt),
        and the plant's parameter vector (P,) (``None``: nominal).

        :param model: the plant's nominal model (default: the seed model, the analytic plant's): its torque
            limits scale the disturbances, its parameters are the ones plant uncertainty draws, and a URDF model
            (``source == "urdf"``) draws as the PyBullet plant does.

        Draws in the environment's order (:meth:`TrackingEnv.reset`): every disturbance's ``reset`` with the
        seed's generator, then the noise samples as the steps ask for them.
        """
        bad = self._state_dependent()
        if bad:
            raise ValueError(f"task {self.name!r}: disturbance(s) {bad} depend on the state; the torch rollout "
                             f"accepts only {list(TIME_ONLY_DISTURBANCES)} (use the env's plants: method 'spsa')")
        rng = np.random.default_rng(int(seed))
        model = load_model(self.robot) if model is None else model
        if model.robot != self.robot:
            raise ValueError(f"task {self.name!r} is on robot {self.robot!r}, the model is the {model.robot!r}'s")
        n = self.n_dof
        backend = "pybullet" if model.source == "urdf" else "analytic"
        ctx = DisturbanceContext(self.robot, backend, n, self.dt, np.asarray(model.limits.torque, dtype=float),
                                 _no_jacobian, model.params)
        dists = make_disturbances(self.disturbance_specs())
        for d in dists:  # the env's reset: every disturbance, in order, with the episode's generator
            d.reset(rng, ctx)
        plant = model.params
        for d in dists:
            if d.kind == "plant":
                plant = d.plant_params(plant)
        params = None if plant is model.params else np.asarray(plant.array, dtype=np.float64)
        torques = [d for d in dists if d.kind == "torque"]
        q0, qd0 = np.asarray(self.q_start, dtype=np.float64), np.zeros(n)
        seq = np.zeros((self.n_steps, n))
        for k in range(self.n_steps):
            t = k * self.dt
            for d in torques:
                seq[k] += d.torque(t, q0, qd0)
        return seq, params


def _no_jacobian(q: np.ndarray) -> np.ndarray:
    raise ValueError("time-only disturbances do not use the Jacobian")


_PUMA_HOME = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_PUMA_STEP = (1.0, -1.0, 1.0, 0.0, 0.0, 0.0)
#: the band-limited-noise disturbance's reading of "40 %": σ = 0.4 × each joint's torque limit (not ``noise40``)
_NOISE_LIMIT40 = {"name": "band-limited-noise", "level": 0.4, "sample_time": 0.1, "joints": [0, 1, 2]}

#: the named tuning tasks
TUNING_TASKS: dict[str, TuningTask] = {
    s.name: s
    for s in (
        TuningTask("puma-step", "puma560", "step", _PUMA_HOME, _PUMA_STEP,
                   description="the computed-torque paper's step, joints 1-3 move, wrist held at home, "
                               "no disturbance"),
        TuningTask("puma-step-noise-limit40", "puma560", "step", _PUMA_HOME, _PUMA_STEP,
                   disturbances=(_NOISE_LIMIT40,),
                   description="the computed-torque paper's step with band-limited noise on joints 1-3, "
                               "sigma = 40% of the torque limits (not the noise40 scenario)"),
        TuningTask("puma-step-uncertain", "puma560", "step", _PUMA_HOME, _PUMA_STEP, plant_uncertainty=True,
                   description="the computed-torque paper's step, plant constants drawn within their published "
                               "tolerance"),
        TuningTask("prob-sine-d2", "prob", "sine", (0.5,) * 6, None, scenario="time-varying",
                   description="the P-Rob paper's task: start 0.5 rad, track sin(pi t), the time-varying "
                               "scenario's d2 = 3 + sin t/(1+t) on every joint"),
        TuningTask("tiny-puma-step", "puma560", "step", _PUMA_HOME, (0.3, -0.3, 0.3, 0.0, 0.0, 0.0),
                   episode_seconds=0.1, dt=2e-3,
                   disturbances=({"name": "band-limited-noise", "level": 0.1, "sample_time": 0.02,
                                  "joints": [0, 1, 2]},),
                   description="a 50-step task for the tests"),
    )
}


def get_task(name: str | TuningTask) -> TuningTask:
    """A tuning task by name (or the task itself); ``ValueError`` listing the names if unknown."""
    if isinstance(name, TuningTask):
        return name
    if not isinstance(name, str) or name not in TUNING_TASKS:
        raise ValueError(f"unknown tuning task {name!r}; accepted: {list(TUNING_TASKS)}")
    return TUNING_TASKS[name]


def tasks_on(robot: str | None) -> list[str]:
    """The names of the tasks on ``robot`` (all names if none is on it)."""
    return [k for k, s in TUNING_TASKS.items() if s.robot == robot] or list(TUNING_TASKS)


__all__ = ["TIME_ONLY_DISTURBANCES", "TUNING_TASKS", "TuningTask", "get_task", "tasks_on"]
