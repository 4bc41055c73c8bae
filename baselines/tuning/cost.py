"""The tuning cost: time-weighted and RMS tracking error, control effort and chattering, averaged over seeds.

One episode of T steps of dt seconds (t_k = k·dt) gives, over all n joints,

- the tracking error e_k = q_d(t_k) − q(t_k) (rad) at the end of every step, k = 1 … T;
- the controller's torque τ_k (N·m) held during step k, k = 0 … T − 1, after the drive's saturation
  (clipped to ± the joint's torque limit τ_max; external disturbances are not part of it).

Four dimensionless-per-unit terms, each a mean over the joints (so they do not grow with n):

    ITAE = (2 / T_e²) · Σ_k t_k |e_k,j| dt            rad     time-weighted mean |e|; T_e = T·dt
    RMS  = sqrt(mean_{k,j} e_k,j²)                    rad     (core.metrics.rms_error_overall)
    U    = mean_{k,j} (τ_k,j / τ_max,j)²              –       normalised torque power
    CH   = mean_{k,j} |τ_k,j − τ_{k−1},j| / (dt·τ_max,j)   1/s   normalised chattering rate, k = 1 … T − 1
                                                              (core.metrics.chattering_rate / τ_max)

(the factor 2/T_e² makes ITAE the mean of |e| weighted by t / mean(t): a constant error E gives ITAE = E).

    J = w_itae · ITAE + w_rms · RMS + w_effort · U + w_chatter · CH    (+ ``DIVERGED_PENALTY`` if diverged)

Default weights (:class:`CostWeights`): w_itae = 10 /rad, w_rms = 1 /rad, w_effort = 1, w_chatter = 0.01 s.
Why:

- ITAE is the main error term (the classical criterion for step responses): it weighs the late error — settling,
  steady state, the wander a noise torque causes — and hardly the unavoidable start of a step. A constant
  0.01 rad error costs 0.1.
- RMS has a small weight: on a step, the bulk of the RMS error is the rise under the torque limits, which no gain
  changes (0.18–0.22 rad for the 1 rad PUMA step of the tuning tasks, whatever the gains; weighted like ITAE it
  made 80 % of the cost a floor). It stays to penalise overshoot and slow rises.
- effort: a torque at 30 % of its limit all the time costs 0.09, as much as a 0.009 rad ITAE error, so a
  controller that fights a 40 % noise torque pays for it.
- chattering: a sign switch of ±K every 1 ms step with K = 10 % of the torque limit gives CH = 0.2 / 0.001 =
  200 1/s, a cost of 2 (as much as a 0.2 rad ITAE error), while a smooth computed-torque response to a 1 rad
  step has CH ≈ 1 1/s (cost 0.01).

A tuning task's cost is the mean of J over its seeds. The same formula runs in numpy (the env's plants) and in
torch (the differentiable rollout): :func:`episode_cost` works on either.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

#: added to J of an episode that diverged (|q̇| above 5 × the speed limits, or a non-finite state)
DIVERGED_PENALTY = 100.0


@dataclasses.dataclass(frozen=True)
class CostWeights:
    """Weights of the cost terms (module docstring).

    :param itae: 1/rad, weight of the time-weighted mean |e|.
    :param rms: 1/rad, weight of the RMS error.
    :param effort: dimensionless, weight of the normalised torque power.
    :param chatter: s, weight of the normalised chattering rate (1/s).
    """

    itae: float = 10.0
    rms: float = 1.0
    effort: float = 1.0
    chatter: float = 0.01

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"cost weight {f.name!r} must be a finite number >= 0, got {v!r}")

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


def episode_terms(e: Any, tau: Any, tau_max: Any, dt: float) -> dict[str, Any]:
    """The four cost terms of each episode of a batch (module docstring).

    :param e: tracking errors e_1 … e_T, rad, shape (T, B, n) (numpy array or torch tensor).
    :param tau: controller torques τ_0 … τ_{T−1}, N·m, shape (T, B, n).
    :param tau_max: torque limits, N·m, shape (n,).
    :param dt: step, s.
    :returns: ``{"itae", "rms", "effort", "chatter"}``, each of shape (B,) (same array type as ``e``).
    """
    n_steps = e.shape[0]
    t = (np.arange(1, n_steps + 1, dtype=np.float64) * dt).reshape(-1, 1, 1)
    if not isinstance(e, np.ndarray):  # torch
        import torch

        t = torch.as_tensor(t, dtype=e.dtype)
        tau_max = torch.as_tensor(np.asarray(tau_max, dtype=np.float64), dtype=e.dtype)
    else:
        tau_max = np.asarray(tau_max, dtype=np.float64)
    t_end = n_steps * dt
    u = tau / tau_max
    itae = (t * abs(e)).sum(0).mean(-1) * (2.0 * dt / t_end**2)
    rms = ((e * e).mean(-1).mean(0)) ** 0.5
    effort = (u * u).mean(-1).mean(0)
    if n_steps > 1:
        chatter = abs(u[1:] - u[:-1]).mean(-1).mean(0) / dt
    else:
        chatter = 0.0 * effort
    return {"itae": itae, "rms": rms, "effort": effort, "chatter": chatter}


def combine(terms: dict[str, Any], weights: CostWeights, diverged: Any = None) -> Any:
    """J per episode (B,) from :func:`episode_terms` (plus :data:`DIVERGED_PENALTY` where ``diverged``)."""
    j = (weights.itae * terms["itae"] + weights.rms * terms["rms"] + weights.effort * terms["effort"]
         + weights.chatter * terms["chatter"])
    if diverged is not None:
        j = j + DIVERGED_PENALTY * diverged
    return j


def episode_cost(e: Any, tau: Any, tau_max: Any, dt: float, weights: CostWeights,
                 diverged: Any = None) -> tuple[Any, dict[str, Any]]:
    """``(J (B,), terms)`` of a batch of episodes; see :func:`episode_terms` for the shapes."""
    terms = episode_terms(e, tau, tau_max, dt)
    return combine(terms, weights, diverged), terms


__all__ = ["CostWeights", "DIVERGED_PENALTY", "combine", "episode_cost", "episode_terms"]
