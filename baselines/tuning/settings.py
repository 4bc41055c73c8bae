"""The settings of a tuning run (:class:`TuneSettings`): everything :func:`~armbench.baselines.tuning.tune` takes
besides the controller and the task, validated on construction and round-tripping to plain dicts.

    settings = TuneSettings(method="pso", iterations=10, particles=8, tune_seeds=(0, 1, 2))
    TuneSettings.from_dict(settings.to_dict()) == settings   # True (the tuned-gains YAML stores to_dict())
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from armbench.baselines.tuning.cost import CostWeights
from armbench.core.errors import is_finite_real, is_integer
from armbench.core.files import to_plain
from armbench.core.robots import check_robot
from armbench.core.seeds import TUNE_HELD_OUT_SEEDS, TUNE_SEEDS, check_seeds
from armbench.envs.dynamics import CONTROLLER_MODELS

#: the tuning methods: gradient descent through the torch rollout, particle swarm, SPSA on the env's plant
METHODS = ("gd", "pso", "spsa")
#: the env's plants a run can tune (spsa, pso without a torch law) or report on
PLANTS = ("analytic", "pybullet")
#: iterations of each method when ``TuneSettings.iterations`` is ``None``
DEFAULT_ITERATIONS = {"gd": 30, "pso": 15, "spsa": 30}
#: the torch rollout's integrators (those of :class:`armbench.envs.backends.TorchBatchedBackend`; named here so
#: that the settings, and the command line that builds them, do not import torch)
INTEGRATORS = ("semi-implicit-euler", "rk4")


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """How to tune (module docstring of :mod:`~armbench.baselines.tuning.tuner` for the methods).

    :param method: ``"gd"``, ``"pso"`` or ``"spsa"`` (:data:`METHODS`).
    :param robot: the robot the task must be on (a check; ``None``: any).
    :param gains: names of the gains to tune (``None``: :data:`~armbench.baselines.tuning.space.DEFAULT_TUNED`).
    :param fixed: overrides of the controller's other keyword arguments (and of the start values).
    :param per_joint: one factor per joint (else one per gain name).
    :param bound_factor: R > 1: each gain within [g₀/R, R·g₀].
    :param iterations: gd steps / pso generations / spsa steps (``None``: :data:`DEFAULT_ITERATIONS`).
    :param lr: Adam learning rate on x = log(g/g₀) (gd), > 0.
    :param eps: ε of the tanh(S/ε) surrogate for sign(), rad/s (gd), > 0.
    :param particles: swarm size (pso), >= 2.
    :param tune_seeds: the seeds the tuner sees.
    :param held_out_seeds: seeds it never sees (reporting only), disjoint from ``tune_seeds``.
    :param plant: the plant tuned for, ``"pybullet"`` or ``"analytic"``: the env plant of spsa (and of pso without
        a torch law), and the plant whose nominal model the torch rollout of gd/pso simulates (``"pybullet"``: the
        URDF model with rotor inertia, semi-implicit Euler as PyBullet; ``"analytic"``: the seed model).
    :param eval_plant: the plant of the reported costs (``None``: ``plant``).
    :param model: the controller's model, ``"plant"`` (the nominal model of ``plant``) or ``"paper"`` (the seed
        paper's closed form): :data:`armbench.envs.dynamics.CONTROLLER_MODELS`. A tuned-gains file written
        before the option existed was tuned with ``"paper"`` (:meth:`from_dict`).
    :param weights: cost weights.
    :param seed: seed of the optimiser's generator (pso, spsa; gd draws nothing), >= 0.
    :param integrator: the torch rollout's integrator (``"semi-implicit-euler"`` or ``"rk4"``).
    :param threads: torch threads in the rollout (``None``: unchanged).
    :param progress: show progress bars (tqdm).
    """

    method: str = "gd"
    robot: str | None = None
    gains: tuple[str, ...] | None = None
    fixed: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    per_joint: bool = False
    bound_factor: float = 10.0
    iterations: int | None = None
    lr: float = 0.2
    eps: float = 0.02
    particles: int = 12
    tune_seeds: tuple[int, ...] = TUNE_SEEDS
    held_out_seeds: tuple[int, ...] = TUNE_HELD_OUT_SEEDS
    plant: str = "pybullet"
    eval_plant: str | None = None
    model: str = "plant"
    weights: CostWeights = dataclasses.field(default_factory=CostWeights)
    seed: int = 0
    integrator: str = "semi-implicit-euler"
    threads: int | None = 1
    progress: bool = True

    def __post_init__(self) -> None:
        problems = [f"{name}: {msg}" for name, msg in self._problems()]
        if len(problems) == 1:
            raise ValueError(problems[0])
        if problems:
            raise ValueError("bad tuning settings, one line per field:\n" + "\n".join(problems))

    def _problems(self) -> list[tuple[str, str]]:
        """``(field, message)`` of every bad field; normalises the sequences to tuples on the way."""
        out: list[tuple[str, str]] = []

        def check(name: str, ok: bool, msg: str) -> None:
            if not ok:
                out.append((name, msg))

        check("method", self.method in METHODS, f"unknown method {self.method!r}; accepted: {list(METHODS)}")
        if self.robot is not None:
            try:
                check_robot(self.robot)
            except ValueError as exc:
                out.append(("robot", str(exc)))
        if self.gains is not None:
            names = tuple(self.gains) if isinstance(self.gains, (list, tuple)) else ()
            check("gains", bool(names) and all(isinstance(g, str) and g for g in names),
                  f"must be a non-empty list of gain names (or None), got {self.gains!r}")
            if names:
                object.__setattr__(self, "gains", names)
        check("fixed", isinstance(self.fixed, Mapping) and all(isinstance(k, str) for k in self.fixed),
              f"must be a mapping of keyword name -> value, got {self.fixed!r}")
        if isinstance(self.fixed, Mapping):
            object.__setattr__(self, "fixed", dict(self.fixed))
        check("per_joint", isinstance(self.per_joint, bool), f"must be True or False, got {self.per_joint!r}")
        check("bound_factor", is_finite_real(self.bound_factor) and self.bound_factor > 1.0,
              f"must be a number > 1, got {self.bound_factor!r}")
        check("iterations", self.iterations is None or (is_integer(self.iterations) and self.iterations >= 1),
              f"must be an integer >= 1 (or None: the method's default), got {self.iterations!r}")
        check("lr", is_finite_real(self.lr) and self.lr > 0, f"must be a positive number, got {self.lr!r}")
        check("eps", is_finite_real(self.eps) and self.eps > 0, f"must be a positive number (rad/s), got {self.eps!r}")
        check("particles", is_integer(self.particles) and self.particles >= 2,
              f"must be an integer >= 2, got {self.particles!r}")
        seeds = {}
        for name in ("tune_seeds", "held_out_seeds"):
            try:
                seeds[name] = check_seeds(getattr(self, name), "seeds")
                object.__setattr__(self, name, seeds[name])
            except ValueError as exc:
                out.append((name, str(exc)))
        if len(seeds) == 2:
            both = sorted(set(seeds["tune_seeds"]) & set(seeds["held_out_seeds"]))
            check("held_out_seeds", not both, f"held-out seeds {both} are also tuning seeds")
        check("plant", self.plant in PLANTS, f"unknown plant {self.plant!r}; accepted: {list(PLANTS)}")
        check("eval_plant", self.eval_plant is None or self.eval_plant in PLANTS,
              f"unknown eval_plant {self.eval_plant!r}; accepted: {list(PLANTS)}")
        check("model", self.model in CONTROLLER_MODELS,
              f"unknown controller model {self.model!r}; accepted: {list(CONTROLLER_MODELS)}")
        check("weights", isinstance(self.weights, CostWeights),
              f"must be a CostWeights, got {type(self.weights).__name__}")
        check("seed", is_integer(self.seed) and self.seed >= 0, f"must be an integer >= 0, got {self.seed!r}")
        check("integrator", self.integrator in INTEGRATORS,
              f"unknown integrator {self.integrator!r}; accepted: {list(INTEGRATORS)}")
        check("threads", self.threads is None or (is_integer(self.threads) and self.threads >= 1),
              f"must be an integer >= 1 (or None: unchanged), got {self.threads!r}")
        check("progress", isinstance(self.progress, bool), f"must be True or False, got {self.progress!r}")
        return out

    @property
    def n_iterations(self) -> int:
        """The iterations the run makes: :attr:`iterations`, or the method's default."""
        return int(self.iterations if self.iterations is not None else DEFAULT_ITERATIONS[self.method])

    @property
    def reported_plant(self) -> str:
        """The plant of the reported costs: :attr:`eval_plant`, or the plant tuned for (:attr:`plant`)."""
        return self.eval_plant or self.plant

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, numbers, strings; ``weights`` as a dict) for YAML/JSON."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["weights"] = self.weights.to_dict()
        return to_plain(out)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TuneSettings:
        """The settings of :meth:`to_dict`'s output (missing keys take the defaults, but a missing ``model`` is
        ``"paper"``: settings recorded before the option existed tuned the paper model)."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown tuning setting(s) {unknown}; accepted: {names}")
        kwargs = {"model": "paper", **dict(data)}
        if isinstance(kwargs.get("weights"), Mapping):
            kwargs["weights"] = CostWeights(**kwargs["weights"])
        return cls(**kwargs)


__all__ = ["DEFAULT_ITERATIONS", "INTEGRATORS", "METHODS", "PLANTS", "TuneSettings"]
