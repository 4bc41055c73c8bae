"""The registry of disturbances: names → classes, and the spec parser the environment uses.

A *spec* is one of

- a :class:`~armbench.envs.disturbances.base.Disturbance` instance (used as is);
- a name, e.g. ``"seed002-d2"`` (the class with its defaults);
- a dict ``{"name": ..., **params}``, e.g. ``{"name": "constant", "value": 3.0, "joints": [0]}``. A parameter
  drawn per episode may be a :class:`~armbench.envs.disturbances.base.Range` or, in plain data (YAML/JSON), a
  one-key dict ``{"uniform": [low, high]}`` (low/high scalars or per-joint lists).

Unknown names raise ``ValueError`` listing the accepted names; unknown or bad parameters raise ``ValueError``
listing the disturbance's accepted parameters (with units and defaults) and what was wrong.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from armbench.envs.disturbances import actuator, plant, sensor, torque
from armbench.envs.disturbances.base import KINDS, Disturbance, Range

#: every disturbance by its registry name
DISTURBANCES: dict[str, type[Disturbance]] = {
    cls.name: cls
    for cls in (
        torque.ConstantTorque,
        torque.Seed002D2,
        torque.Seed002D3,
        torque.StepTorque,
        torque.ImpulseTorque,
        torque.SinusoidTorque,
        torque.BandLimitedNoise,
        torque.JointFriction,
        torque.EndEffectorWrench,
        actuator.TorqueSaturation,
        actuator.InputDelay,
        sensor.SensorNoise,
        plant.ParameterUncertainty,
        plant.Payload,
    )
}


def _to_range(name: str, key: str, value: Any, cls: type[Disturbance]) -> Any:
    """``{"uniform": [low, high]}`` → :class:`Range`; anything else unchanged."""
    if isinstance(value, Mapping):
        if set(value) != {"uniform"}:
            raise ValueError(f"disturbance {name!r}: parameter {key!r} is a dict {dict(value)!r}; the only dict "
                             f"accepted is {{'uniform': [low, high]}} (a per-episode uniform draw). "
                             f"Accepted parameters of {name!r}: {cls.describe_parameters()}")
        bounds = value["uniform"]
        if isinstance(bounds, (str, bytes)) or not isinstance(bounds, Sequence) or len(bounds) != 2:
            raise ValueError(f"disturbance {name!r}: parameter {key!r}: 'uniform' needs a list [low, high], got "
                             f"{bounds!r}")
        try:
            return Range(bounds[0], bounds[1])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"disturbance {name!r}: parameter {key!r}: bad 'uniform' bounds {bounds!r}: {exc}") \
                from None
    return value


def make_disturbance(spec: Disturbance | str | Mapping[str, Any]) -> Disturbance:
    """One :class:`Disturbance` from a spec (see the module docstring)."""
    if isinstance(spec, Disturbance):
        if getattr(spec, "kind", None) not in KINDS:
            raise ValueError(f"disturbance {type(spec).__name__}: kind must be one of {list(KINDS)} (what the "
                             f"environment applies it as), got {getattr(spec, 'kind', None)!r}")
        return spec
    if isinstance(spec, str):
        name, params = spec, {}
    elif isinstance(spec, Mapping):
        if "name" not in spec:
            raise ValueError(f"a disturbance dict needs a 'name' (one of {sorted(DISTURBANCES)}); got {dict(spec)!r}")
        params = dict(spec)
        name = params.pop("name")
    else:
        raise ValueError(f"a disturbance spec must be a Disturbance, a name or a dict {{'name': ..., **params}}; got "
                         f"{type(spec).__name__}: {spec!r}")
    if not isinstance(name, str) or name not in DISTURBANCES:
        raise ValueError(f"unknown disturbance {name!r}; accepted names: {sorted(DISTURBANCES)}")
    cls = DISTURBANCES[name]
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - fields, key=str)
    if unknown:
        raise ValueError(f"disturbance {name!r}: unknown parameter(s) {unknown}. "
                         f"Accepted parameters of {name!r}: {cls.describe_parameters()}")
    kwargs = {k: _to_range(name, k, v, cls) for k, v in params.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:  # e.g. a value numpy cannot compare
        raise ValueError(f"disturbance {name!r}: bad parameters {params!r} ({exc}). "
                         f"Accepted parameters of {name!r}: {cls.describe_parameters()}") from None


def make_disturbances(spec: Any) -> list[Disturbance]:
    """A list of disturbances from ``None`` (none), one spec, or a list/tuple of specs."""
    if spec is None:
        return []
    if isinstance(spec, (list, tuple)):
        return [make_disturbance(s) for s in spec]
    return [make_disturbance(spec)]


__all__ = ["DISTURBANCES", "make_disturbance", "make_disturbances"]
