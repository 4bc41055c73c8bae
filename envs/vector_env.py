"""N tracking arms stepped at once: :class:`TrackingVectorEnv`, the native Gymnasium 1.x vector env of the task.

``gym.make_vec("armbench/Puma560-v0", num_envs=N, vectorization_mode="vector_entry_point")`` (and
``"armbench/PRob-v0"``) returns it. Every arm is the single env :class:`~armbench.envs.tracking_env.TrackingEnv`
with ``backend="analytic", model_source="urdf"``: the plant's own model (the URDF's rigid-body dynamics plus rotor
inertia, :class:`~armbench.envs.dynamics.urdf_generated.GeneratedUrdfModel`) integrated by a fused compiled batch
step (:meth:`~armbench.envs.dynamics.urdf_generated.GeneratedUrdfModel.step_kernel`) with the operations of the
one-arm analytic backend, so arm i's trajectory, observations, rewards and info are bit for bit the single env's
with the same seed (``tests/test_vector_env.py``). Options are the single env's keyword arguments; one
``TrackingEnv`` is built from them as a template, so every option is checked as the single env checks it, and its
reference, limits, spaces and disturbances are the arms'.

Spaces: ``single_observation_space`` / ``single_action_space`` are the single env's; ``observation_space`` is
``Box(-1e4, 1e4, (N, k·n_active), float64)`` and ``action_space`` ``Box(-1, 1, (N, n_active), float32)``.

Seeding: ``reset(seed=s)`` seeds arm i's generator with ``s + i`` exactly as ``TrackingEnv.reset(seed=s + i)``
does (``gymnasium.utils.seeding.np_random``; the convention of Gymnasium's ``SyncVectorEnv`` and of SB3's
``VecEnv.seed``). Later resets of an arm (autoreset, or ``reset()`` without a seed) continue its generator, as the
single env's unseeded resets do. Every random draw of an arm (disturbance parameters, noise, a callable
``initial_state``) comes from that arm's generator.

Autoreset: ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP`` (Gymnasium's default). The step on which
an arm terminates or truncates returns its last observation; the next ``step`` resets that arm instead of stepping
it (its action is ignored) and returns the reset observation with reward 0 and ``terminated = truncated = False``.
``reset(options={"reset_mask": mask})`` (a bool array of shape (N,)) resets only the masked arms, as Gymnasium's
``SyncVectorEnv`` does; the SB3 adapter (:mod:`armbench.agents.vec_env`) uses it to reset at once.

Info: a dict of arrays with Gymnasium's ``_key`` masks: the single env's step keys (``time``, ``tracking_error``,
``commanded_torque``, ``applied_torque``, ``disturbances``, ``action_clipped``, ``diverged``) for the arms that
stepped, its reset keys (``time`` = 0, ``diverged`` = False, ``disturbance_parameters``) for the arms that reset.

Sub-step controller: a batched one (:class:`BatchedSubStepController`, e.g.
:func:`armbench.baselines.batched.batched_drive`): ``reset(mask)`` when the masked arms reset, then at every
physics step ``torque(t, q, qd, ref)`` on the measured state of all N arms, its (N, n) torque (N·m) added to the
actions'. It is called for every arm (an arm that ended or diverged keeps its frozen state until it is reset), so
a stateful controller must treat its arms independently.

What is batched and what loops over the arms: the plant step, the actions, the reference (vectorised, evaluated
once when every arm is at the same time), observations, rewards, divergence and info are whole-batch operations.
Disturbances are one independent copy per arm (its own draws): their ``command``, ``torque`` and ``measure`` run in
a Python loop over the arms at every physics step (correct and slow: ~µs per arm and disturbance), as does their
reset. Plant disturbances: ``"parameter-uncertainty"`` is supported (each arm its own parameter set, i.e. its own
constant vector of the compiled step); a plant disturbance with backend options (``"payload"``) is refused.
Locked joints (``active_joints`` a strict subset) and rendering are refused. Either refusal names the alternative:
``gym.make_vec(..., vectorization_mode="sync")``, a loop of single envs.
"""

from __future__ import annotations

import copy
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from armbench.core.errors import is_integer
from armbench.envs.dynamics import RobotModel
from armbench.envs.dynamics.urdf_generated import GeneratedUrdfModel
from armbench.envs.references import KIND_NAMES, sample, show
from armbench.envs.tracking_env import DIVERGED_PENALTY, OBS_BOUND, TrackingEnv
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

__all__ = ["BatchedSubStepController", "TrackingVectorEnv", "check_batched_substep_controller"]

#: the single env's options that the vector env fixes
FIXED_OPTIONS = {"backend": "analytic", "model_source": "urdf"}
#: what the refusals point to
SYNC_HINT = ("use gym.make_vec(env_id, num_envs, vectorization_mode='sync'), a loop of single envs, which "
             "supports it")

#: a batched reference sample (q_d, qd_d, qdd_d), each (N, n): rad, rad/s, rad/s²
BatchRef = tuple[np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class BatchedSubStepController(Protocol):
    """The sub-step controller of N arms at once (the batched form of
    :class:`armbench.envs.substep.SubStepController`)."""

    def reset(self, mask: np.ndarray) -> None:
        """Clear the internal state of the arms where ``mask`` (bool, (N,)) is True; called when they reset."""

    def torque(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> np.ndarray:
        """Joint torques (N·m, (N, n)) for the physics step starting at ``t`` (s, (N,)), from the measured ``q``
        (rad, (N, n)), ``qd`` (rad/s) and the reference there."""


def check_batched_substep_controller(obj: Any) -> BatchedSubStepController | None:
    """``obj`` if it is ``None`` or implements :class:`BatchedSubStepController`, else ``ValueError``."""
    if obj is not None and not (callable(getattr(obj, "torque", None)) and callable(getattr(obj, "reset", None))):
        raise ValueError(f"TrackingVectorEnv: substep_controller must implement reset(mask) and torque(t, q, qd, ref) "
                         f"on (N, n) arrays (armbench.envs.vector_env.BatchedSubStepController; "
                         f"armbench.baselines.batched.batched_drive builds one), got {type(obj).__name__}")
    return obj


class TrackingVectorEnv(gym.vector.VectorEnv):
    """N independent arms of the tracking task on the batched analytic URDF plant (module docstring).

    :param num_envs: number of arms N, ≥ 1.
    :param robot: ``"puma560"`` or ``"prob"``.
    :param integrator: ``"rk4"`` (default) or ``"semi-implicit-euler"``.
    :param substep_controller: a :class:`BatchedSubStepController` of N arms, or ``None``.
    :param options: the other keyword arguments of :class:`~armbench.envs.tracking_env.TrackingEnv` (reference,
        episode_seconds, physics_dt, control_dt, initial_state, disturbance, observation, reward_weights,
        divergence_speed_factor, check_reference_limits); ``backend``/``model_source`` may only be
        ``"analytic"``/``"urdf"``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, robot: str = "puma560", integrator: str = "rk4",
                 substep_controller: BatchedSubStepController | None = None, **options: Any):
        if not (is_integer(num_envs) and num_envs >= 1):
            raise ValueError(f"TrackingVectorEnv: num_envs must be an integer >= 1, got {show(num_envs)}")
        for key, fixed in FIXED_OPTIONS.items():
            if key in options and options.pop(key) != fixed:
                raise ValueError(f"TrackingVectorEnv: {key} is fixed to {fixed!r} (the batched URDF plant); for "
                                 f"another {key} {SYNC_HINT}")
        if options.get("render_mode") is not None:
            raise ValueError(f"TrackingVectorEnv: render_mode {options['render_mode']!r}: the vector env does not "
                             f"render; {SYNC_HINT}")
        self.template = TrackingEnv(robot, integrator=integrator, **FIXED_OPTIONS, **options)
        tpl = self.template
        if tpl.locked:
            raise ValueError(f"TrackingVectorEnv: active_joints {tpl.active.tolist()} lock joints "
                             f"{list(tpl.locked)}; locked joints are not supported by the vector env; {SYNC_HINT}")
        for d in tpl.disturbances:  # a dry run, as the template's: refuse what the batched plant cannot do now
            if d.kind == "plant":
                probe = copy.copy(d)
                probe.reset(np.random.default_rng(0), tpl._disturbance_context())
                if probe.plant_options():
                    raise ValueError(f"TrackingVectorEnv: the {d.name!r} disturbance changes the plant's backend "
                                     f"options {sorted(probe.plant_options())}, which the batched plant does not "
                                     f"support; {SYNC_HINT}")
        model = tpl.plant_model
        if not isinstance(model, GeneratedUrdfModel):
            raise ValueError(f"TrackingVectorEnv: the plant model must be the generated URDF model, got "
                             f"{type(model).__name__}")
        n, N = tpl.n_dof, int(num_envs)
        self.num_envs = N
        self.robot, self.n_dof, self.integrator = tpl.robot, n, integrator
        self.limits, self.active, self.locked = tpl.limits, tpl.active, tpl.locked
        self.physics_dt, self.control_dt = tpl.physics_dt, tpl.control_dt
        self.decimation, self.episode_steps = tpl.decimation, tpl.episode_steps
        self.observation_terms, self.reward_weights = tpl.observation_terms, dict(tpl.reward_weights)
        self.divergence_speed = np.array(tpl.divergence_speed, dtype=np.float64)
        self.torque_scale = tpl.torque_scale
        self.plant_model = model
        self.single_observation_space = tpl.observation_space
        self.single_action_space = tpl.action_space
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self.render_mode = None
        self._all_active = len(self.active) == n
        self._kernel = model.step_kernel(integrator)
        self._k_nominal = model.constants[None, :]
        self._k = self._k_nominal
        self._reference = tpl._reference
        self._has_plant = any(d.kind == "plant" for d in tpl.disturbances)
        self._has_sensor = any(d.kind == "sensor" for d in tpl.disturbances)
        self._has_step_disturbance = any(d.kind in ("command", "torque") for d in tpl.disturbances)
        self._keys = list(tpl._disturbance_keys)
        self._step_keys = [k for k, d in zip(self._keys, tpl.disturbances, strict=True)
                           if d.kind in ("command", "torque")]
        self._disturbances = [copy.deepcopy(tpl.disturbances) for _ in range(N)] if tpl.disturbances else None
        self._ctx = tpl._disturbance_context() if tpl.disturbances else None
        self._draws = bool(tpl.disturbances) or callable(tpl._initial_state)
        self._substep = check_batched_substep_controller(substep_controller)
        self._rngs: list[np.random.Generator | None] = [None] * N
        self._ready = False
        shape = (N, n)
        self._q, self._qd = np.zeros(shape), np.zeros(shape)
        self._qm, self._qdm = self._q, self._qd
        self._ie = np.zeros(shape)
        self._prev_action = np.zeros((N, len(self.active)))
        self._count = np.zeros(N, dtype=np.int64)
        self._autoreset = np.zeros(N, dtype=bool)
        self._params: list[dict[str, Any]] = [{} for _ in range(N)]

    # -- controller -----------------------------------------------------------------------------------------------
    def controller_model(self, model: str = "plant") -> RobotModel:
        """The nominal model a controller of these arms is handed: ``"plant"`` the arms' own (the URDF model),
        ``"paper"`` the seed paper's (:meth:`TrackingEnv.controller_model`)."""
        return self.template.controller_model(model)

    @property
    def substep_controller(self) -> BatchedSubStepController | None:
        """The batched controller run at every physics step, or ``None``."""
        return self._substep

    def set_substep_controller(self, controller: BatchedSubStepController | None) -> BatchedSubStepController | None:
        """Run ``controller`` at every physics step from the next step on (``None``: none); returns the previous
        one. It is reset on every arm now."""
        previous, self._substep = self._substep, check_batched_substep_controller(controller)
        if self._substep is not None:
            self._substep.reset(np.ones(self.num_envs, dtype=bool))
        return previous

    # -- pieces -------------------------------------------------------------------------------------------------
    def reference(self, t: np.ndarray) -> BatchRef:
        """(q_d, qd_d, qdd_d) at the times ``t`` (s, (N,)), each (N, n); one evaluation when all times are equal
        (the same bits: the references' batch and single forms agree)."""
        if t.size and t.min() == t.max():
            shape = (t.size, self.n_dof)
            return tuple(np.broadcast_to(x, shape) for x in self._reference(float(t[0])))  # type: ignore[return-value]
        return sample(self._reference, t)

    def _measure(self, q: np.ndarray, qd: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured state of every arm (sensor disturbances of the arms ``rows`` applied, arm by arm)."""
        if not self._has_sensor:
            return q, qd
        qm, qdm = q.copy(), qd.copy()
        for i in rows:
            a, b = q[i], qd[i]
            for d in self._disturbances[i]:
                if d.kind == "sensor":
                    a, b = d.measure(a, b)
            qm[i], qdm[i] = a, b
        return qm, qdm

    def _observation(self, t: np.ndarray, ref: BatchRef | None = None) -> np.ndarray:
        q, qd = self._qm, self._qdm
        q_ref, qd_ref, qdd_ref = self.reference(t) if ref is None else ref
        terms = {"q": q, "qd": qd, "q_ref": q_ref, "qd_ref": qd_ref, "qdd_ref": qdd_ref, "e": q_ref - q,
                 "ed": qd_ref - qd, "ie": self._ie}
        if self._all_active:
            obs = np.concatenate([terms[name] for name in self.observation_terms], axis=1)
        else:
            obs = np.concatenate([terms[name][:, self.active] for name in self.observation_terms], axis=1)
        return np.clip(obs, -OBS_BOUND, OBS_BOUND, out=obs)

    def _reset_arms(self, mask: np.ndarray) -> dict[str, Any]:
        """Reset the arms where ``mask`` is True (their generators as they are); returns the reset info of those
        arms (Gymnasium's vector form)."""
        rows = np.flatnonzero(mask)
        N = self.num_envs
        tpl = self.template
        if self._draws:
            if self._has_plant and self._k.shape[0] == 1:
                self._k = np.repeat(self._k_nominal, N, axis=0)
            q0 = np.empty((rows.size, self.n_dof))
            qd0 = np.empty((rows.size, self.n_dof))
            for j, i in enumerate(rows):
                q0[j], qd0[j] = self._reset_arm(int(i))
        else:
            home = tpl._draw_initial(np.random.default_rng(0))  # a fixed initial state: no draw
            q0, qd0 = home
        self._q[rows], self._qd[rows] = q0, qd0
        self._count[rows] = 0
        self._ie[rows] = 0.0
        self._prev_action[rows] = 0.0
        self._autoreset[rows] = False
        if self._has_sensor:
            qm, qdm = self._measure(self._q, self._qd, rows)
            if self._qm is self._q:
                self._qm, self._qdm = self._q.copy(), self._qd.copy()
            self._qm[rows], self._qdm[rows] = qm[rows], qdm[rows]
        else:
            self._qm, self._qdm = self._q, self._qd
        if self._substep is not None:
            self._substep.reset(mask.copy())
        info: dict[str, Any] = {"time": np.zeros(N), "_time": mask.copy(), "diverged": np.zeros(N, dtype=bool),
                                "_diverged": mask.copy()}
        if self._disturbances is not None:
            params: dict[str, Any] = {}
            for i in rows:
                params = self._add_info(params, {"disturbance_parameters": self._params[i]}, int(i))
            info.update(params)
        return info

    def _reset_arm(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Arm i's draws, in the single env's order: disturbances, plant parameters, initial state."""
        tpl, rng = self.template, self._rngs[i]
        if rng is None:
            rng = self._rngs[i] = seeding.np_random(None)[0]
        if self._disturbances is not None:
            params = tpl._nominal_plant_params()
            for d in self._disturbances[i]:
                d.reset(rng, self._ctx)
            for d in self._disturbances[i]:
                if d.kind != "plant":
                    continue
                params = d.plant_params(params)
            if self._has_plant:
                self._k[i] = self.plant_model.with_params(params).constants
            self._params[i] = {k: d.episode_parameters() for k, d in zip(self._keys, self._disturbances[i],
                                                                           strict=True)}
        q0, qd0 = tpl._draw_initial(rng)
        return q0, qd0

    # -- gym API ------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every arm (or those of ``options["reset_mask"]``); ``seed``: arm i's generator is seeded with
        ``seed + i`` (module docstring). Returns ``(obs (N, k·n_active), info)``."""
        N = self.num_envs
        mask = np.ones(N, dtype=bool)
        options = dict(options or {})
        if "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (N,)):
                raise ValueError(f"TrackingVectorEnv: options['reset_mask'] must be a bool array of shape ({N},), "
                                 f"got {show(mask)}")
            if not mask.any():
                raise ValueError("TrackingVectorEnv: options['reset_mask'] must have at least one True entry")
        if options:
            raise ValueError(f"TrackingVectorEnv: reset() takes only the option 'reset_mask', got {show(options)}")
        if seed is not None:
            if not (is_integer(seed) and seed >= 0):
                raise ValueError(f"TrackingVectorEnv: reset()'s seed must be None or an integer >= 0, got "
                                 f"{show(seed)}")
            if self._draws:  # without any draw the generators are never used
                for i in np.flatnonzero(mask):
                    self._rngs[i] = seeding.np_random(int(seed) + int(i))[0]
        if not self._ready and not mask.all():
            raise ValueError("TrackingVectorEnv: the first reset() must reset every arm (no reset_mask)")
        self._ready = False
        info = self._reset_arms(mask)
        self._ready = True
        return self._observation(self._count * self.control_dt), info

    def _check_actions(self, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        try:
            raw = np.asarray(actions)
        except (TypeError, ValueError):  # e.g. a ragged list
            raw = np.asarray(None)
        if raw.dtype.kind not in "iuf":
            raise ValueError(f"TrackingVectorEnv: actions must be real numbers (normalised torques in [-1, 1]), got "
                             f"{KIND_NAMES.get(raw.dtype.kind, 'objects')}: {show(actions)}")
        a = np.asarray(raw, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"TrackingVectorEnv: actions must have shape {self.action_space.shape} (arms × "
                             f"normalised torques of joints {self.active.tolist()}), got shape {a.shape}")
        finite = np.isfinite(a).all(axis=1)
        if not finite.all():
            bad = np.flatnonzero(~finite)
            raise ValueError(f"TrackingVectorEnv: actions must be finite; arm(s) {bad[:8].tolist()} got "
                             f"{a[bad[0]].tolist()}")
        clipped = np.clip(a, -1.0, 1.0)
        return clipped, np.count_nonzero(clipped != a, axis=1)

    def step(self, actions: Any):
        """One control step of every arm (the autoreset ones reset instead): ``(obs, reward, terminated,
        truncated, info)``, arrays over the N arms."""
        if not self._ready:
            raise gym.error.ResetNeeded("TrackingVectorEnv: call reset() before step() (never reset, or a "
                                        "previous step or reset raised midway)")
        a, n_clipped = self._check_actions(actions)
        self._ready = False
        out = self._step(a, n_clipped)
        self._ready = True
        return out

    def _step(self, a: np.ndarray, n_clipped: np.ndarray):
        N, n, dec, dt = self.num_envs, self.n_dof, self.decimation, self.physics_dt
        resetting = self._autoreset.copy()
        stepping = ~resetting
        if self._all_active:
            tau_action = a * self.torque_scale
        else:
            tau_action = np.zeros((N, n))
            tau_action[:, self.active] = a * self.torque_scale
        commanded, applied = np.zeros((N, n)), np.zeros((N, n))
        dist_sums = {k: np.zeros((N, n)) for k in self._step_keys}
        alive = stepping.copy()
        q, qd = self._q, self._qd
        for j in range(dec):
            t = (self._count * dec + j) * dt
            tau = tau_action
            if self._substep is not None:
                qm, qdm = self._measure(q, qd, np.flatnonzero(alive))  # a fresh measurement at every physics step
                tau_sub = np.asarray(self._substep.torque(t, qm, qdm, self.reference(t)), dtype=np.float64)
                if tau_sub.shape != (N, n):
                    raise ValueError(f"TrackingVectorEnv: the sub-step controller's torque must have shape {(N, n)} "
                                     f"(N·m, every arm and joint), got {tau_sub.shape}")
                tau = tau + tau_sub
            np.add(commanded, tau, out=commanded, where=alive[:, None])
            if self._has_step_disturbance:
                tau = self._disturb(t, q, qd, tau, alive, dist_sums)
            np.add(applied, tau, out=applied, where=alive[:, None])
            if not (tau.flags.c_contiguous and tau.flags.writeable):
                tau = np.ascontiguousarray(tau)
            self._kernel(q, qd, tau, dt, self._k, self.divergence_speed, alive)
        diverged = stepping & ~alive
        self._count[stepping] += 1
        t_end = self._count * self.control_dt
        ref = self.reference(t_end)
        error = ref[0] - q
        self._ie = np.where(stepping[:, None], self._ie + error * self.control_dt, self._ie)
        if self._has_sensor:
            qm, qdm = self._measure(q, qd, np.flatnonzero(stepping))
            if self._qm is self._q:
                self._qm, self._qdm = q.copy(), qd.copy()
            self._qm[stepping], self._qdm[stepping] = qm[stepping], qdm[stepping]
        else:
            self._qm, self._qdm = q, qd
        w = self.reward_weights
        e_a = error if self._all_active else error[:, self.active]
        da = a - self._prev_action
        reward = -(w["error"] * (e_a * e_a).sum(axis=1) + w["effort"] * (a * a).sum(axis=1)
                   + w["rate"] * (da * da).sum(axis=1))
        reward[~np.isfinite(reward)] = -1e6  # cannot happen with a finite state, kept as a guard
        reward[diverged] -= DIVERGED_PENALTY
        self._prev_action[stepping] = a[stepping]
        truncated = stepping & ~diverged & (self._count >= self.episode_steps)
        terminated = diverged.copy()
        obs = self._observation(t_end, ref)
        info = {
            "time": t_end, "_time": stepping,
            "tracking_error": error, "_tracking_error": stepping,
            "commanded_torque": commanded / dec, "_commanded_torque": stepping,
            "applied_torque": applied / dec, "_applied_torque": stepping,
            "disturbances": {**{k: v / dec for k, v in dist_sums.items()},
                             **{f"_{k}": stepping for k in dist_sums}},
            "_disturbances": stepping,
            "action_clipped": n_clipped, "_action_clipped": stepping,
            "diverged": diverged, "_diverged": stepping,
        }
        if resetting.any():
            reset_obs_info = self._reset_arms(resetting)
            obs[resetting] = self._observation(self._count * self.control_dt)[resetting]
            reward[resetting] = 0.0
            info["time"] = np.where(resetting, 0.0, t_end)
            info["_time"] = info["_diverged"] = np.ones(N, dtype=bool)
            info["diverged"] = diverged  # False on the resetting arms
            if "disturbance_parameters" in reset_obs_info:
                info["disturbance_parameters"] = reset_obs_info["disturbance_parameters"]
                info["_disturbance_parameters"] = reset_obs_info["_disturbance_parameters"]
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    def _disturb(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, alive: np.ndarray,
                 sums: dict[str, np.ndarray]) -> np.ndarray:
        """The applied torque after every arm's command and torque disturbances (a loop over the live arms)."""
        out = np.array(tau, dtype=np.float64)
        for i in np.flatnonzero(alive):
            ti, tau_i = float(t[i]), out[i]
            for key, d in zip(self._keys, self._disturbances[i], strict=True):
                if d.kind == "command":
                    new = d.command(ti, tau_i)
                    sums[key][i] += new - tau_i
                    tau_i = new
            for key, d in zip(self._keys, self._disturbances[i], strict=True):
                if d.kind == "torque":
                    added = d.torque(ti, q[i], qd[i])
                    sums[key][i] += added
                    tau_i = tau_i + added
            out[i] = tau_i
        return out

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the true q (rad) and q̇ (rad/s) of every arm, (N, n) (the last finite state of an arm that
        diverged)."""
        return self._q.copy(), self._qd.copy()

    @property
    def time(self) -> np.ndarray:
        """Each arm's episode time, s, (N,)."""
        return self._count * self.control_dt

    def close(self, **kwargs: Any) -> None:
        self._ready = False
        self.template.close()
