"""Actuator disturbances (kind ``"command"``): they turn the commanded joint torque into the delivered one.

They are applied in the order given, at every physics step, before the additive ``"torque"`` disturbances (see
:mod:`armbench.envs.disturbances.base`), so a saturation clips the command only, never a disturbance torque.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np
from armbench.envs.disturbances.base import Disturbance, DisturbanceContext, Magnitude, Range, parameter

#: the longest input delay, physics steps (100 s at 1 ms; the delay line holds one torque per step)
MAX_DELAY_STEPS = 100_000


@dataclasses.dataclass
class TorqueSaturation(Disturbance):
    """Actuator saturation: the delivered torque is the command clipped to ±limit on every joint.

    Give at most one of:

    :param fraction: dimensionless, > 0, scalar or per joint: limit = fraction · the joint's torque limit
        (``ctx.torque_limit``). Default ``None`` → 1.0 when ``limit`` is not given either.
    :param limit: N·m, > 0, scalar or per joint: an explicit limit (default ``None``).
    """

    fraction: Magnitude | None = parameter(
        None, "dimensionless, > 0, scalar or per joint: limit = fraction·torque limit; 1.0 if limit not given",
        shape="vector", minimum=0.0, strict=True, optional=True)
    limit: Magnitude | None = parameter(None, "N·m, > 0, scalar or per joint; exclusive with fraction",
                                        shape="vector", minimum=0.0, strict=True, optional=True)

    name: ClassVar[str] = "saturation"
    kind: ClassVar[str] = "command"

    def _check_combination(self) -> None:
        if self.fraction is not None and self.limit is not None:
            self._fail("limit", "conflicts with 'fraction': give at most one of them")
        if self.limit is None and self.fraction is None:
            self.fraction = 1.0

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        n = ctx.n_dof
        if self.param("limit") is not None:
            lim = self._vector("limit", n)
        else:
            lim = self._vector("fraction", n) * np.asarray(ctx.torque_limit, dtype=np.float64).reshape(n)
        self.limit_per_joint = lim
        self._neg = -lim

    def episode_parameters(self) -> dict[str, Any]:
        out = super().episode_parameters()
        out["limit_per_joint"] = self.limit_per_joint.tolist()  # N·m
        return out

    def command(self, t: float, tau: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(tau, self._neg), self.limit_per_joint)


@dataclasses.dataclass
class InputDelay(Disturbance):
    """A pure input delay of ``steps`` physics steps: the actuators deliver at step j the torque commanded at step
    j − steps. Before the first command has arrived (steps 0 … steps − 1 of the episode) they deliver **zero**
    torque, the zero initial state of a pure delay e^(−s·T) (as Simulink's Delay / Transport Delay blocks with
    their default initial output 0): nothing has reached the actuators yet. The delay is counted in calls of
    :meth:`command`, which the environment makes exactly once per physics step.

    :param steps: physics steps, integer from 0 to :data:`MAX_DELAY_STEPS` (default 1). A :class:`Range` of
        integers draws an integer uniformly in {low, …, high} at each reset.
    """

    steps: int | Range = parameter(1, f"physics steps, integer from 0 to {MAX_DELAY_STEPS} (a Range draws an "
                                      "integer)", minimum=0.0, integer=True, maximum=MAX_DELAY_STEPS)

    name: ClassVar[str] = "delay"
    kind: ClassVar[str] = "command"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)  # draws a float u in [low, high] for a Range; mapped to an integer below
        spec = self.steps
        if isinstance(spec, Range):
            lo, hi = int(spec.low), int(spec.high)
            u = float(self.param("steps"))
            k = lo if hi == lo else lo + min(math.floor((u - lo) / (hi - lo) * (hi - lo + 1)), hi - lo)
        else:
            k = int(spec)
        self._values["steps"] = k
        self._k = k
        self._buffer = np.zeros((k, ctx.n_dof))
        self._pos = 0

    def command(self, t: float, tau: np.ndarray) -> np.ndarray:
        if self._k == 0:
            return np.array(tau, dtype=np.float64)
        out = self._buffer[self._pos].copy()
        self._buffer[self._pos] = tau
        self._pos += 1
        if self._pos == self._k:
            self._pos = 0
        return out


