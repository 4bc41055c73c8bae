"""The :class:`RobotModel` interface shared by every dynamics model, and its parameter set.

Conventions (all models): SI units and radians; joint order 1…n as in the seeds; the equation of motion is

    M(q) q̈ + C(q, q̇) q̇ + G(q) = τ

with M symmetric positive definite, C the Christoffel-symbol Coriolis/centrifugal matrix (so that
dM/dt − 2C is skew-symmetric) and G = ∂V/∂q the gradient of the potential energy V. τ is the torque the motor
applies at the joint (rotor inertia, where a model has it, is already inside M).

Every method accepts a single state (arrays of shape ``(n,)``) or a batch (``(B, n)``) and returns the matching
shape: ``(n, n)`` or ``(B, n, n)`` for matrices, ``(n,)`` or ``(B, n)`` for vectors.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping

import numpy as np


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One named model constant with its published tolerance (± half-width, same unit as the value)."""

    name: str
    value: float
    tolerance: float = 0.0
    unit: str = ""
    description: str = ""


class ParameterSet(Mapping[str, float]):
    """An ordered, immutable set of named model constants that can be perturbed into new sets.

    It behaves as a read-only mapping ``name -> value``; :attr:`array` gives the values in order (the layout the
    generated dynamics code expects).
    """

    def __init__(self, parameters: Iterable[Parameter]):
        self._params: dict[str, Parameter] = {}
        for p in parameters:
            if p.name in self._params:
                raise ValueError(f"duplicate parameter name {p.name!r}")
            if not np.isfinite(p.value):
                raise ValueError(f"parameter {p.name!r} is not finite: {p.value!r}")
            self._params[p.name] = p
        self.array = np.array([p.value for p in self._params.values()], dtype=np.float64)
        self.array.setflags(write=False)

    def __getitem__(self, name: str) -> float:
        return self._params[name].value

    def __iter__(self):
        return iter(self._params)

    def __len__(self) -> int:
        return len(self._params)

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={p.value:.6g}" for k, p in self._params.items())
        return f"ParameterSet({body})"

    def spec(self, name: str) -> Parameter:
        """The full :class:`Parameter` (value, tolerance, unit) of ``name``."""
        return self._params[name]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._params)

    def replace(self, **values: float) -> ParameterSet:
        """A copy with some values replaced; unknown names raise ``KeyError`` listing the accepted ones."""
        unknown = sorted(set(values) - set(self._params))
        if unknown:
            raise KeyError(f"unknown parameter(s) {unknown}; accepted: {list(self._params)}")
        return ParameterSet(
            dataclasses.replace(p, value=float(values.get(k, p.value))) for k, p in self._params.items()
        )

    def scaled(self, factors: Mapping[str, float]) -> ParameterSet:
        """A copy with the named values multiplied by the given factors."""
        return self.replace(**{k: self[k] * float(f) for k, f in factors.items()})

    def sample_within_tolerance(self, rng: np.random.Generator, names: Iterable[str] | None = None) -> ParameterSet:
        """Draw each named constant (default: all) uniformly within value ± tolerance."""
        chosen = self.names if names is None else tuple(names)
        draws = {}
        for k in chosen:
            p = self._params[k]
            draws[k] = p.value + rng.uniform(-p.tolerance, p.tolerance) if p.tolerance > 0 else p.value
        return self.replace(**draws)


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Per-joint limits: positions in rad, speeds in rad/s, torques in N·m (all arrays of shape ``(n,)``)."""

    position_low: np.ndarray
    position_high: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray

    def __post_init__(self):
        for f in dataclasses.fields(self):
            arr = np.asarray(getattr(self, f.name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)
        n = self.position_low.shape
        if any(getattr(self, f.name).shape != n for f in dataclasses.fields(self)):
            raise ValueError("all joint-limit arrays must have the same shape")
        if np.any(self.position_low >= self.position_high):
            raise ValueError("position_low must be below position_high for every joint")

    def sample_positions(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Uniform random joint positions within the position limits."""
        shape = self.position_low.shape if size is None else (size, *self.position_low.shape)
        return rng.uniform(self.position_low, self.position_high, size=shape)


class RobotModel(ABC):
    """Joint-space rigid-body dynamics of one arm (see the module docstring for conventions)."""

    #: short robot name, e.g. ``"puma560"`` or ``"prob"``
    robot: str
    #: where the model comes from, e.g. ``"seed"`` or ``"urdf"``
    source: str
    n_dof: int
    params: ParameterSet
    limits: JointLimits

    @abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), kg·m²."""

    @abstractmethod
    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) with dM/dt − 2C skew-symmetric, N·m·s."""

    @abstractmethod
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) = ∂V/∂q, N·m."""

    @abstractmethod
    def with_params(self, params: ParameterSet) -> RobotModel:
        """The same model with another parameter set (for uncertainty scenarios)."""

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + G(q), N·m."""
        return np.einsum("...ij,...j->...i", self.coriolis(q, qd), qd) + self.gravity(q)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹ (τ − C q̇ − G), rad/s²."""
        rhs = np.asarray(tau, dtype=np.float64) - self.bias(q, qd)
        return np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ = M q̈ + C q̇ + G, N·m."""
        return np.einsum("...ij,...j->...i", self.mass_matrix(q), qdd) + self.bias(q, qd)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Kinetic energy ½ q̇ᵀ M q̇ plus potential energy, J (potential only where the model defines it)."""
        kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, self.mass_matrix(q), qd)
        return kinetic + self.potential_energy(q)

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """V(q), J, up to a constant. Models without a closed form raise ``NotImplementedError``."""
        raise NotImplementedError(f"{type(self).__name__} has no closed-form potential energy")

    def close(self) -> None:  # noqa: B027 - only models holding a resource (a PyBullet client) override it
        """Release what the model holds (nothing, for closed-form and generated models)."""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} robot={self.robot!r} source={self.source!r} n_dof={self.n_dof}>"
