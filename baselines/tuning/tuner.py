"""Tuning a controller's gains on a scenario: gradient descent through the torch rollout, particle swarm, SPSA.

:func:`tune` runs one method and evaluates the seed gains and the tuned gains with the exact numpy controller
(``make_controller``) on the evaluation plant, on the tuning seeds and on held-out seeds it never saw;
:func:`write_outputs` writes the tuned gains (YAML) and a convergence plot (PNG); :func:`run_tune_command` is the
``armbench tune`` command.

Gains (:class:`GainSpace`). The tuned vector is x = log(g / g₀) with g₀ the seed gains (``gains.yaml``, or the
values given): every gain stays positive, x = 0 is the seed, and the box is |x| ≤ log(R) (R = ``bound_factor``,
default 10: each gain within [g₀/10, 10·g₀]). By default one factor per gain name multiplies the seed's per-joint
vector (``per_joint=False``, the seeds' scalar gains); ``per_joint=True`` tunes one factor per joint.

Methods:

- ``"gd"``: Adam (torch; no random draw at all, so a run is reproducible bit for bit) on the mean cost over
  the tuning seeds of the differentiable torch rollout (:class:`~armbench.baselines.tuning.rollout.TorchRollout`,
  float64, semi-implicit Euler at the scenario's dt), with sign() replaced by tanh(S/ε) (``eps``) during tuning
  only. Every iteration is a forward and a backward pass; x is projected back into the box after each step; the
  learning rate decays from ``lr`` to ``lr``/10 (cosine); a non-finite cost or gradient halves it and returns
  to the best point. The result is the iterate with the lowest cost; with a surrogate, every iterate is also
  run with the exact sign (forward only) and that cost chooses the result, so the surrogate can steer but never
  pick. Controllers: those with a torch law (:data:`~armbench.baselines.tuning.torch_laws.TORCH_LAWS`).

  ε (default 0.02 rad/s, under the 0.05 rad/s boundary layers of gains.yaml): the surrogate is a compromise
  that cannot be made exact. Measured on puma-step with the "smc" gains of gains.yaml (sign switching):
  the exact cost is 2.298 (2 s); the surrogate gives 2.273 at ε = 1e-3, 1.738 at 5e-3, 1.556 at 2e-2 — a small ε
  reproduces the chattering (the sliding variable's chattering amplitude at 1 ms is ≈ K·dt/M̂_ii, 0.003 rad/s on
  joint 2), a large one turns the law into a smooth boundary-layer controller. But on a 1 s episode the gradient
  (dJ/dlog λ, dJ/dlog K) is ≈ ±1e110 at ε = 1e-3 (it explodes through 1000 steps of chattering), (−0.42, +0.53)
  at 5e-3 and (+0.55, −1.35) at 2e-2, against (+0.43, −0.71) for a central difference of the exact cost: only
  the large ε gives a gradient of the right sign. Hence ε = 0.02 and the choice of the result by the exact cost
  (an earlier run that chose by the surrogate raised K 3.5-fold and doubled the exact cost). ``"sat"`` switching
  (smc-cf's default) needs no surrogate.
- ``"pso"``: the particle swarm of :func:`~armbench.baselines.tuning.optimisers.pso` (seed 003's "GDO", eqs
  47–51) in the box, the seed gains as one particle. With a torch law the whole swarm × seeds runs as one batched
  rollout with the exact law (no surrogate); otherwise each particle runs on the env's plant (``plant``).
- ``"spsa"``: :func:`~armbench.baselines.tuning.optimisers.spsa` on the env's plant (``plant``, default
  ``"pybullet"``) with the numpy controller: the fallback for any controller, and tuning on the URDF plant.
  Both perturbed evaluations of an iteration use the same seeds (common random numbers).

The reported costs are always the exact controller on the evaluation plant (``eval_plant``; default the analytic
seed-model plant, RK4, for ``gd``/``pso`` and the tuning plant for ``spsa``).

Threads: the rollout runs with ``torch.set_num_threads(1)`` (``threads``): on this 2-core machine a 500-step
PUMA ctc-pd rollout, forward + backward, took 2.05 s with one thread and 2.52 s with two for 8 arms, 2.46 s and
3.03 s for 48 arms (forward only: 0.49/0.51 s and 0.53/0.56 s; best of 3): the tensors are (B, 6), far too small
for intra-op parallelism to pay. A 2 s episode (2000 steps) of 8 seeds costs ≈ 8–12 s per gradient step.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from armbench.baselines.tuning.cost import CostWeights
from armbench.baselines.tuning.optimisers import pso, spsa
from armbench.baselines.tuning.rollout import EnvEvaluation, TorchRollout, env_costs, make_env
from armbench.baselines.tuning.scenarios import HELD_OUT_SEEDS, TUNE_SEEDS, Scenario, check_seeds, get_scenario
from armbench.baselines.tuning.torch_laws import TORCH_LAWS, make_torch_law

from armbench.files import save_figure_atomically, to_plain

METHODS = ("gd", "pso", "spsa")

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


# ------------------------------------------------------------------------------------------------ gain space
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
        return int(np.asarray(self.start[self.names[0]]).size)

    @property
    def dim(self) -> int:
        """Dimension of x."""
        return len(self.names) * (self.n_dof if self.per_joint else 1)

    @property
    def lo(self) -> np.ndarray:
        return np.full(self.dim, -math.log(self.bound_factor))

    @property
    def hi(self) -> np.ndarray:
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


# ------------------------------------------------------------------------------------------------ the result
@dataclasses.dataclass
class TuneResult:
    """Everything a tuning run produced (see :func:`tune`)."""

    robot: str
    controller: str
    method: str
    scenario: Scenario
    space: GainSpace
    fixed: dict[str, Any]
    x: np.ndarray
    history: list[dict[str, Any]]
    settings: dict[str, Any]
    tune_seeds: tuple[int, ...]
    held_out_seeds: tuple[int, ...]
    eval_plant: str
    evaluations: dict[str, EnvEvaluation]
    weights: CostWeights
    seconds: float

    @property
    def seed_gains(self) -> dict[str, Any]:
        return self.space.as_plain(np.zeros(self.space.dim))

    @property
    def tuned_gains(self) -> dict[str, Any]:
        return self.space.as_plain(self.x)

    def cost(self, which: str, seeds: str) -> float:
        """Mean cost of ``which`` (``"seed"``/``"tuned"``) gains on the ``seeds`` (``"tune"``/``"held_out"``)."""
        return self.evaluations[f"{which}/{seeds}"].mean

    def reduction(self, seeds: str) -> float:
        """Cost reduction of the tuned gains on ``seeds``, % of the seed gains' cost."""
        before = self.cost("seed", seeds)
        return 100.0 * (before - self.cost("tuned", seeds)) / before

    def summary_lines(self) -> list[str]:
        """The figures the command prints."""
        ts, hs = self.tune_seeds, self.held_out_seeds
        fmt = _fmt_gains
        return [
            f"{self.controller} on {self.scenario.name} ({self.robot}), method {self.method}, cost evaluated on the "
            f"{self.eval_plant} plant with the exact controller",
            f"seed gains  {fmt(self.seed_gains)}",
            f"tuned gains {fmt(self.tuned_gains)}",
            f"tuning seeds {list(ts)}: cost of the seed gains {self.cost('seed', 'tune'):.6g}, of the tuned gains "
            f"{self.cost('tuned', 'tune'):.6g}: reduction {self.reduction('tune'):.1f}%",
            f"held-out seeds {list(hs)}: cost of the seed gains {self.cost('seed', 'held_out'):.6g}, of the tuned "
            f"gains {self.cost('tuned', 'held_out'):.6g}: reduction {self.reduction('held_out'):.1f}%",
        ]


def _fmt_gains(g: Mapping[str, Any]) -> str:
    def one(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else "[" + ", ".join(f"{a:.4g}" for a in v) + "]"

    return "{" + ", ".join(f"{k}: {one(v)}" for k, v in g.items()) + "}"


# ----------------------------------------------------------------------------------------------------- tune
def _controller_kwargs(robot: str, controller: str, fixed: Mapping[str, Any] | None) -> dict[str, Any]:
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


def tune(
    controller: str,
    scenario: str | Scenario,
    method: str = "gd",
    robot: str | None = None,
    gains: Sequence[str] | None = None,
    fixed: Mapping[str, Any] | None = None,
    per_joint: bool = False,
    bound_factor: float = 10.0,
    iterations: int | None = None,
    lr: float = 0.2,
    eps: float = 0.02,
    particles: int = 12,
    tune_seeds: Sequence[int] = TUNE_SEEDS,
    held_out_seeds: Sequence[int] = HELD_OUT_SEEDS,
    plant: str = "pybullet",
    eval_plant: str | None = None,
    weights: CostWeights | None = None,
    seed: int = 0,
    integrator: str = "semi-implicit-euler",
    threads: int | None = 1,
    progress: bool = True,
) -> TuneResult:
    """Tune ``controller``'s gains on ``scenario`` by ``method`` (module docstring).

    :param controller: a registry name (``make_controller``).
    :param scenario: a name of :data:`~armbench.baselines.tuning.scenarios.SCENARIOS` or a :class:`Scenario`.
    :param method: ``"gd"``, ``"pso"`` or ``"spsa"``.
    :param robot: must match the scenario's robot if given.
    :param gains: names of the gains to tune (default :data:`DEFAULT_TUNED`).
    :param fixed: overrides of the controller's other keyword arguments (and the start values).
    :param per_joint: one factor per joint. :param bound_factor: R, each gain within [g₀/R, R·g₀].
    :param iterations: gd steps / pso generations / spsa steps (default 30 / 15 / 30).
    :param lr: Adam learning rate on x = log(g/g₀) (gd).
    :param eps: ε of the tanh(S/ε) surrogate for sign(), rad/s (gd).
    :param particles: swarm size (pso).
    :param tune_seeds: seeds the tuner sees. :param held_out_seeds: seeds it never sees (reporting only).
    :param plant: the env plant of spsa (and of pso without a torch law): ``"pybullet"`` or ``"analytic"``.
    :param eval_plant: the plant of the reported costs (default: ``"analytic"`` for gd/pso, ``plant`` for spsa).
    :param weights: cost weights. :param seed: seed of the optimiser's generator.
    :param integrator: the torch rollout's integrator. :param threads: torch threads in the rollout.
    :param progress: show progress bars (tqdm).
    """
    from armbench.baselines.registry import accepted_gains, make_controller
    from armbench.envs.dynamics import load_model
    from tqdm.auto import tqdm

    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; accepted: {list(METHODS)}")
    accepted_gains(controller)  # ValueError listing the controllers if unknown
    sc = get_scenario(scenario)
    if robot is not None and robot != sc.robot:
        raise ValueError(f"scenario {sc.name!r} is on robot {sc.robot!r}, not {robot!r}; scenarios: "
                         f"{_scenarios_of(robot)}")
    tune_seeds = check_seeds(tune_seeds, "tune_seeds")
    held_out_seeds = check_seeds(held_out_seeds, "held_out_seeds")
    if set(tune_seeds) & set(held_out_seeds):
        raise ValueError(f"held-out seeds {sorted(set(tune_seeds) & set(held_out_seeds))} are also tuning seeds")
    for name, p in (("plant", plant), ("eval_plant", eval_plant)):
        if p is not None and p not in ("analytic", "pybullet"):
            raise ValueError(f"unknown {name} {p!r}; accepted: ['analytic', 'pybullet']")
    has_law = controller in TORCH_LAWS
    if method == "gd" and not has_law:
        raise ValueError(f"method 'gd' needs a torch law; controllers with one: {list(TORCH_LAWS)}. Tune "
                         f"{controller!r} with method 'pso' or 'spsa'")
    weights = weights or CostWeights()
    model = load_model(sc.robot)
    kwargs = _controller_kwargs(sc.robot, controller, fixed)
    space = build_space(controller, kwargs, model.n_dof, gains, per_joint, bound_factor)
    use_torch = method == "gd" or (method == "pso" and has_law)
    if use_torch and not sc.torch_compatible:
        raise ValueError(f"scenario {sc.name!r} has state-dependent disturbances the torch rollout cannot draw in "
                         f"advance; use method 'spsa' (or pso on a controller without a torch law)")
    eval_plant = eval_plant or (plant if method == "spsa" else "analytic")
    iterations = int(iterations if iterations is not None else {"gd": 30, "pso": 15, "spsa": 30}[method])
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    rng = np.random.default_rng(seed)  # every random draw of pso/spsa; gd draws nothing
    fixed_kwargs = {k: v for k, v in kwargs.items() if k not in space.names}

    def factory(x: np.ndarray) -> Callable[[], Any]:
        g = space.numpy(x)
        return lambda: make_controller(controller, model, **fixed_kwargs, **g)

    t_start = time.perf_counter()
    env = None  # the env plant of spsa / pso without a torch law
    bar = tqdm(total=iterations + (1 if method != "spsa" else 0), desc=f"tune {controller} ({method})",
               disable=not progress, leave=False)
    settings: dict[str, Any] = {"iterations": iterations, "seed": int(seed)}
    try:
        if method == "gd":
            law = make_torch_law(controller, model, fixed_kwargs, smooth_eps=eps)
            rollout = TorchRollout(sc, tune_seeds, law, weights, integrator=integrator, threads=threads)
            surrogate = law.fixed.get("switching") == "sign"
            exact = TorchRollout(sc, tune_seeds, make_torch_law(controller, model, fixed_kwargs), weights,
                                 integrator=integrator, threads=threads) if surrogate else None
            x, history = _gradient_descent(rollout, space, iterations, lr, bar, exact)
            settings.update(lr=lr, eps=eps, integrator=integrator, optimiser="Adam", surrogate_used=surrogate,
                            selection="exact-law cost of each iterate" if surrogate else "cost of each iterate")
        elif method == "pso":
            if has_law:
                law = make_torch_law(controller, model, fixed_kwargs, smooth_eps=None)
                rollout = TorchRollout(sc, tune_seeds, law, weights, integrator=integrator, threads=threads)

                def f(xs: np.ndarray) -> np.ndarray:
                    with torch.no_grad():
                        g = space.torch(torch.as_tensor(xs, dtype=torch.float64))
                        res = rollout(g, n_copies=xs.shape[0])
                    return res.cost.reshape(xs.shape[0], -1).mean(1).numpy()

                settings.update(objective="torch rollout, exact law", integrator=integrator)
            else:
                env = make_env(sc, plant)

                def f(xs: np.ndarray) -> np.ndarray:
                    return np.array([env_costs(factory(xi), sc, tune_seeds, plant, weights, env=env).mean
                                     for xi in xs])

                settings.update(objective=f"env {plant} plant")
            res = pso(f, space.lo, space.hi, rng, n_particles=particles, iterations=iterations, x0=np.zeros(space.dim),
                      progress=lambda it, best: (bar.update(1), bar.set_postfix(best=f"{best:.4g}")))
            x, history = res.x, [dict(h) for h in res.history]
            settings.update(particles=particles, c1=2.05, c2=2.05)
        else:
            env = make_env(sc, plant)

            def f1(xi: np.ndarray) -> float:
                return env_costs(factory(xi), sc, tune_seeds, plant, weights, env=env).mean

            res = spsa(f1, np.zeros(space.dim), space.lo, space.hi, rng, iterations=iterations, c=0.1, step0=0.2,
                       progress=lambda it, est: (bar.update(1), bar.set_postfix(cost=f"{est:.4g}")))
            x, history = res.x, res.history
            settings.update(plant=plant, c=0.1, step0=0.2)
    finally:
        bar.close()
        if env is not None:
            env.close()
    tuned_seconds = time.perf_counter() - t_start

    evaluations: dict[str, EnvEvaluation] = {}
    env = make_env(sc, eval_plant)
    jobs = [(w, s) for w in ("seed", "tuned") for s in ("tune", "held_out")]
    try:
        for which, seeds in tqdm(jobs, desc="evaluate", disable=not progress, leave=False):
            xi = np.zeros(space.dim) if which == "seed" else x
            evaluations[f"{which}/{seeds}"] = env_costs(
                factory(xi), sc, tune_seeds if seeds == "tune" else held_out_seeds, eval_plant, weights, env=env)
    finally:
        env.close()
    return TuneResult(sc.robot, controller, method, sc, space, fixed_kwargs, np.asarray(x, dtype=np.float64),
                      history, settings, tune_seeds, held_out_seeds, eval_plant, evaluations, weights,
                      tuned_seconds)


def _scenarios_of(robot: str | None) -> list[str]:
    from armbench.baselines.tuning.scenarios import SCENARIOS

    return [k for k, s in SCENARIOS.items() if s.robot == robot] or list(SCENARIOS)


def _gradient_descent(rollout: TorchRollout, space: GainSpace, iterations: int, lr: float, bar: Any,
                      exact: TorchRollout | None = None) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Adam on x with a cosine learning-rate decay from ``lr`` to ``lr``/10; returns the best x and the history
    (cost, gradient norm, x and learning rate per iteration).

    :param exact: a rollout of the exact law (no surrogate) on the same seeds: when given, every iterate is also
        evaluated with it (forward only, recorded as ``exact_cost``) and the best iterate is chosen by that cost
        instead of the surrogate's.
    """
    if not (np.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a positive number, got {lr!r}")
    lo = torch.as_tensor(space.lo)
    hi = torch.as_tensor(space.hi)
    x = torch.zeros(space.dim, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=lr)
    best_x, best_cost = x.detach().clone(), math.inf
    history: list[dict[str, Any]] = []
    backoff = 1.0  # halved at every non-finite cost or gradient
    for it in range(iterations + 1):
        rate = backoff * lr * (0.1 + 0.45 * (1.0 + math.cos(math.pi * it / max(iterations, 1))))
        for group in opt.param_groups:
            group["lr"] = rate
        opt.zero_grad()
        last = it == iterations
        if last and exact is not None:  # the surrogate's value at the last iterate is not needed
            value = math.nan
        else:
            res = rollout(space.torch(x))
            loss = res.cost.mean()
            if not last:
                loss.backward()
            value = float(loss.detach())
        grad = x.grad.detach().clone() if x.grad is not None else torch.zeros_like(x)
        ok = (last or math.isfinite(value)) and bool(torch.isfinite(grad).all())
        entry = {"iteration": it, "cost": value, "grad_norm": float(grad.norm()) if ok else math.nan,
                 "x": x.detach().numpy().tolist(), "lr": rate}
        score = value
        if exact is not None:
            with torch.no_grad():
                score = float(exact(space.torch(x.detach())).cost.mean())
            entry["exact_cost"] = score
        history.append(entry)
        bar.update(1)
        bar.set_postfix(cost=f"{score:.4g}")
        if ok and math.isfinite(score) and score < best_cost:
            best_cost, best_x = score, x.detach().clone()
        if last:
            break
        if not ok:  # back to the best point with half the step
            with torch.no_grad():
                x.copy_(best_x)
            backoff *= 0.5
            continue
        opt.step()
        with torch.no_grad():
            x.copy_(torch.maximum(torch.minimum(x, hi), lo))
    return best_x.numpy(), history


# -------------------------------------------------------------------------------------------------- outputs
def result_document(result: TuneResult) -> dict[str, Any]:
    """The YAML document of a tuning run."""
    from armbench.experiments import metrics

    def summary(ev: EnvEvaluation) -> dict[str, float]:
        rms = [metrics.rms_error_overall(r["e"]) for r in ev.records]
        chat = [float(np.mean(metrics.chattering_rate(r["t"], r["tau"]))) for r in ev.records]
        itae = [float(np.mean(metrics.itae(r["t"], r["e"]))) for r in ev.records]
        eff = [float(np.mean(metrics.effort(r["t"], r["tau"]))) for r in ev.records]
        return {"cost_mean": ev.mean, "cost_per_seed": [float(c) for c in ev.cost],
                "rms_error_rad": float(np.mean(rms)), "itae_rad_s2": float(np.mean(itae)),
                "effort_N2m2s": float(np.mean(eff)), "chattering_rate_Nm_per_s": float(np.mean(chat)),
                "terms": {k: float(np.mean(v)) for k, v in ev.terms.items()},
                "diverged": int(np.sum(ev.diverged))}

    r = result
    return {
        "robot": r.robot,
        "controller": r.controller,
        "gains": {**{k: to_plain(v) for k, v in r.fixed.items()}, **r.tuned_gains},
        "tuned": list(r.space.names),
        "seed_gains": r.seed_gains,
        "method": r.method,
        "method_settings": r.settings,
        "scenario": r.scenario.to_dict(),
        "seeds": {"tune": list(r.tune_seeds), "held_out": list(r.held_out_seeds)},
        "bounds": {"bound_factor": r.space.bound_factor, "per_joint": r.space.per_joint,
                   "low": r.space.as_plain(r.space.lo), "high": r.space.as_plain(r.space.hi)},
        "cost": {
            "weights": r.weights.to_dict(),
            "plant": r.eval_plant,
            "seed_gains": {"tune": r.cost("seed", "tune"), "held_out": r.cost("seed", "held_out")},
            "tuned_gains": {"tune": r.cost("tuned", "tune"), "held_out": r.cost("tuned", "held_out")},
            "reduction_percent": {"tune": r.reduction("tune"), "held_out": r.reduction("held_out")},
        },
        "metrics": {k.replace("/", "_"): summary(v) for k, v in r.evaluations.items()},
        "tuning_seconds": r.seconds,
        "history": [{k: v for k, v in h.items()} for h in r.history],
    }


def write_outputs(result: TuneResult, out: str | Path) -> dict[str, Path]:
    """Write ``gains.yaml`` (the tuned gains, loadable as ``make_controller(name, model, **doc["gains"])``, with
    the costs before/after and the seeds) and ``convergence.png`` into ``out`` (created), each atomically."""
    import yaml

    from armbench.files import write_text_atomically

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = result_document(result)
    header = (f"# armbench tune: {result.controller} on {result.scenario.name} ({result.robot}) by {result.method}\n"
              f"# cost = mean over seeds of J (armbench.baselines.tuning.cost), exact controller on the "
              f"{result.eval_plant} plant\n")
    yaml_path = out / "gains.yaml"
    write_text_atomically(yaml_path, header + yaml.safe_dump(to_plain(doc), sort_keys=False, allow_unicode=True))
    png_path = out / "convergence.png"
    _plot(result, png_path)
    return {"yaml": yaml_path, "png": png_path}


def _plot(result: TuneResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = result.history
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    its = [h["iteration"] for h in hist]
    if result.method == "gd":
        surrogate = result.settings.get("surrogate_used", False)
        label = "cost (torch rollout, Euler" + (", tanh(S/ε) for sign)" if surrogate else ")")
        ax1.plot(its, [h["cost"] for h in hist], "o-", ms=3, label=label)
        if surrogate:
            ax1.plot(its, [h["exact_cost"] for h in hist], "s-", ms=3, label="cost with the exact sign (selects)")
    elif result.method == "pso":
        ax1.plot(its, [h["best"] for h in hist], "o-", ms=3, label="swarm best")
        ax1.plot(its, [h["mean"] for h in hist], ".-", alpha=0.6, label="swarm mean")
    else:
        ax1.plot(its, [h["estimate"] for h in hist], ".-", label="cost estimate (mean of the two evaluations)")
    ax1.axhline(result.cost("seed", "tune"), color="k", ls="--", lw=1, label="seed gains (exact, tuning seeds)")
    ax1.axhline(result.cost("tuned", "tune"), color="g", ls="--", lw=1, label="tuned gains (exact, tuning seeds)")
    ax1.axhline(result.cost("tuned", "held_out"), color="g", ls=":", lw=1, label="tuned gains (held-out seeds)")
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("cost J (mean over seeds)")
    ax1.set_yscale("log")
    ax1.set_title(f"{result.controller} on {result.scenario.name}: {result.method}")
    ax1.legend(fontsize=7)
    xs = [h.get("x") for h in hist]
    if all(x is not None for x in xs) and xs:
        arr = np.exp(np.array(xs, dtype=np.float64))
        labels = _x_labels(result.space)
        for j in range(arr.shape[1]):
            ax2.plot(its, arr[:, j], label=labels[j])
        ax2.set_yscale("log")
        ax2.set_ylabel("gain / seed gain")
        ax2.set_xlabel("iteration")
        ax2.set_title({"gd": "gains per iteration", "pso": "gains of the swarm's best",
                       "spsa": "gains per iteration"}[result.method])
        ax2.legend(fontsize=7, ncol=2)
    else:
        ax2.set_axis_off()
    fig.tight_layout()
    try:
        save_figure_atomically(fig, path)
    finally:
        plt.close(fig)


def _x_labels(space: GainSpace) -> list[str]:
    if space.per_joint:
        return [f"{k}[{j + 1}]" for k in space.names for j in range(space.n_dof)]
    return list(space.names)


# -------------------------------------------------------------------------------------------------- command
def run_tune_command(args: Any) -> int:
    """``armbench tune``: run :func:`tune` from parsed arguments, write the outputs, print the figures.

    Returns 0, or 2 after printing ``armbench tune: error: …`` to stderr for a bad input (unknown controller,
    scenario or gain, a robot that does not match the scenario, …)."""
    import sys

    gains = [g.strip() for g in (args.gains or "").split(",") if g.strip()] or None
    try:
        result = tune(args.controller, args.scenario, method=args.method, robot=args.robot, gains=gains,
                      per_joint=args.per_joint, bound_factor=args.bound_factor, iterations=args.iterations,
                      lr=args.lr, eps=args.eps, particles=args.particles,
                      tune_seeds=tuple(range(int(args.seeds))),
                      held_out_seeds=tuple(range(1000, 1000 + int(args.held_out))), plant=args.plant,
                      eval_plant=args.eval_plant, seed=args.seed, progress=not args.quiet)
    except ValueError as exc:
        print(f"armbench tune: error: {exc}", file=sys.stderr)
        return 2
    paths = write_outputs(result, args.out)
    for line in result.summary_lines():
        print(line)
    print(f"wrote {paths['yaml']} and {paths['png']} ({result.seconds:.0f} s of tuning)")
    return 0


__all__ = ["DEFAULT_TUNED", "GainSpace", "METHODS", "TuneResult", "build_space", "plain_gain", "result_document",
           "run_tune_command", "tune", "write_outputs"]
