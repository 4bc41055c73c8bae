"""Per-joint gains of a front end: the controller's defaults (``baselines/gains.yaml``) with overrides, checked."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def joint_gains(robot: str, controller: str, gains: Mapping[str, Any] | None, joints: int,
                accepted: Sequence[str], vectors: Sequence[str], positive: Sequence[str] = ()
                ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(the merged gains, per-joint arrays) of ``controller`` on ``robot`` for joints 1..``joints``.

    The arrays are the ``vectors`` keys broadcast to the robot's joints (finite, ≥ 0, and > 0 for ``positive``) and
    ``"limit"``, the torque limits (N·m).

    :raises ValueError: a bad ``joints``, a key outside ``accepted``, a gain out of range; each names the cause.
    """
    from armbench.baselines import default_gains
    from armbench.envs.dynamics import load_model

    model = load_model(robot)
    n = int(model.n_dof)
    if not (isinstance(joints, int) and 1 <= joints <= n):
        raise ValueError(f"joints must be an int in 1..{n} for {robot!r}, got {joints!r}")
    merged = {**default_gains(robot, controller), **dict(gains or {})}
    unknown = set(merged) - set(accepted)
    if unknown:
        raise ValueError(f"{controller} gains: unknown keys {sorted(unknown)}; accepted: {', '.join(accepted)}")
    out: dict[str, np.ndarray] = {}
    for key in vectors:
        v = np.broadcast_to(np.asarray(merged[key], dtype=float), (n,))[:joints].copy()
        strict = key in positive
        if not np.all(np.isfinite(v)) or np.any(v < 0) or (strict and np.any(v <= 0)):
            raise ValueError(f"{controller} gain {key} must be finite and {'> 0' if strict else '≥ 0'}, got {v}")
        out[key] = v
    out["limit"] = np.asarray(model.limits.torque, dtype=float)[:joints].copy()
    return merged, out


__all__ = ["joint_gains"]
