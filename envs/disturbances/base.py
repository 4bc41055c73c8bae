"""The disturbance interface: small composable classes the tracking environment applies at every physics step.

Four kinds, applied by :class:`armbench.envs.tracking_env.TrackingEnv` in this order at every physics step
(``t`` is the time at the start of the step, s):

1. ``"command"``: transforms the commanded joint torque into the torque the actuators deliver
   (:meth:`Disturbance.command`; input delay, torque saturation), in the order given;
2. ``"torque"``: adds a joint torque (:meth:`Disturbance.torque`; constant, time-varying, noise, friction,
   an end-effector wrench through Jᵀ), summed;
3. ``"plant"``: changes the plant at :meth:`reset` (:meth:`Disturbance.plant_params` and
   :meth:`Disturbance.plant_options`; parameter uncertainty, payload);
4. ``"sensor"``: corrupts the measured state the observation is made from (:meth:`Disturbance.measure`).

Every numeric parameter of every disturbance (not ``joints``) may be given as a :class:`Range` ``(low, high)``:
it is then drawn again, uniformly, at each episode's reset (domain randomisation). Every random draw comes from
the generator handed to :meth:`reset` (the environment's seeded ``np_random``), never from a global RNG.

A disturbance class is a dataclass deriving from :class:`Disturbance` whose fields are its parameters, each
declared with :func:`parameter` (default, unit and meaning, check): the base class checks them at construction,
draws the Range ones at every reset and reports them (:meth:`Disturbance.episode_parameters`,
:meth:`Disturbance.describe_parameters`).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, NoReturn

import numpy as np
from armbench.envs.dynamics import ParameterSet

KINDS = ("command", "torque", "plant", "sensor")


@dataclasses.dataclass(frozen=True)
class Range:
    """A parameter drawn uniformly in ``[low, high]`` at every reset. ``low``/``high`` may be scalars or per-joint
    sequences of the same length."""

    low: Any
    high: Any

    def __post_init__(self):
        ends = []
        for end in (self.low, self.high):
            try:
                raw = np.asarray(end)
            except (TypeError, ValueError):  # e.g. a ragged list
                raw = np.asarray(None)
            if raw.dtype.kind not in "iuf" or raw.ndim > 1:
                raise ValueError(f"Range needs real numbers (or flat lists of them) as low and high, got low="
                                 f"{self.low!r}, high={self.high!r}")
            ends.append(np.asarray(raw, dtype=np.float64))
        lo, hi = ends
        if lo.shape != hi.shape or np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)) or np.any(lo > hi):
            raise ValueError(f"Range needs finite low <= high of the same shape, got low={self.low}, high={self.high}")

    def draw(self, rng: np.random.Generator) -> float | np.ndarray:
        """One ``rng.uniform(low, high)`` draw: a float for scalar bounds, an array for per-joint ones."""
        value = rng.uniform(np.asarray(self.low, dtype=np.float64), np.asarray(self.high, dtype=np.float64))
        return float(value) if np.ndim(value) == 0 else np.asarray(value)


Magnitude = float | Sequence[float] | Range
"""A parameter given as a scalar, a per-joint sequence or a :class:`Range` of either."""


@dataclasses.dataclass(frozen=True)
class Check:
    """How a numeric parameter (or each end of a :class:`Range` of it) is checked at construction.

    :param shape: ``"scalar"``, ``"vector"`` (a scalar or a flat sequence, one value per joint) or ``"3"``
        (exactly 3 numbers).
    :param minimum: lower bound (``strict``: exclusive); ``None``: none.
    :param integer: only Python/NumPy integers.
    :param optional: ``None`` is accepted.
    :param maximum: upper bound (inclusive); ``None``: none.
    """

    shape: str = "scalar"
    minimum: float | None = None
    strict: bool = False
    integer: bool = False
    optional: bool = False
    maximum: float | None = None


def parameter(default: Any, unit: str, *, shape: str | None = "scalar", minimum: float | None = None,
              strict: bool = False, integer: bool = False, optional: bool = False,
              maximum: float | None = None) -> Any:
    """The dataclass field of a disturbance parameter: its default, its unit and meaning (listed in error messages
    by :meth:`Disturbance.describe_parameters`) and its :class:`Check` (the keyword arguments).
    ``shape=None``: not a number, the class checks it itself (e.g. ``joints``)."""
    check = None if shape is None else Check(shape, minimum, strict, integer, optional, maximum)
    return dataclasses.field(default=default, metadata={"unit": unit, "check": check})


@dataclasses.dataclass
class DisturbanceContext:
    """What a disturbance may know about the task at reset.

    :param robot: ``"puma560"`` or ``"prob"``.
    :param backend: ``"pybullet"`` or ``"analytic"``.
    :param n_dof: number of joints.
    :param physics_dt: physics step, s (disturbances are evaluated once per physics step).
    :param torque_limit: each joint's torque limit, N·m.
    :param jacobian: ``q -> J`` (6, n): geometric Jacobian of the end-effector frame, rows (v; ω) in world axes.
    :param plant_params: the nominal parameter set of the plant's model (the seed model's on the analytic
        backend, the URDF model's ``mass_scale_i``/``rotor_i`` on PyBullet).
    """

    robot: str
    backend: str
    n_dof: int
    physics_dt: float
    torque_limit: np.ndarray
    jacobian: Callable[[np.ndarray], np.ndarray]
    plant_params: ParameterSet


class Disturbance:
    """Base class of every disturbance. Subclasses are dataclasses whose fields are their parameters (declared with
    :func:`parameter`; any numeric one may be a :class:`Range`), set :attr:`name` (the registry key) and
    :attr:`kind`, and override the method of their kind.

    Construction checks the parameters (:meth:`__post_init__`); after :meth:`reset`, :meth:`param` returns a
    parameter's value for this episode (Ranges drawn).
    """

    name: ClassVar[str]
    kind: ClassVar[str]

    # -- construction-time checks -----------------------------------------------------------------------------
    def __post_init__(self) -> None:
        """Check the parameters: :meth:`_check_combination`, then every field with a :class:`Check`, in field
        order. Subclasses extend it."""
        self._check_combination()
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            check = f.metadata.get("check")
            if check is not None:
                self._check_real(f.name, check)

    def _check_combination(self) -> None:
        """Checks between parameters, and defaults that depend on which ones were given (none by default)."""

    def _vector_length(self) -> int | None:
        """The length a ``"vector"`` parameter must have, if known before reset (``None``: checked at reset)."""
        return None

    @classmethod
    def describe_parameters(cls) -> str:
        """``name (unit; default …)`` of every parameter, for error messages."""
        parts = []
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            unit = f.metadata.get("unit", "")
            parts.append(f"{f.name} ({unit + '; ' if unit else ''}default {f.default!r})")
        return ", ".join(parts)

    def _fail(self, field: str, problem: str) -> NoReturn:
        raise ValueError(
            f"disturbance {self.name!r}: parameter {field!r} {problem}. "
            f"Accepted parameters of {self.name!r}: {self.describe_parameters()}"
        )

    def _check_real(self, field: str, check: Check) -> None:
        """Check that field ``field`` is a finite real (or a Range of them) as ``check`` says."""
        value = getattr(self, field)
        if value is None:
            if check.optional:
                return
            self._fail(field, "must be given (got None)")
        if isinstance(value, Range):
            for end in ("low", "high"):
                self._check_number(field, getattr(value, end), check, f" (the Range's {end})")
        else:
            self._check_number(field, value, check, "")

    def _check_number(self, field: str, value: Any, check: Check, where: str) -> None:
        def bad_type(x):
            return isinstance(x, (bool, np.bool_, str, bytes)) or not isinstance(x, numbers.Real)

        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        items = value if isinstance(value, (list, tuple, np.ndarray)) else None
        if items is None:
            if bad_type(value):
                self._fail(field, f"must be a real number{where}; got {type(value).__name__} {value!r}")
            if check.shape == "3":
                self._fail(field, f"must be 3 numbers (x, y, z){where}; got {value!r}")
        else:
            arr = np.asarray(value, dtype=object)
            if arr.ndim != 1 or arr.size == 0 or any(bad_type(x) for x in arr):
                self._fail(field, f"must be a real number or a flat, non-empty list of real numbers{where}; "
                                  f"got {value!r}")
            if check.shape == "scalar":
                self._fail(field, f"must be a single number, not a sequence{where}; got {value!r}")
            if check.shape == "3" and arr.size != 3:
                self._fail(field, f"must be 3 numbers (x, y, z){where}; got {arr.size}: {value!r}")
            length = self._vector_length()
            if check.shape == "vector" and length is not None and arr.size != length:
                self._fail(field, f"lists one value per selected joint: expected {length} values (joints="
                                  f"{getattr(self, 'joints', None)!r}){where}, got {arr.size}: {value!r}")
        flat = np.atleast_1d(np.asarray(value, dtype=object))
        if check.integer and any(not isinstance(x, (numbers.Integral, np.integer)) for x in flat):
            self._fail(field, f"must be an integer{where}; got {value!r}")
        num = np.asarray(flat, dtype=np.float64)
        if not np.all(np.isfinite(num)):
            self._fail(field, f"must be finite{where}; got {value!r}")
        if check.minimum is not None:
            if check.strict and np.any(num <= check.minimum):
                self._fail(field, f"must be > {check.minimum:g}{where}; got {value!r}")
            if not check.strict and np.any(num < check.minimum):
                self._fail(field, f"must be >= {check.minimum:g}{where}; got {value!r}")
        if check.maximum is not None and np.any(num > check.maximum):
            self._fail(field, f"must be <= {check.maximum:g}{where}; got {value!r}")

    # -- per episode --------------------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        """Draw this episode's parameters (one :meth:`Range.draw` per Range field, in field order), remember
        ``rng`` and ``ctx``, and clear internal state. Subclasses extend it (call super first)."""
        self._ctx = ctx
        self._rng = rng
        self._values = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            self._values[f.name] = value.draw(rng) if isinstance(value, Range) else value

    def param(self, name: str) -> Any:
        """This episode's value of parameter ``name`` (after :meth:`reset`)."""
        return self._values[name]

    def episode_parameters(self) -> dict[str, Any]:
        """All of this episode's parameter values (reported in the reset info)."""
        return dict(self._values)

    def _vector(self, field: str, n: int, what: str = "joint") -> np.ndarray:
        """This episode's value of ``field`` broadcast to ``(n,)`` (a 1-D value must have length ``n``)."""
        v = np.asarray(self.param(field), dtype=np.float64)
        if v.ndim == 0:
            return np.full(n, float(v))
        if v.shape != (n,):
            self._fail(field, f"lists one value per {what}: expected {n} values, got {v.size}: {v.tolist()}")
        return v.copy()

    # -- one of these, by kind --------------------------------------------------------------------------------
    def command(self, t: float, tau: np.ndarray) -> np.ndarray:
        """kind "command": the torque the actuators deliver (N·m) when ``tau`` is commanded at time ``t``."""
        raise NotImplementedError

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """kind "torque": the joint torque (N·m) this disturbance adds during the physics step starting at ``t``,
        given the true state."""
        raise NotImplementedError

    def measure(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """kind "sensor": the measured (q, q̇) given the true one."""
        raise NotImplementedError

    def plant_params(self, params: ParameterSet) -> ParameterSet:
        """kind "plant": the plant's parameter set for this episode, given the nominal one."""
        return params

    def plant_options(self) -> dict[str, Any]:
        """kind "plant": extra backend options for this episode (e.g. ``{"payload_mass": 3.0}``)."""
        return {}
