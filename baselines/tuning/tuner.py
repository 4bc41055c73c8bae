"""Tuning a controller's gains on a tuning task: gradient descent through the torch rollout, particle swarm, SPSA.

:func:`tune` ``(controller, task, settings)`` runs one method (:class:`~armbench.baselines.tuning.settings.
TuneSettings`) and evaluates the seed gains and the tuned gains with the exact numpy controller
(``make_controller``) on the evaluation plant, on the tuning seeds and on held-out seeds it never saw; it reads as
its steps: :func:`_set_up`, :func:`_optimise` (one function per method), :func:`_evaluate`, and the
:class:`TuneResult` that reports (:meth:`TuneResult.summary_lines`; files: :mod:`~armbench.baselines.tuning.outputs`).

Gains: the tuned vector is x = log(g / g₀) in a box (:class:`~armbench.baselines.tuning.space.GainSpace`), g₀ the
seed gains (``gains.yaml``, or the values given in ``fixed``).

Methods:

- ``"gd"``: Adam (torch; no random draw at all, so a run is reproducible bit for bit) on the mean cost over
  the tuning seeds of the differentiable torch rollout (:class:`~armbench.baselines.tuning.rollout.TorchRollout`,
  float64, semi-implicit Euler at the task's dt), with sign() replaced by tanh(S/ε) (``eps``) during tuning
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
- ``"pso"``: the particle swarm of :func:`~armbench.baselines.tuning.optimisers.pso` (the fuzzy-hybrid paper's
  "GDO", eqs 47–51) in the box, the seed gains as one particle. With a torch law the whole swarm × seeds runs as
  one batched rollout with the exact law (no surrogate); otherwise each particle runs on the env's plant
  (``plant``).
- ``"spsa"``: :func:`~armbench.baselines.tuning.optimisers.spsa` on the env's plant (``plant``, default
  ``"pybullet"``) with the numpy controller: the fallback for any controller, and tuning on the URDF plant.
  Both perturbed evaluations of an iteration use the same seeds (common random numbers).

The plant tuned for (``plant``, default ``"pybullet"``) fixes both the env plant of spsa and the model the torch
rollout of gd/pso simulates: its nominal model (the URDF model with rotor inertia for PyBullet, integrated by
semi-implicit Euler as PyBullet does; the seed model for the analytic plant). The controller's model is
``model``: ``"plant"`` (that same nominal model, the default) or ``"paper"`` (the seed paper's closed form; on the
P-Rob it differs from the URDF's by 13–58 %). The reported costs are always the exact controller on the
evaluation plant (``eval_plant``; default the plant tuned for).

Threads: the rollout runs with ``torch.set_num_threads(1)`` (``threads``): on a 2-core machine a 500-step
PUMA ctc-pd rollout, forward + backward, took 2.05 s with one thread and 2.52 s with two for 8 arms, 2.46 s and
3.03 s for 48 arms (forward only: 0.49/0.51 s and 0.53/0.56 s; best of 3): the tensors are (B, 6), far too small
for intra-op parallelism to pay. A 2 s episode (2000 steps) of 8 seeds costs ≈ 8–12 s per gradient step.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np
import torch
from armbench.baselines.registry import accepted_gains, make_controller
from armbench.baselines.tuning.optimisers import pso, spsa
from armbench.baselines.tuning.rollout import EnvEvaluation, TorchRollout, env_costs, make_env
from armbench.baselines.tuning.settings import TuneSettings
from armbench.baselines.tuning.space import GainSpace, build_space, controller_kwargs
from armbench.baselines.tuning.tasks import TuningTask, get_task, tasks_on
from armbench.baselines.tuning.torch_laws import TORCH_LAWS, make_torch_law
from armbench.envs.dynamics import controller_model
from tqdm.auto import tqdm


# ------------------------------------------------------------------------------------------------ the result
@dataclasses.dataclass
class TuneResult:
    """Everything a tuning run produced (see :func:`tune`).

    :param controller: the controller's registry name. :param task: the tuning task. :param settings: the run's
        settings. :param space: the tuned gains' space. :param fixed: the controller's other keyword arguments.
    :param x: the tuned point of ``space`` (dim,). :param history: the optimiser's record per iteration.
    :param method_settings: what the method ran with (iterations, seed, its constants), for the YAML.
    :param evaluations: ``"seed/tune"``, ``"seed/held_out"``, ``"tuned/tune"``, ``"tuned/held_out"``: the exact
        controller's episodes on the evaluation plant. :param seconds: wall time of the optimisation, s.
    """

    controller: str
    task: TuningTask
    settings: TuneSettings
    space: GainSpace
    fixed: dict[str, Any]
    x: np.ndarray
    history: list[dict[str, Any]]
    method_settings: dict[str, Any]
    evaluations: dict[str, EnvEvaluation]
    seconds: float

    @property
    def tune_seeds(self) -> tuple[int, ...]:
        """The seeds the tuner saw."""
        return self.settings.tune_seeds

    @property
    def held_out_seeds(self) -> tuple[int, ...]:
        """The seeds it never saw (reporting only)."""
        return self.settings.held_out_seeds

    @property
    def eval_plant(self) -> str:
        """The plant of the reported costs: ``"analytic"`` or ``"pybullet"``."""
        return self.settings.reported_plant

    @property
    def seed_gains(self) -> dict[str, Any]:
        """The start gains (x = 0) as plain values."""
        return self.space.as_plain(np.zeros(self.space.dim))

    @property
    def tuned_gains(self) -> dict[str, Any]:
        """The tuned gains (x) as plain values."""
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
            f"{self.controller} on {self.task.name} ({self.task.robot}), method {self.settings.method}, cost "
            f"evaluated on the {self.eval_plant} plant with the exact controller",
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
def tune(controller: str, task: str | TuningTask, settings: TuneSettings | None = None) -> TuneResult:
    """Tune ``controller``'s gains on ``task`` as ``settings`` say (module docstring).

    :param controller: a registry name (``make_controller``).
    :param task: a name of :data:`~armbench.baselines.tuning.tasks.TUNING_TASKS` or a :class:`TuningTask`.
    :param settings: method, gains, seeds, plants, … (``None``: the defaults of :class:`TuneSettings`).
    :raises ValueError: a controller, task or gain that does not fit (the settings validate themselves).
    """
    settings = TuneSettings() if settings is None else settings
    run = _set_up(controller, task, settings)
    t_start = time.perf_counter()
    x, history, method_settings = _optimise(run)
    seconds = time.perf_counter() - t_start
    evaluations = _evaluate(run, x)
    return TuneResult(controller, run.task, settings, run.space, run.fixed, np.asarray(x, dtype=np.float64),
                      history, method_settings, evaluations, seconds)


@dataclasses.dataclass(frozen=True)
class _Run:
    """What every step of a run needs: the checked inputs, the controller's model, the nominal model of the plant
    tuned for (what the torch rollout simulates), the gain space and the controller's keyword arguments that are
    not tuned (``fixed``)."""

    controller: str
    task: TuningTask
    settings: TuneSettings
    model: Any
    plant: Any
    space: GainSpace
    fixed: dict[str, Any]

    def controller_factory(self, x: np.ndarray) -> Callable[[], Any]:
        """A factory of the numpy controller with the gains at x."""
        g = self.space.numpy(x)
        return lambda: make_controller(self.controller, self.model, **self.fixed, **g)

    def rollout(self, smooth_eps: float | None) -> TorchRollout:
        """The torch rollout of the tuning seeds (``smooth_eps``: ε of the sign surrogate, ``None``: exact law)."""
        s = self.settings
        law = make_torch_law(self.controller, self.model, self.fixed, smooth_eps=smooth_eps)
        return TorchRollout(self.task, s.tune_seeds, law, s.weights, integrator=s.integrator, threads=s.threads,
                            plant=self.plant)

    def env_objective(self, env: Any) -> Callable[[np.ndarray], float]:
        """x ↦ the mean cost over the tuning seeds on ``env`` (the tuning plant) with the numpy controller."""
        s = self.settings
        return lambda x: env_costs(self.controller_factory(x), self.task, s.tune_seeds, s.plant, s.weights,
                                   env=env).mean


def _set_up(controller: str, task: str | TuningTask, settings: TuneSettings) -> _Run:
    """Check what the settings cannot check alone (controller, task, robot, gains) and build the run."""
    if not isinstance(settings, TuneSettings):
        raise ValueError(f"settings must be a TuneSettings, got {type(settings).__name__}")
    accepted_gains(controller)  # ValueError listing the controllers if unknown
    task = get_task(task)
    if settings.robot is not None and settings.robot != task.robot:
        raise ValueError(f"task {task.name!r} is on robot {task.robot!r}, not {settings.robot!r}; tasks: "
                         f"{tasks_on(settings.robot)}")
    has_law = controller in TORCH_LAWS
    if settings.method == "gd" and not has_law:
        raise ValueError(f"method 'gd' needs a torch law; controllers with one: {list(TORCH_LAWS)}. Tune "
                         f"{controller!r} with method 'pso' or 'spsa'")
    model = controller_model(task.robot, settings.model, backend=settings.plant)
    plant = controller_model(task.robot, "plant", backend=settings.plant)
    kwargs = controller_kwargs(task.robot, controller, settings.fixed)
    space = build_space(controller, kwargs, model.n_dof, settings.gains, settings.per_joint, settings.bound_factor)
    use_torch = settings.method == "gd" or (settings.method == "pso" and has_law)
    if use_torch and not task.torch_compatible:
        raise ValueError(f"task {task.name!r} has state-dependent disturbances the torch rollout cannot draw in "
                         f"advance; use method 'spsa' (or pso on a controller without a torch law)")
    fixed = {k: v for k, v in kwargs.items() if k not in space.names}
    return _Run(controller, task, settings, model, plant, space, fixed)


def _optimise(run: _Run) -> tuple[np.ndarray, list[dict[str, Any]], dict[str, Any]]:
    """Run the settings' method: ``(x, history, method settings)``."""
    s = run.settings
    iterations = s.n_iterations
    rng = np.random.default_rng(s.seed)  # every random draw of pso/spsa; gd draws nothing
    bar = tqdm(total=iterations + (1 if s.method != "spsa" else 0), desc=f"tune {run.controller} ({s.method})",
               disable=not s.progress, leave=False)
    method_settings: dict[str, Any] = {"iterations": iterations, "seed": int(s.seed)}
    try:
        x, history, used = _METHODS[s.method](run, iterations, rng, bar)
    finally:
        bar.close()
    method_settings.update(used)
    return x, history, method_settings


def _gd(run: _Run, iterations: int, rng: np.random.Generator, bar: Any) -> tuple[np.ndarray, list, dict]:
    """Adam through the torch rollout (the sign surrogate steers, the exact law's cost chooses)."""
    s = run.settings
    rollout = run.rollout(s.eps)
    surrogate = rollout.law.fixed.get("switching") == "sign"
    exact = run.rollout(None) if surrogate else None
    x, history = _gradient_descent(rollout, run.space, iterations, s.lr, bar, exact)
    return x, history, dict(lr=s.lr, eps=s.eps, integrator=s.integrator, optimiser="Adam", surrogate_used=surrogate,
                            selection="exact-law cost of each iterate" if surrogate else "cost of each iterate")


def _pso(run: _Run, iterations: int, rng: np.random.Generator, bar: Any) -> tuple[np.ndarray, list, dict]:
    """The particle swarm: the whole swarm in one batched torch rollout with a torch law, else on the env."""
    s, space = run.settings, run.space
    with contextlib.ExitStack() as stack:
        if run.controller in TORCH_LAWS:
            rollout = run.rollout(None)

            def f(xs: np.ndarray) -> np.ndarray:
                with torch.no_grad():
                    g = space.torch(torch.as_tensor(xs, dtype=torch.float64))
                    res = rollout(g, n_copies=xs.shape[0])
                return res.cost.reshape(xs.shape[0], -1).mean(1).numpy()

            used: dict[str, Any] = dict(objective="torch rollout, exact law", integrator=s.integrator)
        else:
            one = run.env_objective(stack.enter_context(_opened_env(run.task, s.plant)))

            def f(xs: np.ndarray) -> np.ndarray:
                return np.array([one(xi) for xi in xs])

            used = dict(objective=f"env {s.plant} plant")
        res = pso(f, space.lo, space.hi, rng, n_particles=s.particles, iterations=iterations, x0=np.zeros(space.dim),
                  progress=lambda it, best: (bar.update(1), bar.set_postfix(best=f"{best:.4g}")))
    return res.x, [dict(h) for h in res.history], {**used, "particles": s.particles, "c1": 2.05, "c2": 2.05}


def _spsa(run: _Run, iterations: int, rng: np.random.Generator, bar: Any) -> tuple[np.ndarray, list, dict]:
    """SPSA on the env's tuning plant with the numpy controller."""
    s, space = run.settings, run.space
    with _opened_env(run.task, s.plant) as env:
        res = spsa(run.env_objective(env), np.zeros(space.dim), space.lo, space.hi, rng, iterations=iterations,
                   c=0.1, step0=0.2, progress=lambda it, est: (bar.update(1), bar.set_postfix(cost=f"{est:.4g}")))
    return res.x, res.history, dict(plant=s.plant, c=0.1, step0=0.2)


#: each method's step: (run, iterations, generator, progress bar) -> (x, history, method settings)
_METHODS: dict[str, Callable[..., tuple[np.ndarray, list, dict]]] = {"gd": _gd, "pso": _pso, "spsa": _spsa}


def _evaluate(run: _Run, x: np.ndarray) -> dict[str, EnvEvaluation]:
    """The seed gains (x = 0) and the tuned gains (x) with the exact controller on the evaluation plant, on the
    tuning seeds and on the held-out seeds."""
    s = run.settings
    plant = s.reported_plant
    evaluations: dict[str, EnvEvaluation] = {}
    jobs = [(w, k) for w in ("seed", "tuned") for k in ("tune", "held_out")]
    with _opened_env(run.task, plant) as env:
        for which, seeds in tqdm(jobs, desc="evaluate", disable=not s.progress, leave=False):
            xi = np.zeros(run.space.dim) if which == "seed" else x
            evaluations[f"{which}/{seeds}"] = env_costs(
                run.controller_factory(xi), run.task, s.tune_seeds if seeds == "tune" else s.held_out_seeds, plant,
                s.weights, env=env)
    return evaluations


@contextlib.contextmanager
def _opened_env(task: TuningTask, plant: str) -> Iterator[Any]:
    """The task's env on ``plant``, closed after the block."""
    env = make_env(task, plant)
    try:
        yield env
    finally:
        env.close()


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


__all__ = ["TuneResult", "tune"]
