"""The joint-space tracking task on the PUMA 560 or the P-Rob: one :class:`TrackingEnv` class, two registrations.

``gym.make("armbench/Puma560-v0")`` and ``gym.make("armbench/PRob-v0")`` (registered on ``import armbench``).
"""

from __future__ import annotations

import copy
import math
import numbers
import operator
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

import gymnasium as gym
import numpy as np
from armbench.core.robots import ROBOTS, robot_spec
from armbench.envs.backends import make_backend
from armbench.envs.backends.analytic import INTEGRATORS
from armbench.envs.backends.pybullet_backend import ROTOR_MODELS
from armbench.envs.disturbances import DisturbanceContext, make_disturbances
from armbench.envs.dynamics import SOURCES, ParameterSet, RobotModel, controller_model, load_model
from armbench.envs.fused import (
    TERM_CODES,
    action_torque,
    add_disturbance,
    add_torques,
    affine_reference,
    finish_step,
    finish_step_affine,
    state_ok,
)
from armbench.envs.references import (
    KIND_NAMES,
    REFERENCE_NAMES,
    Reference,
    check_within_limits,
    limit_violations,
    make_reference,
    real_number,
    real_vector,
    show,
)
from armbench.envs.substep import (
    PhysicsObserver,
    SubStepController,
    check_physics_observer,
    check_substep_controller,
)
from gymnasium import spaces

OBSERVATION_TERMS = ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "e", "ed", "ie")
DEFAULT_REWARD_WEIGHTS = {"error": 100.0, "effort": 1e-3, "rate": 1e-2}
DIVERGED_PENALTY = 100.0
#: every observation entry lies in [-OBS_BOUND, OBS_BOUND] (SI units; far beyond any non-diverged state)
OBS_BOUND = 1e4
#: the references that end at ``q_final``
POINT_TO_POINT = ("step", "ramp", "quintic")
#: largest accepted render_width / render_height, pixels
MAX_RENDER_SIZE = 4096
#: action dtypes checked and scaled by one compiled call (others take the general check)
FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
FLOAT64 = np.dtype(np.float64)
#: how far a ratio of times may be from a whole number and still count as one (float rounding)
WHOLE_TOLERANCE = 1e-9


class ResetNeeded(gym.error.ResetNeeded, RuntimeError):
    """:meth:`TrackingEnv.step` refused: the env must be reset first (never reset, closed, or a previous step or
    reset raised midway and left the plant and the episode clock out of step)."""


def _fail(option: str, expected: str, value: Any) -> NoReturn:
    raise ValueError(f"TrackingEnv: {option} must be {expected}, got {show(value)}")


def _choice(option: str, value: Any, accepted: Sequence[Any]) -> Any:
    if not (value is None or isinstance(value, str)) or value not in accepted:
        raise ValueError(f"TrackingEnv: unknown {option} {show(value)}; accepted: {list(accepted)}")
    return value


def _positive(option: str, value: Any, unit: str) -> float:
    """``value`` as a float if it is a finite real number > 0 (``unit`` for the message)."""
    try:
        v = real_number(option, value)
    except ValueError:
        v = math.nan
    if not v > 0:
        _fail(option, f"a finite number > 0 ({unit})", value)
    return v


def _whole(ratio: float) -> bool:
    return ratio >= 1 - WHOLE_TOLERANCE and abs(ratio - round(ratio)) < WHOLE_TOLERANCE * max(1.0, ratio)


def _pixels(option: str, value: Any) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or \
            not 1 <= value <= MAX_RENDER_SIZE:
        _fail(option, f"an integer from 1 to {MAX_RENDER_SIZE} (pixels)", value)
    return int(value)


class TrackingEnv(gym.Env):
    r"""Track a joint-space reference with joint torques, on the PyBullet plant or the seeds' analytic model.

    ## Description
    The arm starts at rest at ``initial_state`` and must follow the reference q_d(t) for ``episode_seconds``.
    The agent (or a controller through a policy adapter) chooses the joint torques of the active joints every
    ``control_dt``; the plant integrates at ``physics_dt`` with the torque held. Disturbances (see
    :mod:`armbench.envs.disturbances`) act at every physics step. Tracking error e = q_d − q, as in the seeds.

    ## Action space
    ``Box(-1, 1, (n_active,), float32)``: the torque of each active joint as a fraction of its torque limit
    (τ_i = a_i · τ_max,i, N·m). Out-of-range entries are clipped (and counted in ``info["action_clipped"]``);
    a non-finite, complex, non-numeric or wrongly shaped action raises ``ValueError`` and leaves the env as it was.
    Locked joints (``active_joints``) get no torque and stay at their initial position.

    ## Observation space
    ``Box(-1e4, 1e4, (k · n_active,), float64)``: the chosen ``observation`` terms, each over the active joints,
    concatenated in the order given (default: all of them); SI units, unscaled (the bound only keeps every
    entry finite):

    | term | meaning | unit |
    |---|---|---|
    | q | measured joint position (with sensor noise if a "sensor-noise" disturbance is set) | rad |
    | qd | measured joint speed | rad/s |
    | q_ref, qd_ref, qdd_ref | reference position, speed, acceleration | rad, rad/s, rad/s² |
    | e | tracking error q_ref − q (measured) | rad |
    | ed | error rate qd_ref − qd | rad/s |
    | ie | time integral of e since reset | rad·s |

    ## Rewards
    Per control step, with e, the normalised action a and Δa = a − a_previous over the active joints:

        r = − (w_error · ‖e‖² + w_effort · ‖a‖² + w_rate · ‖Δa‖²)

    e is the true (noise-free) error at the end of the step, in rad. Default weights
    ``{"error": 100.0, "effort": 1e-3, "rate": 1e-2}`` (a 0.1 rad error costs 1 per step; the torque-rate term
    penalises chattering). A diverged episode ends with an extra −100.

    ## Starting state
    ``initial_state``: ``None`` (the robot's default: PUMA at q = 0, P-Rob at 0.5 rad on every joint as in seed
    002), a position vector (at rest), a ``(q, qd)`` pair, or a callable ``rng -> (q, qd)`` (drawn at each reset
    from the env's seeded generator).

    ## Episode end
    Truncated when the episode time reaches ``episode_seconds``. Terminated only on divergence: a non-finite
    state, or a joint speed above ``divergence_speed_factor`` × its speed limit; then ``info["diverged"]`` is
    True and the returned observation and reward are finite (the last finite state is reported).

    ## Info
    | key | meaning |
    |---|---|
    | time | episode time at the end of the step, s |
    | tracking_error | true e = q_ref − q at the end of the step (all joints), rad |
    | commanded_torque | torque from the action and the sub-step controller, mean over the step (all joints), N·m |
    | applied_torque | torque delivered to the plant after every disturbance, mean over the step, N·m |
    | disturbances | {name: what it added, mean over the step}: joint torque (N·m) for "torque" and "command" kinds |
    | action_clipped | number of action entries clipped to [-1, 1] this step |
    | diverged | True if the episode ended by divergence |

    ``reset`` returns in its info the drawn parameters of every disturbance (``info["disturbance_parameters"]``).

    ## Checks
    Every option is checked at construction: a bad value raises ``ValueError`` with one line naming the option and
    what was expected (e.g. ``TrackingEnv: physics_dt must be a finite number > 0 (s), got 0``); so is every
    disturbance (a dry-run reset on this robot). With ``check_reference_limits`` (default) the reference is sampled at
    every physics step of the episode and must keep each active joint within its position limits and below its speed
    limit (``self.limits``, the seed model's), and the initial state must lie within them too (a callable
    ``initial_state`` is checked at each reset); the error names each joint, how far and when. A callable reference
    is called once per physics step at construction for this check.

    ``step`` raises :class:`ResetNeeded` (a ``RuntimeError``) before the first ``reset``, after ``close``, and after
    a ``step`` or ``reset`` that raised midway (e.g. a sub-step controller's error: the plant may then be ahead of
    the episode clock); ``reset`` makes the env usable again. A rejected action is checked before anything moves and
    needs no reset.

    ## Arguments
    :param robot: ``"puma560"`` or ``"prob"``.
    :param backend: ``"pybullet"`` (the URDF plant, default) or ``"analytic"`` (the seeds' own model).
    :param model_source: model integrated by the analytic backend, ``"seed"`` (default) or ``"urdf"``.
    :param integrator: the analytic backend's integrator, ``"rk4"`` (default) or ``"semi-implicit-euler"`` (PyBullet's
        own scheme: with ``model_source="urdf"`` the analytic plant then steps as the PyBullet plant does).
    :param reference: ``"step"``, ``"ramp"`` (seeds 001/003, home → ``q_final``), ``"sine"`` (θd = sin(πt), seed
        002), ``"quintic"`` (point to point), a list of ``(t, q)`` waypoints, or a callable ``t -> (q, qd, qdd)``.
        Default per robot: PUMA a 2 s quintic move; P-Rob the seed 002 sine.
    :param q_final: final position of step/ramp/quintic (rad); refused with any other reference (it would be
        ignored).
    :param move_seconds: duration of the ramp/quintic move (s).
    :param episode_seconds: episode length (s), a whole multiple of ``control_dt``; default 5.
    :param physics_dt: physics step (s), default 0.001.
    :param control_dt: control period (s), a whole multiple of ``physics_dt``; default ``physics_dt``.
    :param initial_state: see Starting state.
    :param active_joints: 0-based indices of the joints the action drives, distinct and in increasing order (the
        order of the action's entries; default all); the others are locked (seed 001: ``(0, 1, 2)``).
    :param disturbance: one disturbance spec or a list (names, dicts, or objects; see
        :func:`armbench.envs.disturbances.make_disturbances`).
    :param observation: the observation terms, distinct, from ``q, qd, q_ref, qd_ref, qdd_ref, e, ed, ie``.
    :param reward_weights: overrides of ``{"error", "effort", "rate"}``.
    :param divergence_speed_factor: divergence bound on |q̇| as a multiple of the speed limits, default 5.
    :param render_mode: ``"rgb_array"`` (PyBullet TinyRenderer, headless) or ``"human"`` (a matplotlib window).
    :param render_width: frame width (pixels, 1 to 4096). :param render_height: frame height (pixels, 1 to 4096).
    :param substep_controller: a controller run at every physics step, its torque added to the action's
        (:mod:`armbench.envs.substep`; also :meth:`set_substep_controller`). One that names its ``robot`` must
        name this env's.
    :param check_reference_limits: check the reference and the initial state against the joint limits (see Checks);
        ``False`` accepts a reference that leaves them (e.g. the PUMA 560 with ``reference="sine"``: sin(πt) takes
        joint 2 above its 0.785 rad upper limit and joint 3 below its −0.785 rad lower limit, by 0.215 rad each).
    :param rotor_model: the PyBullet plant's rotor correction: ``"pybullet"`` (default; PyBullet's own mass matrix
        and bias, two queries per physics step) or ``"generated"`` (the compiled generated URDF model's: faster,
        equal to ~1e-12 relative but not bit-identical; see :mod:`armbench.envs.backends.pybullet_backend`).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(
        self,
        robot: str = "puma560",
        backend: str = "pybullet",
        model_source: str = "seed",
        integrator: str = "rk4",
        reference: str | Sequence | Callable | None = None,
        q_final: Sequence[float] | None = None,
        move_seconds: float | None = None,
        episode_seconds: float = 5.0,
        physics_dt: float = 1e-3,
        control_dt: float | None = None,
        initial_state: Any = None,
        active_joints: Sequence[int] | None = None,
        disturbance: Any = None,
        observation: Sequence[str] = OBSERVATION_TERMS,
        reward_weights: dict[str, float] | None = None,
        divergence_speed_factor: float = 5.0,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
        substep_controller: SubStepController | None = None,
        check_reference_limits: bool = True,
        rotor_model: str = "pybullet",
    ):
        self._reset_needed: str | None = "step() called before reset()"
        self._plant = None
        self._view = None
        self._figure = None
        spec = robot_spec(_choice("robot", robot, tuple(ROBOTS)))
        _choice("backend", backend, ("pybullet", "analytic"))
        _choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        _choice("model_source", model_source, SOURCES)
        self.robot, self.backend_name, self.model_source = robot, backend, model_source
        _choice("integrator", integrator, tuple(INTEGRATORS))
        if integrator != "rk4" and backend != "analytic":
            raise ValueError(f"TrackingEnv: integrator {integrator!r} is the analytic backend's option (PyBullet "
                             "integrates semi-implicitly itself); use backend='analytic'")
        self.integrator = integrator
        _choice("rotor_model", rotor_model, ROTOR_MODELS)
        if rotor_model != "pybullet" and backend != "pybullet":
            raise ValueError(f"TrackingEnv: rotor_model {rotor_model!r} is the PyBullet backend's option; use "
                             "backend='pybullet'")
        self.rotor_model = rotor_model
        if not isinstance(check_reference_limits, (bool, np.bool_)):
            _fail("check_reference_limits", "True or False", check_reference_limits)
        self.check_reference_limits = bool(check_reference_limits)
        self.nominal = load_model(robot, source="seed")
        self.plant_model = load_model(robot, source=model_source) if backend == "analytic" else None
        n = self.n_dof = self.nominal.n_dof
        self.limits = self.nominal.limits

        self.physics_dt = _positive("physics_dt", physics_dt, "s")
        self.control_dt = self.physics_dt if control_dt is None else _positive("control_dt", control_dt, "s")
        ratio = self.control_dt / self.physics_dt
        if not _whole(ratio):
            _fail("control_dt", f"a whole multiple of physics_dt ({self.physics_dt:g} s)", control_dt)
        self.decimation = int(round(ratio))
        _positive("episode_seconds", episode_seconds, "s")
        if not _whole(episode_seconds / self.control_dt):
            _fail("episode_seconds", f"a whole multiple (>= 1) of control_dt ({self.control_dt:g} s)", episode_seconds)
        self.episode_steps = int(round(episode_seconds / self.control_dt))

        active = self._active_joints(active_joints, n)
        self.active = np.array(sorted(active))
        self.locked = tuple(j for j in range(n) if j not in active)

        self._initial_state = initial_state
        self._q_home = np.array(spec.q_home, dtype=np.float64)
        q_home = self._draw_initial(np.random.default_rng(0))[0] if not callable(initial_state) else self._q_home
        self._reference: Reference = self._make_reference(spec, reference, q_final, move_seconds, q_home)
        self._q_lock = np.asarray(q_home, dtype=np.float64).copy()  # re-set at each reset

        if isinstance(observation, (str, bytes)) or not isinstance(observation, (Sequence, np.ndarray)):
            _fail("observation", f"a list of terms from {list(OBSERVATION_TERMS)}", observation)
        terms = list(observation)
        unknown = [t for t in terms if not isinstance(t, str) or t not in OBSERVATION_TERMS]
        if unknown or not terms:
            raise ValueError(f"TrackingEnv: unknown observation term(s) {unknown}; accepted: "
                             f"{list(OBSERVATION_TERMS)}")
        if len(set(terms)) != len(terms):
            _fail("observation", "a list of distinct terms", observation)
        self.observation_terms = tuple(terms)
        weights = dict(DEFAULT_REWARD_WEIGHTS)
        if reward_weights is not None and not isinstance(reward_weights, Mapping):
            _fail("reward_weights", f"a dict of weights {list(weights)}", reward_weights)
        for k, v in (reward_weights or {}).items():
            if not isinstance(k, str) or k not in weights:
                raise ValueError(f"TrackingEnv: unknown reward_weights key {show(k)}; accepted: {list(weights)}")
            try:
                w = real_number(k, v)
            except ValueError:
                w = math.nan
            if not w >= 0:
                _fail(f"reward_weights[{k!r}]", "a finite number >= 0", v)
            weights[k] = float(v)
        self.reward_weights = weights
        self.divergence_speed = _positive("divergence_speed_factor", divergence_speed_factor,
                                          "a multiple of the speed limits") * self.limits.velocity

        self._nominal_params: ParameterSet | None = None
        self.disturbances = make_disturbances(disturbance)
        ctx = self._disturbance_context() if self.disturbances else None
        for d in self.disturbances:  # a dry run on this robot (on a copy): what only reset can check fails now
            copy.copy(d).reset(np.random.default_rng(0), ctx)
        self._by_kind = {k: [d for d in self.disturbances if d.kind == k] for k in ("command", "torque", "sensor",
                                                                                   "plant")}
        names = [d.name for d in self.disturbances]
        self._disturbance_keys = [f"{nm}#{names[:i].count(nm)}" if names.count(nm) > 1 else nm
                                  for i, nm in enumerate(names)]

        k = len(self.active)
        self.action_space = spaces.Box(-1.0, 1.0, (k,), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (k * len(self.observation_terms),),
                                            dtype=np.float64)
        self.torque_scale = self.limits.torque[self.active]

        self._substep_controller = self._check_substep(substep_controller)
        self._physics_observers: list[PhysicsObserver] = []
        self.render_mode = render_mode
        self.render_width, self.render_height = _pixels("render_width", render_width), _pixels("render_height",
                                                                                            render_height)
        self._plant_key = None
        self._step_count = 0
        self._prepare_step()

    def _prepare_step(self) -> None:
        """Precompute what :meth:`step` needs at every physics step: index arrays, the disturbances of each kind
        with their info keys, the observation's layout."""
        n, k = self.n_dof, len(self.active)
        self._all_active = k == n
        self._lock_idx = np.array(self.locked, dtype=np.intp)
        pairs = list(zip(self._disturbance_keys, self.disturbances, strict=True))
        self._command_dist = [(key, d) for key, d in pairs if d.kind == "command"]
        self._torque_dist = [(key, d) for key, d in pairs if d.kind == "torque"]
        self._summed_keys = [key for key, d in pairs if d.kind in ("command", "torque")]
        self._sensors = self._by_kind["sensor"]
        terms = self.observation_terms
        self._obs_e, self._obs_ed = "e" in terms, "ed" in terms
        positions = [OBSERVATION_TERMS.index(name) for name in terms]
        pick = operator.itemgetter(*positions)
        self._obs_pick = pick if len(positions) > 1 else (lambda values: (pick(values),))
        # the observation as one concatenation of whole terms, then (with locked joints) one gather
        self._obs_index = None if self._all_active else np.concatenate(
            [i * n + self.active for i in range(len(terms))])
        # array operands: numpy's array-scalar operations cost more than array-array ones of the same values
        self._zero = np.zeros(n)
        self._dt_vec = np.full(n, self.control_dt)
        size = k * len(terms)
        self._obs_low, self._obs_high = np.full(size, -OBS_BOUND), np.full(size, OBS_BOUND)
        self._obs_size = size
        # operands of the compiled kernels (armbench.envs.fused)
        self._active_idx = np.ascontiguousarray(self.active, dtype=np.intp)
        self._term_codes = np.array([TERM_CODES[name] for name in terms], dtype=np.intp)
        self._torque_scale = np.ascontiguousarray(self.torque_scale, dtype=np.float64)
        self._action_shape = self.action_space.shape
        self._n_active, self._taus_shape = k, (3, n)
        self._affine = getattr(self._reference, "affine", None)
        if self._affine is not None:  # the operands of finish_step_affine: the reference's arrays, finish_step's floats
            self._affine_rows = np.stack(self._affine[:4]).astype(np.float64)
            w = self.reward_weights
            self._finish_consts = np.concatenate([self._dt_vec, self._obs_low, self._obs_high,
                                                  [w["error"], w["effort"], w["rate"]]])
        self._ref_t: float | None = None
        self._ref_value: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._ref_rows: np.ndarray | None = None  # the last value as one (3, n) array, split on first use
        self._plant_q = self._plant_qd = None

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) at time ``t`` (s, finite); locked joints' reference is their lock position at rest."""
        if type(t) is not float or not math.isfinite(t):
            t = real_number("TrackingEnv.reference: t (s)", t)
        q_d, qd_d, qdd_d = self._reference(t)
        if self.locked:
            lock = list(self.locked)
            q_d, qd_d, qdd_d = q_d.copy(), qd_d.copy(), qdd_d.copy()
            q_d[lock], qd_d[lock], qdd_d[lock] = self._q_lock[lock], 0.0, 0.0
        return q_d, qd_d, qdd_d

    def _reference_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`reference` at a physics-step time ``t`` (a float), evaluated once per time: the last value is
        kept (every reference of :mod:`armbench.envs.references` returns fresh arrays, so locks are set in place)."""
        if t == self._ref_t:
            if self._ref_value is None:
                rows = self._ref_rows
                self._ref_value = (rows[0], rows[1], rows[2])
            return self._ref_value
        if self._affine is not None:  # the reference's own operations, compiled, locks included
            base, dir_q, dir_qd, dir_qdd, coefficients = self._affine
            out = np.empty(self._taus_shape)
            affine_reference(base, dir_q, dir_qd, dir_qdd, *coefficients(t), self._lock_idx, self._q_lock, out)
            out.flags.writeable = False
            self._ref_t, self._ref_value = t, (out[0], out[1], out[2])
            return self._ref_value
        value = self._reference(t)
        if self.locked:
            lock = self._lock_idx
            value[0][lock], value[1][lock], value[2][lock] = self._q_lock[lock], 0.0, 0.0
        for x in value:  # shared by the sub-step controller, the error and the observation: nobody writes into it
            x.flags.writeable = False
        self._ref_t, self._ref_value = t, value
        return value

    @property
    def time(self) -> float:
        """Episode time, s (0 after reset)."""
        return self._step_count * self.control_dt

    def controller_model(self, model: str = "plant") -> RobotModel:
        """The nominal model a controller on this env is handed: ``"plant"`` this env's plant's own model (the
        URDF model on PyBullet, the analytic plant's model otherwise), ``"paper"`` the seed paper's
        (:func:`armbench.envs.dynamics.controller_model`)."""
        return controller_model(self.robot, model, self.backend_name, self.model_source)

    @property
    def substep_controller(self) -> SubStepController | None:
        """The controller run at every physics step (:mod:`armbench.envs.substep`), or ``None``."""
        return self._substep_controller

    def set_substep_controller(self, controller: SubStepController | None) -> SubStepController | None:
        """Run ``controller`` at every physics step from the next step on, reset at every env reset (``None``:
        none); returns the previous one."""
        previous, self._substep_controller = self._substep_controller, self._check_substep(controller)
        return previous

    def _check_substep(self, controller: Any) -> SubStepController | None:
        controller = check_substep_controller(controller)
        robot, n = getattr(controller, "robot", None), getattr(controller, "n_dof", None)
        if isinstance(robot, str) and robot != self.robot:
            raise ValueError(f"TrackingEnv: substep_controller drives the {robot!r} robot but this env is "
                             f"{self.robot!r}; build its controller on this env's model (env.controller_model())")
        if isinstance(n, numbers.Integral) and n != self.n_dof:
            raise ValueError(f"TrackingEnv: substep_controller drives {n} joints but this env's robot has "
                             f"{self.n_dof}")
        return controller

    def add_physics_observer(self, observer: PhysicsObserver) -> None:
        """Call ``observer.observe(t, q, qd, tau_commanded, tau_applied)`` before every physics step."""
        self._physics_observers.append(check_physics_observer(observer))

    def remove_physics_observer(self, observer: PhysicsObserver) -> None:
        """Stop calling ``observer`` (``ValueError`` if it was not added)."""
        if observer not in self._physics_observers:
            raise ValueError(f"TrackingEnv: remove_physics_observer: {type(observer).__name__} was not added")
        self._physics_observers.remove(observer)

    @property
    def measured_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q, q̇) the last observation was made from (sensor noise included), rad and rad/s."""
        return self._measured

    # -- construction helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _active_joints(active_joints: Any, n: int) -> tuple[int, ...]:
        if active_joints is None:
            return tuple(range(n))
        expected = f"a non-empty list of distinct integer joint indices in 0..{n - 1}, in increasing order"
        if isinstance(active_joints, (str, bytes)) or not isinstance(active_joints, (Sequence, np.ndarray)):
            _fail("active_joints", expected, active_joints)
        items = list(np.asarray(active_joints).ravel()) if isinstance(active_joints, np.ndarray) else list(
            active_joints)
        if not items or any(isinstance(j, (bool, np.bool_)) or not isinstance(j, numbers.Integral) for j in items):
            _fail("active_joints", expected, active_joints)
        active = tuple(int(j) for j in items)
        if any(not 0 <= j < n for j in active) or any(b <= a for a, b in zip(active, active[1:], strict=False)):
            _fail("active_joints", expected, active_joints)
        return active

    def _make_reference(self, spec: Any, reference: Any, q_final: Any, move_seconds: Any,
                        q_home: np.ndarray) -> Reference:
        n = self.n_dof
        kind = spec.reference if reference is None else reference
        if not (callable(kind) or isinstance(kind, str) or (isinstance(kind, Sequence) and not isinstance(
                kind, (bytes, bytearray)))):
            _fail("reference", f"one of {list(REFERENCE_NAMES)}, a list of (t, q) waypoints or a callable "
                               "t -> (q, qd, qdd)", kind)
        if isinstance(kind, str):
            _choice("reference", kind, REFERENCE_NAMES)
        if q_final is not None:
            q_final = real_vector("TrackingEnv: q_final", q_final, n, "rad")
            if kind not in POINT_TO_POINT:
                what = kind if isinstance(kind, str) else type(kind).__name__
                raise ValueError(f"TrackingEnv: q_final is used only by the {list(POINT_TO_POINT)} references, got "
                                 f"it with reference {what!r}")
        elif kind in POINT_TO_POINT:
            if spec.q_final is None:
                raise ValueError(f"TrackingEnv: reference {kind!r} needs q_final ({n} joint positions, rad)")
            q_final = np.asarray(spec.q_final, dtype=np.float64)
        move = spec.move_seconds if move_seconds is None else _positive("move_seconds", move_seconds, "s")
        try:
            ref = make_reference(kind, n, q_home, q_final, move)
        except ValueError as exc:
            raise ValueError(f"TrackingEnv: reference: {exc}") from None
        if self.check_reference_limits:
            times = np.arange(self.episode_steps * self.decimation + 1) * self.physics_dt
            check_within_limits(ref, times, self.limits, self.active.tolist(), what="TrackingEnv: the reference",
                                hint=" (check_reference_limits=False accepts it)")
        return ref

    def _draw_initial(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        spec, n = self._initial_state, self.n_dof
        what = "initial_state"
        if spec is None:
            q, qd = self._q_home, np.zeros(n)
        elif callable(spec):
            out, what = spec(rng), "initial_state(rng)"
            if isinstance(out, (str, bytes)) or not isinstance(out, (Sequence, np.ndarray)) or len(out) != 2:
                _fail("initial_state(rng)", f"a pair (q, qd) of {n} joint positions (rad) and speeds (rad/s)", out)
            q, qd = out
        elif isinstance(spec, tuple) and len(spec) == 2:
            q, qd = spec
        else:
            q, qd = spec, np.zeros(n)
        expected = f"None, {n} joint positions (rad), a pair (q, qd) of them or a callable rng -> (q, qd)"
        if isinstance(spec, (str, bytes, Mapping)) or (spec is not None and not callable(spec) and not isinstance(
                spec, (Sequence, np.ndarray))):
            _fail("initial_state", expected, spec)
        q = real_vector(f"TrackingEnv: {what}'s q", q, n, "rad")
        qd = real_vector(f"TrackingEnv: {what}'s qd", qd, n, "rad/s")
        if self.check_reference_limits:
            lim = self.limits
            problems = limit_violations(np.zeros(1), q[None, :], qd[None, :], lim.position_low, lim.position_high,
                                        lim.velocity, range(n), what="starts at")
            if problems:
                raise ValueError(f"TrackingEnv: {what} leaves the joint limits: " + "; ".join(problems)
                                 + " (check_reference_limits=False accepts it)")
        return q, qd

    def _nominal_plant_params(self) -> ParameterSet:
        """The nominal parameter set of the plant's model (the URDF plant's on PyBullet), read once."""
        if self._nominal_params is None:
            if self.backend_name == "pybullet":
                from armbench.envs.dynamics.urdf_model import nominal_parameters

                self._nominal_params = nominal_parameters(self.robot)  # mass_scale_i, rotor_i
            else:
                self._nominal_params = self.plant_model.params
        return self._nominal_params

    def _disturbance_context(self) -> DisturbanceContext:
        return DisturbanceContext(self.robot, self.backend_name, self.n_dof, self.physics_dt,
                                  self.limits.torque.copy(), self._jacobian, self._nominal_plant_params())

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        return self._robot_view().jacobian(q)

    def _robot_view(self):
        if self._view is None:
            from armbench.envs.robot_view import RobotView

            self._view = RobotView(self.robot)
        return self._view

    def _build_plant(self, rng: np.random.Generator):
        """(Re)build the backend for this episode's plant disturbances."""
        nominal_params = self._nominal_plant_params()
        ctx = self._disturbance_context()
        for d in self.disturbances:
            d.reset(rng, ctx)
        params, options = nominal_params, {}
        for d in self._by_kind["plant"]:
            params = d.plant_params(params)
            options.update(d.plant_options())
        if self.locked:
            options["locked_joints"] = self.locked
        if self.rotor_model != "pybullet":
            options["rotor_model"] = self.rotor_model
        key = (tuple(params.array.tolist()), tuple(sorted(options.items())))
        if self._plant is not None and key == self._plant_key:
            return
        if self._plant is not None:
            self._plant.close()
        if self.backend_name == "pybullet":
            self._plant = make_backend("pybullet", robot=self.robot, dt=self.physics_dt, params=params, **options)
        else:
            model = self.plant_model.with_params(params)
            self._plant = make_backend("analytic", robot=self.robot, model=model, dt=self.physics_dt,
                                       integrator=self.integrator, **options)
        self._plant_key = key

    # -- gym API ------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise ValueError(f"TrackingEnv: reset() takes no options, got {show(options)}")
        if seed is not None:
            if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
                _fail("reset()'s seed", "None or an integer >= 0", seed)
            seed = int(seed)
        self._reset_needed = "the last reset() raised before it completed; call reset() again"
        super().reset(seed=seed)
        rng = self.np_random
        self._build_plant(rng)
        q0, qd0 = self._draw_initial(rng)
        qd0[list(self.locked)] = 0.0
        self._q_lock = q0.copy()
        self._ref_t = self._ref_value = None
        self._plant.reset(q0, qd0)
        self._plant_q, self._plant_qd = self._plant.state()
        if self._substep_controller is not None:
            self._substep_controller.reset()
        self._step_count = 0
        self._ie = np.zeros(self.n_dof)
        self._prev_action = np.zeros(len(self.active))
        self._last_finite = (q0.copy(), qd0.copy())
        self._measured = self._measure(q0, qd0)
        info = {"disturbance_parameters": {k: d.episode_parameters()
                                           for k, d in zip(self._disturbance_keys, self.disturbances, strict=True)},
                "time": 0.0, "diverged": False}
        obs = self._observation(0.0)
        self._reset_needed = None
        return obs, info

    def _measure(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        for d in self._sensors:
            q, qd = d.measure(q, qd)
        return q, qd

    def _observation(self, t: float, e: np.ndarray | None = None) -> np.ndarray:
        """The observation at ``t`` (s) from the measured state; ``e``: q_ref − q measured, if already known."""
        q, qd = self._measured
        q_ref, qd_ref, qdd_ref = self._reference_at(t)
        if e is None and self._obs_e:
            e = q_ref - q
        values = (q, qd, q_ref, qd_ref, qdd_ref, e,
                  qd_ref - qd if self._obs_ed else None, self._ie)  # in the order of OBSERVATION_TERMS
        obs = np.concatenate(self._obs_pick(values))
        if self._obs_index is not None:
            obs = obs[self._obs_index]
        # every term is finite (the state is the last finite one, references are validated); the clip only bounds it
        return np.minimum(np.maximum(obs, self._obs_low, out=obs), self._obs_high, out=obs)

    def _check_action(self, action) -> tuple[np.ndarray, int]:
        if type(action) is np.ndarray:
            raw = action
        else:
            try:
                raw = np.asarray(action)
            except (TypeError, ValueError):  # e.g. a ragged list
                raw = np.asarray(None)
        if raw.dtype.kind not in "iuf":
            raise ValueError(f"TrackingEnv: action must be real numbers (normalised torques of joints "
                             f"{self.active.tolist()}, in [-1, 1]), got {KIND_NAMES.get(raw.dtype.kind, 'objects')}: "
                             f"{show(action)}")
        a = np.array(raw, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"TrackingEnv: action must have shape {self.action_space.shape} (normalised torques of "
                             f"joints {self.active.tolist()}), got shape {a.shape}: {show(action)}")
        values = a.tolist()
        # a sum of finite entries is finite unless it overflows, which the elementwise check tells apart
        if not math.isfinite(sum(values)) and not np.all(np.isfinite(a)):
            raise ValueError(f"TrackingEnv: action must be finite (values in [-1, 1] × torque limit), got "
                             f"{values}")
        if min(values) >= -1.0 and max(values) <= 1.0:
            return a, 0
        clipped = np.clip(a, -1.0, 1.0)
        return clipped, int(np.count_nonzero(clipped != a))

    def step(self, action):
        if self._reset_needed is not None:
            raise ResetNeeded(f"TrackingEnv: {self._reset_needed}")
        # checked before anything moves: a rejected action needs no reset
        if type(action) is np.ndarray and action.shape == self._action_shape and action.dtype in FAST_DTYPES:
            a, taus = np.empty(self._n_active), np.empty(self._taus_shape)
            n_clipped = action_torque(action, self._torque_scale, self._active_idx, a, taus)
            if n_clipped < 0:
                self._check_action(action)  # raises, naming the action
        else:
            a, n_clipped = self._check_action(action)
            taus = None
        try:
            return self._step(a, n_clipped, taus)
        except BaseException as exc:
            plant_time = self._plant.time if self._plant is not None else math.nan
            self._reset_needed = (f"the previous step() raised {type(exc).__name__} midway (plant at t = "
                                  f"{plant_time:.6g} s, episode clock at {self.time:.6g} s); call reset() before "
                                  "stepping again")
            exc.add_note("TrackingEnv: the env needs reset() before it can step again")
            raise

    def _step(self, a: np.ndarray, n_clipped: int, taus: np.ndarray | None):
        """One control step of the checked action ``a``; ``taus``: its torque and twice torque + 0 (3, n), N·m
        (:func:`armbench.envs.fused.action_torque`), or ``None``."""
        if taus is None:
            taus = np.empty(self._taus_shape)
            add_torques(self._action_torque(a), self._zero, taus)
        tau_action = taus[0]
        k = self.decimation
        controller = self._substep_controller
        commands, torques, observers = self._command_dist, self._torque_dist, self._physics_observers
        need_t = controller is not None or commands or torques or observers
        plain = not (commands or torques)  # the applied torque is the commanded one
        # running sums over the step's physics steps, started as 0 + x (as a sum from zeros would, -0.0 included)
        commanded_sum = applied_sum = None
        dist_sums: dict[str, np.ndarray] = {}
        diverged = False
        plant = self._plant
        speed_limit = self.divergence_speed
        q, qd = self._plant_q, self._plant_qd
        sums = taus
        t = 0.0
        for i in range(k):
            if need_t:
                t = plant.time
            tau = tau_action
            if controller is not None:
                qm, qdm = self._measure(q, qd) if self._sensors else (q, qd)
                tau_sub = controller.torque(t, qm, qdm, self._reference_at(t))
                if type(tau_sub) is not np.ndarray or tau_sub.dtype is not FLOAT64:
                    tau_sub = np.asarray(tau_sub, dtype=np.float64)
                if tau_sub.shape != tau.shape:
                    raise ValueError(f"TrackingEnv: the sub-step controller's torque must have shape {tau.shape} "
                                     f"(N·m, every joint), got {tau_sub.shape}")
                sums = np.empty(self._taus_shape)
                add_torques(tau, tau_sub, sums)
                tau = sums[0]
            if i == 0:
                commanded_sum = sums[1]
            else:
                commanded_sum += tau
            tau_commanded = tau
            for key, d in commands:
                new = d.command(t, tau)
                self._accumulate(dist_sums, key, new - tau, i)
                tau = new
            applied_start = None  # (tau + 0) when the last torque disturbance's kernel made it
            for key, d in torques:
                added = d.torque(t, q, qd)
                if i == 0 and type(added) is np.ndarray and added.dtype is FLOAT64 and added.shape == self._zero.shape:
                    out = np.empty(self._taus_shape)
                    add_disturbance(tau, added, out)  # the general lines below, one compiled call
                    tau, dist_sums[key], applied_start = out[0], out[1], out[2]
                else:
                    self._accumulate(dist_sums, key, added, i)
                    tau = tau + added
                    applied_start = None
            if i == 0:
                applied_sum = sums[2] if plain else applied_start if applied_start is not None else tau + self._zero
            else:
                applied_sum += tau
            for observer in observers:
                observer.observe(t, q, qd, tau_commanded, tau)
            try:
                q, qd = plant.step_state(tau)
            except (ValueError, RuntimeError, np.linalg.LinAlgError):
                diverged = True
                break
            self._plant_q, self._plant_qd = q, qd
            if not state_ok(q, qd, speed_limit):
                diverged = True  # a non-finite state, or a joint speed above its bound (NaN fails the comparison)
                break
            self._last_finite = (q, qd)
        q, qd = self._last_finite
        self._step_count += 1
        t_end = self._step_count * self.control_dt
        self._measured = qm, qdm = self._measure(q, qd) if self._sensors else (q, qd)
        # error = q_ref − q (true q), ie += error·dt, the observation from the measured state, the reward
        error, obs = np.empty(self.n_dof), np.empty(self._obs_size)
        if self._affine is not None and t_end != self._ref_t:  # the reference at t_end and the rest, one call
            ref = np.empty(self._taus_shape)
            pos, vel, acc = self._affine[4](t_end)
            reward = finish_step_affine(q, qm, qdm, self._ie, a, self._prev_action, self._affine_rows, pos, vel, acc,
                                        self._lock_idx, self._q_lock, self._finish_consts, self._term_codes,
                                        self._active_idx, ref, error, obs)
            ref.flags.writeable = False
            self._ref_t, self._ref_value, self._ref_rows = t_end, None, ref
        else:
            q_ref, qd_ref, qdd_ref = self._reference_at(t_end)
            w = self.reward_weights
            reward = finish_step(q, qm, qdm, q_ref, qd_ref, qdd_ref, self._ie, self._dt_vec, a, self._prev_action,
                                 w["error"], w["effort"], w["rate"], self._term_codes, self._active_idx,
                                 self._obs_low, self._obs_high, error, obs)
        if not math.isfinite(reward):  # cannot happen with a finite state, kept as a guard
            reward = -1e6
        if diverged:
            reward -= DIVERGED_PENALTY
        self._prev_action = a
        if k == 1:  # x / 1 is x: the sums are the means
            means = {key: dist_sums[key] for key in self._summed_keys}
        else:
            commanded_sum, applied_sum = commanded_sum / k, applied_sum / k
            means = {key: dist_sums[key] / k for key in self._summed_keys}
        info = {
            "time": t_end,
            "tracking_error": error,
            "commanded_torque": commanded_sum,
            "applied_torque": applied_sum,
            "disturbances": means,
            "action_clipped": n_clipped,
            "diverged": diverged,
        }
        truncated = (not diverged) and self._step_count >= self.episode_steps
        if self.render_mode == "human":
            self.render()
        return obs, reward, diverged, truncated, info

    def _action_torque(self, a: np.ndarray) -> np.ndarray:
        """The joint torque of the checked action ``a``, N·m (n,): ``a · τ_max`` on the active joints, 0 on the
        locked ones."""
        if self._all_active:
            return a * self.torque_scale
        tau = np.zeros(self.n_dof)
        tau[self.active] = a * self.torque_scale
        return tau

    @staticmethod
    def _accumulate(sums: dict[str, np.ndarray], key: str, value: Any, i: int) -> None:
        """``sums[key] += value`` from a start at 0 (physics step ``i`` of the control step)."""
        if i == 0 or key not in sums:
            sums[key] = np.add(value, 0.0, dtype=np.float64)
        else:
            sums[key] += value

    # -- rendering ------------------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        q = self._last_finite[0] if self._plant is not None else self._q_home
        frame = self._robot_view().render(q, self.render_width, self.render_height)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._figure is None:
            plt.ion()
            self._figure = plt.figure(f"armbench {self.robot}")
            self._image = self._figure.gca().imshow(frame)
            self._figure.gca().set_axis_off()
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self):
        self._reset_needed = "step() called after close(); call reset() to start a new episode"
        if self._plant is not None:
            self._plant.close()
            self._plant = None
        if self._view is not None:
            self._view.close()
            self._view = None
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
