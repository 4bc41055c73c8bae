"""The tuned gains as a vector: x = log(g / g₀) in a box, g₀ the seed gains.

Every gain stays positive, x = 0 is the seed, and the box is |x| ≤ log(R) (R = ``bound_factor``, default 10: each
gain within [g₀/10, 10·g₀]). By default one factor per gain name multiplies the seed's per-joint vector
(``per_joint=False``, the seeds' scalar gains); ``per_joint=True`` tunes one factor per joint.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

#: the gains tuned by default for each controller (others: give ``gains=``)
DEFAULT_TUNED: dict[str, tuple[str, ...]] = {
    "pd": ("kp", "kv"),
    "pid": ("kp", "kv", "ki"),
    "ctc-pd": ("kp", "kv"),
    "ctc-pid": ("kp", "kv", "ki"),
    "smc": ("lam", "k"),
    "smc-cf": ("lam", "ka", "kb"),
    "fuzzy-hybrid": ("lam", "kd", "w"),
    "dob-ismc": ("c", "k", "zeta", "mu"),
}


@dataclasses.dataclass(frozen=True)
class GainSpace:
    """The tuned gains as a vector x = log(g / g₀) in the box |x| ≤ log(bound_factor) (module docstring).

    :param names: the tuned gains.
    :param start: g₀ per name, (n,) arrays (all entries > 0).
    :param per_joint: one factor per joint (else one per name).
    :param bound_factor: R > 1: each gain within [g₀/R, R·g₀].
    """

    names: tuple[str, ...]
    start: Mapping[str, np.ndarray]
    per_joint: bool = False
    bound_factor: float = 10.0

    def __post_init__(self) -> None:
        if not self.names:
            raise ValueError("no gains to tune")
        if not (np.isfinite(self.bound_factor) and self.bound_factor > 1.0):
            raise ValueError(f"bound_factor must be a number > 1, got {self.bound_factor!r}")
        for k in self.names:
            g = np.asarray(self.start[k], dtype=np.float64)
            if g.ndim != 1 or not np.all(np.isfinite(g)) or np.any(g <= 0):
                raise ValueError(f"gain {k!r}: the start value must be > 0 on every joint to be tuned in log "
                                 f"space, got {g.tolist()} (give a positive start value)")

    @property
    def n_dof(self) -> int:
        """Number of joints of each gain vector."""
        return int(np.asarray(self.start[self.names[0]]).size)

    @property
    def dim(self) -> int:
        """Dimension of x."""
        return len(self.names) * (self.n_dof if self.per_joint else 1)

    @property
    def lo(self) -> np.ndarray:
        """Lower corner of the box, −log(R) (dim,)."""
        return np.full(self.dim, -math.log(self.bound_factor))

    @property
    def hi(self) -> np.ndarray:
        """Upper corner of the box, log(R) (dim,)."""
        return np.full(self.dim, math.log(self.bound_factor))

    def _factors(self, x: Any, i: int) -> Any:
        n = self.n_dof
        if self.per_joint:
            return x[..., i * n:(i + 1) * n]
        return x[..., i:i + 1]

    def numpy(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The gains (n,) per name at x (d,)."""
        x = np.asarray(x, dtype=np.float64)
        return {k: np.asarray(self.start[k], dtype=np.float64) * np.exp(self._factors(x, i))
                for i, k in enumerate(self.names)}

    def torch(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """The gains per name at x, (d,) → (n,) or (P, d) → (P, n); differentiable."""
        return {k: torch.as_tensor(np.asarray(self.start[k], dtype=np.float64)) * torch.exp(self._factors(x, i))
                for i, k in enumerate(self.names)}

    def as_plain(self, x: np.ndarray) -> dict[str, float | list[float]]:
        """The gains at x as YAML-ready values (a float when every joint has the same value)."""
        return {k: plain_gain(v) for k, v in self.numpy(x).items()}


def plain_gain(v: Any) -> Any:
    """A gain value as plain YAML data: a float if all joints are equal, else a list of floats; other values
    (strings, bools) unchanged."""
    if isinstance(v, (str, bool)) or v is None:
        return v
    arr = np.asarray(v, dtype=np.float64)
    if arr.ndim == 0 or np.all(arr == arr.reshape(-1)[0]):
        return float(arr.reshape(-1)[0])
    return [float(a) for a in arr]


def controller_kwargs(robot: str, controller: str, fixed: Mapping[str, Any] | None) -> dict[str, Any]:
    """``controller``'s keyword arguments on ``robot``: its default gains (``gains.yaml``) with ``fixed`` on top;
    ``ValueError`` for an unknown controller or a name it does not accept."""
    from armbench.baselines.registry import accepted_gains, default_gains

    accepted = accepted_gains(controller)  # raises ValueError for an unknown controller
    unknown = sorted(set(fixed or {}) - set(accepted))
    if unknown:
        raise ValueError(f"unknown gain(s)/option(s) {unknown} for controller {controller!r}; accepted: "
                         f"{list(accepted)}")
    return {**default_gains(robot, controller), **dict(fixed or {})}


def build_space(controller: str, kwargs: Mapping[str, Any], n_dof: int, gains: Sequence[str] | None = None,
                per_joint: bool = False, bound_factor: float = 10.0) -> GainSpace:
    """The :class:`GainSpace` of ``controller``'s tuned ``gains`` (default :data:`DEFAULT_TUNED`) starting at
    ``kwargs`` (the controller's keyword arguments)."""
    from armbench.baselines.registry import accepted_gains

    accepted = accepted_gains(controller)
    names = tuple(gains) if gains else DEFAULT_TUNED.get(controller, ())
    bad = [k for k in names if k not in accepted]
    if bad:
        raise ValueError(f"cannot tune {bad} of controller {controller!r}: its gains are {list(accepted)}")
    if len(set(names)) != len(names):
        raise ValueError(f"gains to tune must be distinct, got {list(names)}")
    missing = [k for k in names if k not in kwargs]
    if missing:
        raise ValueError(f"controller {controller!r}: no start value for {missing} (gains.yaml has none); give them")
    start = {}
    for k in names:
        v = kwargs[k]
        if isinstance(v, (str, bool)):
            raise ValueError(f"{controller!r}: {k!r} = {v!r} is an option, not a numeric gain; it cannot be tuned")
        start[k] = np.broadcast_to(np.asarray(v, dtype=np.float64), (n_dof,)).copy()
    return GainSpace(names, start, per_joint=per_joint, bound_factor=bound_factor)


__all__ = ["DEFAULT_TUNED", "GainSpace", "build_space", "controller_kwargs", "plain_gain"]
