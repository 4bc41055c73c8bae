"""Plant disturbances (kind ``"plant"``): they change the plant once per episode, at reset.

:class:`ParameterUncertainty` perturbs the plant's model parameters; which parameters, and what a perturbation
means, depends on the plant (decided from ``ctx.plant_params``'s names, cross-checked with ``ctx.backend``):

===================== ================================ ============================== =========================
plant                 ``tolerance_fraction``           ``mass_scale``                 ``inertia_scale``
===================== ================================ ============================== =========================
PUMA 560 seed model   every AKB constant (I1…I23,      I1…I23 and g1…g5 (one factor)  I1…I23 (one factor)
(analytic backend)    Im1…Im6, g1…g5) within f × its
                      published ± tolerance
P-Rob seed model      — (the seed gives no tolerances) m2…m6 (one factor or 5)        I1…I6 (one factor or 6)
URDF plant (PyBullet) rotor_i within f × the PUMA's    mass_scale_i (one factor or n) — (mass and inertia scale
                      Im tolerances (P-Rob: —)                                        together on this plant)
===================== ================================ ============================== =========================

Why mass scales the PUMA's inertial *and* gravity constants: the seed model has no link masses. Its constants
are the combinations of link parameters that appear in M and G (Armstrong, Khatib & Burdick 1986): each I_k is a
sum of link inertia-tensor entries and m·(length × length) terms, each g_k = g · Σ m·(COM offset). With the link
geometry fixed, scaling every link's mass by s (a uniform change of density, which scales the inertia tensors
too, exactly what the URDF plant's ``mass_scale_i`` does) multiplies every I_k and every g_k by s. The rotor
inertias Im1…Im6 belong to the motors, not to the links, and are not scaled. ``inertia_scale`` scales I1…I23
alone: the arm's inertia changes and its static gravity load does not. Per-link factors have no meaning there
(every constant mixes several links), so only one factor is accepted on the PUMA seed model.

A requested perturbation the plant cannot represent (``inertia_scale`` on the URDF plant, ``tolerance_fraction``
> 0 on the P-Rob, per-link factors on the PUMA seed model, or nothing at all to perturb) raises ``ValueError``
at reset.

All random draws are made at :meth:`~armbench.envs.disturbances.base.Disturbance.reset`;
:meth:`ParameterUncertainty.plant_params` applies them (offsets, then factors) to the set it is given.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from armbench.envs.disturbances.base import Disturbance, DisturbanceContext, Magnitude, Range, parameter
from armbench.envs.dynamics import ParameterSet

PUMA_INERTIAL = tuple(f"I{i}" for i in range(1, 24))
PUMA_ROTOR = tuple(f"Im{i}" for i in range(1, 7))
PUMA_GRAVITY = tuple(f"g{i}" for i in range(1, 6))
PROB_MASSES = tuple(f"m{i}" for i in range(2, 7))
PROB_INERTIAS = tuple(f"I{i}" for i in range(1, 7))

#: the plant cases :class:`ParameterUncertainty` distinguishes
PLANT_CASES = ("puma560-seed", "prob-seed", "urdf")


def plant_case(ctx: DisturbanceContext) -> str:
    """Which plant ``ctx`` describes: ``"puma560-seed"``, ``"prob-seed"`` or ``"urdf"`` (from the names of
    ``ctx.plant_params``, checked against ``ctx.backend`` and ``ctx.robot``); ``ValueError`` otherwise."""
    names = set(ctx.plant_params.names)
    n = ctx.n_dof
    urdf = {f"mass_scale_{i}" for i in range(1, n + 1)} | {f"rotor_{i}" for i in range(1, n + 1)}
    if urdf <= names:
        case = "urdf"
    elif set(PUMA_INERTIAL + PUMA_ROTOR + PUMA_GRAVITY) <= names:
        case = "puma560-seed"
    elif set(PROB_MASSES + PROB_INERTIAS) <= names:
        case = "prob-seed"
    else:
        raise ValueError(
            f"cannot tell the plant from its parameters {sorted(names)}: expected the URDF plant's "
            f"mass_scale_1..{n}/rotor_1..{n}, the PUMA 560 seed model's I1..I23/Im1..Im6/g1..g5 or the P-Rob seed "
            f"model's m2..m6/I1..I6"
        )
    if ctx.backend == "pybullet" and case != "urdf":
        raise ValueError(f"the PyBullet plant's parameters are mass_scale_i/rotor_i, but ctx.plant_params is the "
                         f"{case} model's ({sorted(names)})")
    robot = {"puma560-seed": "puma560", "prob-seed": "prob"}.get(case)
    if robot is not None and ctx.robot != robot:
        raise ValueError(f"ctx.plant_params are the {case} model's but ctx.robot is {ctx.robot!r}")
    return case


def _puma_rotor_tolerances() -> np.ndarray:
    from armbench.envs.dynamics.puma560_seed import INERTIAL_CONSTANTS

    tol = {name: t for name, _, t in INERTIAL_CONSTANTS}
    return np.array([tol[k] for k in PUMA_ROTOR])


@dataclasses.dataclass
class ParameterUncertainty(Disturbance):
    """Model-parameter uncertainty, drawn anew at every reset (see the module docstring for what each parameter
    changes on each plant).

    :param tolerance_fraction: dimensionless, >= 0 (default ``None``: 1.0 where the plant has published
        tolerances, i.e. the PUMA 560; nothing on the P-Rob): each toleranced constant is drawn uniformly in
        value ± tolerance_fraction · tolerance (:meth:`ParameterSet.sample_within_tolerance` with the scaled
        tolerances).
    :param mass_scale: dimensionless factor, > 0, or a :class:`Range` of factors, e.g. ``Range(0.8, 1.2)``; a
        scalar applies to every link, a sequence lists one factor per link where the plant has per-link masses
        (P-Rob seed: m2…m6; URDF: links 1…n). Default ``None``: masses unchanged.
    :param inertia_scale: dimensionless factor, > 0, or a Range (P-Rob seed: scalar or one per I1…I6; PUMA seed:
        scalar). Default ``None``: inertias unchanged.
    """

    tolerance_fraction: float | Range | None = parameter(
        None, "dimensionless, >= 0, factor on the published ± tolerances; None = 1.0 where tolerances exist",
        minimum=0.0, optional=True)
    mass_scale: Magnitude | None = parameter(None, "dimensionless factor > 0 (or per link), None = unchanged",
                                             shape="vector", minimum=0.0, strict=True, optional=True)
    inertia_scale: Magnitude | None = parameter(None, "dimensionless factor > 0 (or per link), None = unchanged",
                                                shape="vector", minimum=0.0, strict=True, optional=True)

    name: ClassVar[str] = "parameter-uncertainty"
    kind: ClassVar[str] = "plant"

    # -- reset: every draw ------------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, ctx: DisturbanceContext) -> None:
        super().reset(rng, ctx)
        self.case = case = plant_case(ctx)
        nominal = ctx.plant_params
        self._offsets: dict[str, float] = {}
        self._factors: dict[str, float] = {}
        frac_spec = self.tolerance_fraction
        frac = self.param("tolerance_fraction")
        f = 1.0 if frac is None else float(frac)  # where the plant has published tolerances
        mass, inertia = self.param("mass_scale"), self.param("inertia_scale")
        asks_tolerance = frac_spec is not None and (frac_spec.high > 0 if isinstance(frac_spec, Range)
                                                    else frac_spec > 0)
        n = ctx.n_dof

        if case == "puma560-seed":
            self._check_rotor_sign("Im", [nominal[k] for k in PUMA_ROTOR], f * _puma_rotor_tolerances())
            if f > 0:
                self._offsets = self._tolerance_offsets(rng, nominal, {
                    k: f * nominal.spec(k).tolerance for k in nominal.names if nominal.spec(k).tolerance > 0})
            s_m = self._scalar_factor("mass_scale", mass, "the PUMA 560 seed model's constants mix the links")
            s_i = self._scalar_factor("inertia_scale", inertia, "the PUMA 560 seed model's constants mix the links")
            for k in PUMA_INERTIAL:
                self._factors[k] = s_m * s_i
            for k in PUMA_GRAVITY:
                self._factors[k] = s_m
        elif case == "prob-seed":
            if asks_tolerance:
                self._fail("tolerance_fraction", "has no meaning on the P-Rob seed model: seed 002 publishes no "
                                                 "tolerances (use mass_scale / inertia_scale)")
            if mass is None and inertia is None:
                self._fail("mass_scale", "or 'inertia_scale' must be given on the P-Rob seed model: it has no "
                                         "published tolerances, so there is nothing else to perturb")
            if mass is not None:
                self._factors.update(zip(PROB_MASSES, self._vector("mass_scale", len(PROB_MASSES), "link mass "
                                                                   "m2…m6"), strict=True))
            if inertia is not None:
                self._factors.update(zip(PROB_INERTIAS, self._vector("inertia_scale", len(PROB_INERTIAS),
                                                                     "link inertia I1…I6"), strict=True))
        else:  # urdf
            if inertia is not None:
                self._fail("inertia_scale", "has no meaning on the URDF (PyBullet) plant: its mass_scale_i scales "
                                            "a link's mass and inertia together; use mass_scale")
            rotor_names = [f"rotor_{i}" for i in range(1, n + 1)]
            if ctx.robot == "puma560":
                tol = f * _puma_rotor_tolerances()
                self._check_rotor_sign("rotor_", [nominal[k] for k in rotor_names], tol)
                if f > 0:
                    self._offsets = self._tolerance_offsets(rng, nominal, dict(zip(rotor_names, tol, strict=True)))
            else:
                if asks_tolerance:
                    self._fail("tolerance_fraction", f"has no meaning on the {ctx.robot!r} URDF plant: it has no "
                                                     f"published rotor-inertia tolerances (use mass_scale)")
                if mass is None:
                    self._fail("mass_scale", f"must be given on the {ctx.robot!r} URDF plant: there is nothing "
                                             f"else to perturb")
            if mass is not None:
                self._factors.update(zip([f"mass_scale_{i}" for i in range(1, n + 1)],
                                         self._vector("mass_scale", n, "link"), strict=True))
        self.perturbed = self.plant_params(nominal)

    def _scalar_factor(self, field: str, value: Any, why: str) -> float:
        if value is None:
            return 1.0
        v = np.asarray(value, dtype=np.float64)
        if v.ndim != 0:
            self._fail(field, f"must be a single factor on this plant ({why}); got {v.tolist()}")
        return float(v)

    def _check_rotor_sign(self, label: str, values: Sequence[float], tol: np.ndarray) -> None:
        bad = [i + 1 for i, (v, t) in enumerate(zip(values, tol, strict=True)) if t > v]
        if bad:
            self._fail("tolerance_fraction", f"is too large: {label}{bad[0]} (and {len(bad) - 1} more) could be "
                                             f"drawn negative (a rotor inertia must stay >= 0)")

    @staticmethod
    def _tolerance_offsets(rng: np.random.Generator, nominal: ParameterSet,
                           tolerances: Mapping[str, float]) -> dict[str, float]:
        """value − nominal of one draw of each named constant uniformly within nominal ± the given tolerance (same
        unit as the value), in the order of ``tolerances``."""
        scaled = ParameterSet(dataclasses.replace(nominal.spec(k), tolerance=float(t)) for k, t in tolerances.items())
        drawn = scaled.sample_within_tolerance(rng)
        return {k: drawn[k] - nominal[k] for k in tolerances}

    # -- application ------------------------------------------------------------------------------------------
    def plant_params(self, params: ParameterSet) -> ParameterSet:
        """``params`` with this episode's tolerance offsets added, then its factors applied."""
        out = params.replace(**{k: params[k] + d for k, d in self._offsets.items()}) if self._offsets else params
        return out.scaled(self._factors) if self._factors else out

    def episode_parameters(self) -> dict[str, Any]:
        out = super().episode_parameters()
        out["plant"] = self.case
        nominal = self._ctx.plant_params
        out["perturbed"] = {k: self.perturbed[k] for k in self.perturbed.names if self.perturbed[k] != nominal[k]}
        return out


@dataclasses.dataclass
class Payload(Disturbance):
    """A payload at the tool flange: asks the backend to attach a point mass (``plant_options``
    ``{"payload_mass": mass}``; the backends define where it sits).

    :param mass: kg, >= 0 (default 3.0, the P-Rob's rated payload, seed 002 Section V).
    """

    mass: float | Range = parameter(3.0, "kg, >= 0", minimum=0.0)

    name: ClassVar[str] = "payload"
    kind: ClassVar[str] = "plant"

    def plant_options(self) -> dict[str, Any]:
        return {"payload_mass": float(self.param("mass"))}


__all__ = ["PLANT_CASES", "ParameterUncertainty", "Payload", "plant_case"]
