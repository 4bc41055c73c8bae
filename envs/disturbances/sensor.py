"""Sensor disturbances (kind ``"sensor"``): they corrupt the measured state the observation is made from."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
from armbench.envs.disturbances.base import Disturbance, DisturbanceContext, Magnitude, parameter
from armbench.envs.fused import add_noise

FLOAT64 = np.dtype(np.float64)


@dataclasses.dataclass
class SensorNoise(Disturbance):
    """Additive zero-mean Gaussian measurement noise on the joint positions and speeds, drawn afresh (independently
    per joint and per quantity) at every measurement. The true state the plant integrates is not touched.

    :param q_std: rad, >= 0, scalar or per joint (default 0.001).
    :param qd_std: rad/s, >= 0, scalar or per joint (default 0.01).
    """

    q_std: Magnitude = parameter(1e-3, "rad, >= 0, scalar or per joint", shape="vector", minimum=0.0)
    qd_std: Magnitude = parameter(1e-2, "rad/s, >= 0, scalar or per joint", shape="vector", minimum=0.0)

    name: ClassVar[str] = "sensor-noise"
    kind: ClassVar[str] = "sensor"

    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        n = ctx.n_dof
        self._std = np.stack([self._vector("q_std", n), self._vector("qd_std", n)])
        self._shape = (2, n)
        self._state_shape = (n,)

    def measure(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = self._rng.standard_normal(self._shape)
        if (type(q) is np.ndarray and type(qd) is np.ndarray and q.dtype is FLOAT64 and qd.dtype is FLOAT64
                and q.shape == self._state_shape and qd.shape == self._state_shape):
            out = np.empty(self._shape)
            add_noise(q, qd, self._std, z, out)  # the expression below, one compiled call
            return out[0], out[1]
        noise = self._std * z
        return q + noise[0], qd + noise[1]
