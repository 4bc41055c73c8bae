"""Simulation backends: the PyBullet plant and the analytic integrators (numpy; batched, differentiable torch).

:func:`make_backend` builds one by name:

- ``"pybullet"``: :class:`PyBulletBackend`, the URDF in PyBullet with exact rotor inertia (the plant);
- ``"analytic"``: :class:`AnalyticBackend`, a :class:`~armbench.envs.dynamics.RobotModel` integrated in
  float64 numpy (one arm ``(n,)`` or a batch ``(B, n)``);
- ``"torch"``: :class:`TorchBatchedBackend`, many arms of a seed model in torch (differentiable).

``payload_mass`` (kg, at the ``ee_link`` origin) and ``locked_joints`` (0-based indices held still) are options of
``"pybullet"`` and ``"analytic"``; ``"torch"`` does not support them (``ValueError`` unless 0 / empty).
"""

from __future__ import annotations

import inspect
from typing import Any

from armbench.core.robots import check_robot
from armbench.envs.backends.analytic import AnalyticBackend
from armbench.envs.backends.base import Backend, BackendState
from armbench.envs.backends.pybullet_backend import PyBulletBackend
from armbench.envs.backends.torch_batched import TorchBatchedBackend

BACKENDS = ("pybullet", "analytic", "torch")
#: options of the analytic and torch backends that choose the model rather than configure the integrator
MODEL_OPTIONS = ("model", "source", "model_params")
#: options of the numpy backends that the torch backend does not support, with their no-op values
TORCH_UNSUPPORTED = {"payload_mass": 0.0, "locked_joints": ()}


def _accepted(cls: type, extra: tuple[str, ...] = ()) -> list[str]:
    names = [n for n in inspect.signature(cls.__init__).parameters if n not in ("self", "robot", "model")]
    return [*extra, *names]


def make_backend(name: str, robot: str = "puma560", **options: Any) -> Backend:
    """Build a backend by name.

    :param name: ``"pybullet"``, ``"analytic"`` or ``"torch"``.
    :param robot: ``"puma560"`` or ``"prob"``.
    :param options: the backend's constructor arguments. For ``"analytic"`` and ``"torch"`` also ``model``
        (a ready :class:`RobotModel`) or ``source`` (``"seed"`` default, or ``"urdf"`` for analytic) and
        ``model_params`` (a perturbed :class:`ParameterSet`); ``"torch"`` needs ``n_arms``. ``payload_mass``
        (kg) and ``locked_joints`` (0-based joint indices) for ``"pybullet"`` and ``"analytic"`` only.
    """
    from armbench.envs.dynamics import load_model

    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; accepted: {list(BACKENDS)}")
    check_robot(robot)
    cls = {"pybullet": PyBulletBackend, "analytic": AnalyticBackend, "torch": TorchBatchedBackend}[name]
    if name == "torch":
        for key, noop in TORCH_UNSUPPORTED.items():
            if key not in options:
                continue
            value = options.pop(key)
            trivial = value == noop if key == "payload_mass" else len(tuple(value)) == 0
            if not trivial:
                raise ValueError(f"the torch backend does not support {key} (got {value!r}); use backend "
                                 f"'analytic' or 'pybullet' for a payload or locked joints")
    accepted = _accepted(cls, () if name == "pybullet" else MODEL_OPTIONS)
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for backend {name!r}; accepted: {accepted}")
    if name == "pybullet":
        return PyBulletBackend(robot, **options)
    model = options.pop("model", None)
    source = options.pop("source", "seed")
    model_params = options.pop("model_params", None)
    if model is None:
        if name == "torch" and source != "seed":
            raise ValueError(f"the torch backend needs the seed model (source='seed'), got source={source!r}")
        model = load_model(robot, source=source, params=model_params)
    elif source != "seed" or model_params is not None:
        raise ValueError("give either model=... or source=/model_params=..., not both")
    if name == "torch" and "n_arms" not in options:
        raise ValueError(f"the torch backend needs n_arms (a positive integer); accepted options: {accepted}")
    return cls(model, **options)


__all__ = ["AnalyticBackend", "BACKENDS", "Backend", "BackendState", "PyBulletBackend", "TorchBatchedBackend",
           "make_backend"]
