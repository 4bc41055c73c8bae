"""Additive joint-torque disturbances (kind ``"torque"``).

Every class here adds a joint torque (N·m, shape ``(n,)``) during each physics step, evaluated at the time ``t``
of the step's start (so a continuous d(t) is applied zero-order held over the step). Every magnitude is a
scalar (the same on every selected joint) or a per-joint sequence, and every class has a ``joints`` field:
``None`` (all joints) or 0-based joint indices; only those joints get the torque. A per-joint magnitude lists
one value per *selected* joint, in the order of ``joints`` (``n`` values when ``joints`` is ``None``).
Any numeric parameter may be a :class:`~armbench.envs.disturbances.base.Range` (drawn again at each reset);
``joints`` may not.

The seed disturbances
---------------------
- ``"constant"`` (:class:`ConstantTorque`): seed 002's d1 = 3 N·m (Section IV, Table 1).
- ``"seed002-d2"`` (:class:`Seed002D2`): d2(t) = 3 + sin t / (1 + t), also seed 002's nominal "total system
  disturbance" d of its main simulation; ``"seed002-d3"`` (:class:`Seed002D3`): d3(t) = 3 + t / (1 + t). The
  seed adds d to the torque of every joint (τ_i + d_i in eq 37 and the five joint equations after it;
  M q̈ + C q̇ + G = τ + d in eq 61); t is the episode time, s.
- ``"band-limited-noise"`` (:class:`BandLimitedNoise`): seeds 001 and 003's external disturbance, MATLAB/Simulink's
  Band-Limited White Noise block, sample time 0.1 s (seed 001).

Level of the seeds' band-limited noise
--------------------------------------
Seeds 001 and 003 test with "band limited white noise with a predefined 40% of relative to the input signal
amplitude" (seed 001 Section IV, seed 003 Section IV), described a few lines later as "40% the power of input
signal", and give neither the block's *Noise power* setting nor which signal the 40% refers to (their input
signal is a step or ramp joint reference in rad, while the noise is an external torque). armbench reads it as:
**the noise's standard deviation (its RMS: the block's output has zero mean) is** ``level`` **= 0.4 times a
per-joint torque** ``amplitude`` **(N·m), by default each joint's torque limit** (``ctx.torque_limit``: the
amplitude the input torque can reach). Why: (1) two of the four sentences say "relative to the input signal
amplitude", and a ratio of amplitudes of two zero-mean signals is the ratio of their RMS values; (2) a noise
*torque* must be relative to a torque, and the torque limit is the one per-joint torque scale every robot has
whatever the controller, so the level is a dimensionless knob that means the same on the PUMA 560 and the P-Rob;
(3) the other reading, a 40% *power* ratio (variance = 0.4 · amplitude²), is ``level = sqrt(0.4) ≈ 0.632``. Note
that the default is a strong disturbance (σ = 0.4 · peak torque on every joint, e.g. 74.6 N·m on the PUMA's
joint 2): pass a smaller ``amplitude`` (e.g. the seed-002 level 3 N·m) or ``level`` for a milder one.

The level may instead be given directly, as ``std`` (N·m) or as Simulink's ``power`` (the height of the noise's
power spectral density, N²·m²·s; the block's samples have variance ``power / sample_time``). Exactly one of
``std``, ``power``, ``level`` may be given (none: ``level = 0.4``); ``amplitude`` goes only with ``level``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from armbench.core.scenarios import NOISE_LEVEL
from armbench.envs.disturbances.base import Disturbance, DisturbanceContext, Magnitude, Range, parameter
from armbench.envs.fused import friction_torque

FLOAT64 = np.dtype(np.float64)

#: times within this many seconds of a switching time count as having reached it (float time steps)
TIME_EPS = 1e-9

Scalar = float | int
Joints = int | Sequence[int] | None
"""``None`` (all joints) or 0-based joint indices."""


def joints_parameter() -> Any:
    """The ``joints`` field, declared last by every joint-torque disturbance (checked by
    :meth:`JointTorqueDisturbance._check_joints`; never a Range)."""
    return parameter(None, "None = all, else 0-based joint indices", shape=None)


def _switch_times(t_start: float, duration: float) -> tuple[float, float]:
    """``(on, off)``: the physics step starting at t lies in [t_start, t_start + duration), s, iff on <= t < off
    (shifted by :data:`TIME_EPS`, so a duration of k physics steps hits exactly k steps)."""
    return float(t_start) - TIME_EPS, float(t_start) + float(duration) - TIME_EPS


class JointTorqueDisturbance(Disturbance):
    """Base of the additive joint-torque disturbances: handles ``joints`` (see the module docstring)."""

    kind: ClassVar[str] = "torque"

    joints: Any  # declared last by every subclass, with joints_parameter()

    def __post_init__(self) -> None:
        self._check_joints()
        super().__post_init__()

    def _check_joints(self) -> None:
        j = self.joints
        if j is None:
            return
        if isinstance(j, (numbers.Integral, np.integer)) and not isinstance(j, (bool, np.bool_)):
            j = [j]
        if isinstance(j, Range) or not isinstance(j, (list, tuple, np.ndarray)):
            self._fail("joints", f"must be None (all joints) or a list of 0-based joint indices; got {j!r}")
        if len(j) == 0 or any(isinstance(x, (bool, np.bool_)) or not isinstance(x, (numbers.Integral, np.integer))
                              for x in j):
            self._fail("joints", f"must be a non-empty list of integer joint indices (0-based); got {j!r}")
        if any(int(x) < 0 for x in j) or len(set(int(x) for x in j)) != len(j):
            self._fail("joints", f"must list distinct non-negative (0-based) joint indices; got {j!r}")
        self.joints = tuple(int(x) for x in j)

    def _vector_length(self) -> int | None:
        return None if self.joints is None else len(self.joints)

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        n = ctx.n_dof
        if self.joints is not None and max(self.joints) >= n:
            self._fail("joints", f"has index {max(self.joints)} but the robot has {n} joints (0…{n - 1})")
        self._n = n
        self._idx = np.arange(n) if self.joints is None else np.asarray(self.joints, dtype=np.intp)

    def _per_selected(self, field: str) -> np.ndarray:
        """This episode's per-joint ``field``, one value per selected joint."""
        return self._vector(field, len(self._idx), "selected joint")

    def _spread(self, values: Any) -> np.ndarray:
        """An ``(n,)`` array: ``values`` on the selected joints, 0 elsewhere."""
        out = np.zeros(self._n)
        out[self._idx] = values
        return out

    def _selected(self, field: str) -> np.ndarray:
        """This episode's per-joint ``field`` as an ``(n,)`` array: the values on the selected joints, 0 elsewhere."""
        return self._spread(self._per_selected(field))

    def _zero(self) -> np.ndarray:
        return np.zeros(self._n)


# -------------------------------------------------------------------------------------------------------------
# deterministic torques
# -------------------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class ConstantTorque(JointTorqueDisturbance):
    """A constant joint torque (seed 002's d1 = 3 N·m).

    :param value: N·m, scalar or per selected joint (default 3.0, seed 002's d1).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    value: Magnitude = parameter(3.0, "N·m, scalar or per selected joint", shape="vector")
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "constant"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._tau = self._selected("value")

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._tau.copy()


@dataclasses.dataclass
class Seed002TimeVarying(JointTorqueDisturbance):
    """Base of seed 002's time-varying disturbances ``offset + gain · f(t)`` (not registered itself; see
    :class:`Seed002D2`, :class:`Seed002D3`). With the defaults it is exactly the seed's d(t).

    :param offset: N·m, scalar or per selected joint (default 3.0, the seed's).
    :param gain: N·m, factor on f(t), scalar or per selected joint (default 1.0, the seed's).
    :param joints: ``None`` (all joints, as in the seed) or 0-based joint indices.
    """

    offset: Magnitude = parameter(3.0, "N·m, scalar or per selected joint", shape="vector")
    gain: Magnitude = parameter(1.0, "N·m, scalar or per selected joint", shape="vector")
    joints: Joints = joints_parameter()

    @staticmethod
    def shape(t: float) -> float:
        """f(t), dimensionless."""
        raise NotImplementedError

    def __post_init__(self) -> None:
        if type(self) is Seed002TimeVarying:
            raise TypeError("Seed002TimeVarying is a base class: use Seed002D2 ('seed002-d2') or Seed002D3 "
                            "('seed002-d3')")
        super().__post_init__()

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._offset = self._selected("offset")
        self._gain = self._selected("gain")

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._offset + self._gain * self.shape(t)


@dataclasses.dataclass
class Seed002D2(Seed002TimeVarying):
    """Seed 002's d2(t) = 3 + sin t / (1 + t) N·m on every joint (t: episode time, s), as
    ``offset + gain · sin t / (1 + t)``.

    :param offset: N·m, scalar or per selected joint (default 3.0, the seed's).
    :param gain: N·m, scalar or per selected joint (default 1.0, the seed's).
    :param joints: ``None`` (all joints, as in the seed) or 0-based joint indices.
    """

    name: ClassVar[str] = "seed002-d2"

    @staticmethod
    def shape(t: float) -> float:
        return math.sin(t) / (1.0 + t)


@dataclasses.dataclass
class Seed002D3(Seed002TimeVarying):
    """Seed 002's d3(t) = 3 + t / (1 + t) N·m on every joint (t: episode time, s), as
    ``offset + gain · t / (1 + t)``.

    :param offset: N·m, scalar or per selected joint (default 3.0, the seed's).
    :param gain: N·m, scalar or per selected joint (default 1.0, the seed's).
    :param joints: ``None`` (all joints, as in the seed) or 0-based joint indices.
    """

    name: ClassVar[str] = "seed002-d3"

    @staticmethod
    def shape(t: float) -> float:
        return t / (1.0 + t)


@dataclasses.dataclass
class StepTorque(JointTorqueDisturbance):
    """A torque step: 0 before ``t_start``, ``value`` from ``t_start`` on (every step starting at t ≥ t_start).

    :param value: N·m, scalar or per selected joint (default 3.0, the seed-002 level).
    :param t_start: s, episode time of the step (default 1.0).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    value: Magnitude = parameter(3.0, "N·m, scalar or per selected joint", shape="vector")
    t_start: Scalar | Range = parameter(1.0, "s, >= 0", minimum=0.0)
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "step"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._tau = self._selected("value")
        self._t_on, self._t_off = _switch_times(self.param("t_start"), math.inf)

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._tau.copy() if self._t_on <= t < self._t_off else self._zero()


@dataclasses.dataclass
class ImpulseTorque(JointTorqueDisturbance):
    """A torque pulse: ``value`` during [t_start, t_start + duration), 0 otherwise. The step starting at t is
    in the pulse if t_start ≤ t < t_start + duration, so a duration of k physics steps hits exactly k steps
    (its impulse is value · duration, N·m·s).

    :param value: N·m, scalar or per selected joint (default 3.0, the seed-002 level).
    :param t_start: s, episode time of the pulse's start (default 1.0).
    :param duration: s, > 0 (default ``None``: one physics step, ``ctx.physics_dt``).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    value: Magnitude = parameter(3.0, "N·m, scalar or per selected joint", shape="vector")
    t_start: Scalar | Range = parameter(1.0, "s, >= 0", minimum=0.0)
    duration: Scalar | Range | None = parameter(None, "s, > 0; None = one physics step", minimum=0.0, strict=True,
                                                optional=True)
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "impulse"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._tau = self._selected("value")
        duration = self.param("duration")
        self._t_on, self._t_off = _switch_times(self.param("t_start"), ctx.physics_dt if duration is None
                                                else duration)

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._tau.copy() if self._t_on <= t < self._t_off else self._zero()


@dataclasses.dataclass
class SinusoidTorque(JointTorqueDisturbance):
    """A sinusoidal torque ``offset + amplitude · sin(2π · frequency · t + phase)``.

    :param amplitude: N·m, >= 0, scalar or per selected joint (default 3.0, the seed-002 level).
    :param frequency: Hz, >= 0, scalar or per selected joint (default 0.5).
    :param phase: rad, scalar or per selected joint (default 0.0).
    :param offset: N·m, scalar or per selected joint (default 0.0).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    amplitude: Magnitude = parameter(3.0, "N·m, >= 0, scalar or per selected joint", shape="vector", minimum=0.0)
    frequency: Magnitude = parameter(0.5, "Hz, >= 0, scalar or per selected joint", shape="vector", minimum=0.0)
    phase: Magnitude = parameter(0.0, "rad, scalar or per selected joint", shape="vector")
    offset: Magnitude = parameter(0.0, "N·m, scalar or per selected joint", shape="vector")
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "sinusoid"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._amp = self._selected("amplitude")
        self._omega = 2.0 * math.pi * self._selected("frequency")
        self._phase = self._selected("phase")
        self._offset = self._selected("offset")

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._offset + self._amp * np.sin(self._omega * t + self._phase)


# -------------------------------------------------------------------------------------------------------------
# noise
# -------------------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class BandLimitedNoise(JointTorqueDisturbance):
    """MATLAB/Simulink's Band-Limited White Noise block as a joint torque (seeds 001, 003).

    Independent zero-mean Gaussian samples, one per selected joint, each held (zero-order) for ``sample_time``:
    the k-th sample is applied during every physics step starting in [k·Ts, (k+1)·Ts), from k = 0 at t = 0 (a
    boundary inside a physics step takes effect at the next step). The samples' standard deviation σ comes from
    exactly one of (see the module docstring for the reading of the seeds' "40%"):

    - ``level`` (dimensionless, >= 0; the default, 0.4, when none of the three is given):
      σ = level · ``amplitude``;
    - ``std``: σ in N·m;
    - ``power``: Simulink's *Noise power* (PSD height), N²·m²·s: σ² = power / sample_time.

    :param std: N·m, >= 0, scalar or per selected joint (default ``None``).
    :param power: N²·m²·s, >= 0, scalar or per selected joint (default ``None``).
    :param level: dimensionless, >= 0, scalar or per selected joint (default ``None`` → 0.4 if neither ``std``
        nor ``power`` is given).
    :param amplitude: N·m, >= 0, scalar or per selected joint, only with ``level`` (default ``None``: each
        joint's torque limit, ``ctx.torque_limit``).
    :param sample_time: s, > 0 (default 0.1, seed 001's Ts).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    std: Magnitude | None = parameter(
        None, "N·m, >= 0, scalar or per selected joint; one of std/power/level",
        shape="vector", minimum=0.0, optional=True)
    power: Magnitude | None = parameter(
        None, "N²·m²·s (Simulink noise power, sample variance = power/sample_time); one of std/power/level",
        shape="vector", minimum=0.0, optional=True)
    level: Magnitude | None = parameter(
        None, "dimensionless, std = level·amplitude; one of std/power/level, 0.4 if none is given",
        shape="vector", minimum=0.0, optional=True)
    amplitude: Magnitude | None = parameter(
        None, "N·m, only with level; None = each joint's torque limit", shape="vector", minimum=0.0, optional=True)
    sample_time: Scalar | Range = parameter(0.1, "s, > 0", minimum=0.0, strict=True)
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "band-limited-noise"

    def _check_combination(self) -> None:
        given = [f for f in ("std", "power", "level") if getattr(self, f) is not None]
        if len(given) > 1:
            self._fail(given[1], f"conflicts with {given[0]!r}: give exactly one of 'std', 'power', 'level'")
        if self.amplitude is not None and given and given[0] != "level":
            self._fail("amplitude", f"goes only with 'level' (std = level·amplitude), not with {given[0]!r}")
        if not given:
            self.level = NOISE_LEVEL

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        ts = float(self.param("sample_time"))
        if self.param("std") is not None:
            sigma = self._per_selected("std")
        elif self.param("power") is not None:
            sigma = np.sqrt(self._per_selected("power") / ts)
        else:
            amp = (np.asarray(ctx.torque_limit, dtype=np.float64)[self._idx] if self.param("amplitude") is None
                   else self._per_selected("amplitude"))
            sigma = self._per_selected("level") * amp
        self.sigma = self._spread(sigma)
        self._sigma_sel = sigma
        self._inv_ts = 1.0 / ts
        self._hold_index = -1
        self._hold = self._zero()

    def episode_parameters(self) -> dict[str, Any]:
        out = super().episode_parameters()
        out["sigma"] = self.sigma.tolist()  # the samples' standard deviation per joint, N·m
        return out

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        k = math.floor(t * self._inv_ts + 1e-6)  # index of the hold interval containing t
        if k != self._hold_index:
            self._hold_index = k
            self._hold = self._spread(self._sigma_sel * self._rng.standard_normal(len(self._idx)))
        return self._hold.copy()


# -------------------------------------------------------------------------------------------------------------
# state-dependent torques
# -------------------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class JointFriction(JointTorqueDisturbance):
    """Unmodelled joint friction, from the true joint speed q̇:
    τ = −viscous · q̇ − coulomb · tanh(q̇ / velocity_scale), always opposing the motion (0 at rest).

    :param viscous: N·m·s/rad, >= 0, scalar or per selected joint (default 0.5).
    :param coulomb: N·m, >= 0, scalar or per selected joint (default 1.0).
    :param velocity_scale: rad/s, > 0, scalar or per selected joint: the speed over which the Coulomb term's
        smooth sign rises (tanh(1) = 76% of ``coulomb`` at q̇ = velocity_scale; default 0.01).
    :param joints: ``None`` (all joints) or 0-based joint indices.
    """

    viscous: Magnitude = parameter(0.5, "N·m·s/rad, >= 0, scalar or per selected joint", shape="vector",
                                   minimum=0.0)
    coulomb: Magnitude = parameter(1.0, "N·m, >= 0, scalar or per selected joint", shape="vector", minimum=0.0)
    velocity_scale: Magnitude = parameter(0.01, "rad/s, > 0, scalar or per selected joint", shape="vector",
                                          minimum=0.0, strict=True)
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "friction"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._b = self._selected("viscous")
        self._neg_b = -self._b
        self._c = self._selected("coulomb")
        self._inv_vs = self._spread(1.0 / self._per_selected("velocity_scale"))
        self._shape = (self._n,)

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        smooth_sign = np.tanh(qd * self._inv_vs)
        if type(qd) is np.ndarray and qd.dtype is FLOAT64 and qd.shape == self._shape:
            out = np.empty(self._shape)
            friction_torque(self._neg_b, qd, self._c, smooth_sign, out)  # the expression below, one compiled call
            return out
        return self._neg_b * qd - self._c * smooth_sign


@dataclasses.dataclass
class EndEffectorWrench(JointTorqueDisturbance):
    """A force and moment on the end effector (tool frame origin), in world axes, mapped to the joints by the
    geometric Jacobian: τ = J(q)ᵀ · (force; moment), J = ``ctx.jacobian(q)`` (6, n) with rows (v; ω). Active
    during [t_start, t_start + duration) (``duration`` ``None``: to the end of the episode).

    The moment field is called ``moment``, not ``torque``: a field named ``torque`` would hide the
    :meth:`torque` method of the disturbance interface.

    :param force: N, 3 numbers (x, y, z) in world axes (default (0, 0, −10): about a 1 kg weight).
    :param moment: N·m, 3 numbers (x, y, z) in world axes (default (0, 0, 0)).
    :param t_start: s, >= 0 (default 0.0).
    :param duration: s, > 0, or ``None``: until the end (default ``None``).
    :param joints: ``None`` (all joints) or 0-based indices of the joints that feel the wrench.
    """

    force: Sequence[float] | Range = parameter((0.0, 0.0, -10.0), "N, (x, y, z) in world axes", shape="3")
    moment: Sequence[float] | Range = parameter((0.0, 0.0, 0.0), "N·m, (x, y, z) in world axes", shape="3")
    t_start: Scalar | Range = parameter(0.0, "s, >= 0", minimum=0.0)
    duration: Scalar | Range | None = parameter(None, "s, > 0; None = until the end", minimum=0.0, strict=True,
                                                optional=True)
    joints: Joints = joints_parameter()

    name: ClassVar[str] = "ee-wrench"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self._wrench = np.concatenate([np.asarray(self.param("force"), dtype=np.float64).reshape(3),
                                       np.asarray(self.param("moment"), dtype=np.float64).reshape(3)])
        duration = self.param("duration")
        self._t_on, self._t_off = _switch_times(self.param("t_start"), math.inf if duration is None else duration)
        self._mask = self._spread(1.0)
        self._jac_shape = (6, ctx.n_dof)

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if not self._t_on <= t < self._t_off:
            return self._zero()
        jac = np.asarray(self._ctx.jacobian(q))
        if jac.shape != self._jac_shape:
            raise ValueError(f"disturbance {self.name!r}: ctx.jacobian(q) must return shape {self._jac_shape} "
                             f"(rows v; ω), got {jac.shape}")
        return (self._wrench @ jac) * self._mask
