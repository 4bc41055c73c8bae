"""Speed of the generated URDF model beside the PyBullet URDF model and the seed model (prints; no assertions).

For each robot, measured in the same run:

- one arm: ``mass_matrix``, ``bias`` and ``forward_dynamics`` (µs per call, numpy inputs of shape (n,)) of the
  generated URDF model (:class:`~armbench.envs.dynamics.urdf_generated.GeneratedUrdfModel`, compiled by numba;
  compiled before timing), the PyBullet URDF
  model (:class:`~armbench.envs.dynamics.urdf_model.UrdfRobotModel`) and the seed model's generated code
  (``load_model(robot)``); target for the generated model's forward dynamics: ≤ 20 µs;
- 256 arms: :class:`~armbench.envs.backends.AnalyticBackend` (numpy, RK4, 1 ms) with each model, in arm-steps/s;
  target for the generated model: ≥ 100,000.

Every figure is the median of several repeats, the models measured alternately so that a change of machine load
affects all of them. Two machine figures are printed first (a Python float multiply-add and a numpy multiply on
256 float64, in the same run) to put the others in context on a loaded or slow machine.

Run: ``python benchmarks/bench_urdf_model.py [--repeats 7] [--steps 50]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from armbench.envs.backends import AnalyticBackend
from armbench.envs.dynamics import load_model
from armbench.envs.dynamics.urdf_generated import load_generated_urdf_model
from armbench.envs.dynamics.urdf_model import UrdfRobotModel

ROBOTS = ("puma560", "prob")
ONE_ARM_TARGET_US = 20.0
BATCH_TARGET = 100_000
N_ARMS = 256


def _median_time(fn: Callable[[], object], number: int, repeats: int) -> float:
    """Median seconds per call of ``fn`` over ``repeats`` runs of ``number`` calls (after a warm-up)."""
    for _ in range(max(1, number // 10)):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times))


def _interleaved(fns: dict[str, Callable[[], object]], number: dict[str, int],
                 repeats: int) -> dict[str, tuple[float, float]]:
    """``(median, best)`` seconds per call of each function, the functions timed in turn within every repeat."""
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(repeats):
        for k, fn in fns.items():
            samples[k].append(_median_time(fn, number[k], 1))
    return {k: (float(np.median(v)), float(np.min(v))) for k, v in samples.items()}


def machine_figures(repeats: int) -> tuple[float, float]:
    """(ns per Python float multiply-add, µs per numpy multiply of two (256,) float64 arrays)."""
    lines = ["def f(a, b, c, d):"]
    names = ["a", "b", "c", "d"]
    for i in range(200):
        lines.append(f"    v{i} = {names[-1]} * {names[-2]} + {names[-3]}")
        names.append(f"v{i}")
    lines.append(f"    return {names[-1]}")
    ns: dict[str, object] = {}
    exec("\n".join(lines), ns)  # noqa: S102 - a fixed straight-line function
    f = ns["f"]
    t_float = _median_time(lambda: f(0.1, 0.2, 0.3, 0.4), 2000, repeats) / 200
    x, y = np.random.default_rng(0).random((2, N_ARMS))
    t_np = _median_time(lambda: x * y, 20000, repeats)
    return t_float * 1e9, t_np * 1e6


def one_arm(robot: str, models: dict[str, object], repeats: int) -> dict[str, dict[str, tuple[float, float]]]:
    """``(median, best)`` µs per call of mass_matrix, bias and forward_dynamics for each model, at one random
    state."""
    rng = np.random.default_rng(0)
    gen = models["generated"]
    q = gen.limits.sample_positions(rng)
    qd = rng.uniform(-1, 1, gen.n_dof)
    tau = 0.2 * rng.uniform(-1, 1, gen.n_dof) * gen.limits.torque
    out: dict[str, dict[str, tuple[float, float]]] = {}
    calls = {
        "M": lambda m: (lambda: m.mass_matrix(q)),
        "bias": lambda m: (lambda: m.bias(q, qd)),
        "forward dynamics": lambda m: (lambda: m.forward_dynamics(q, qd, tau)),
    }
    for what, make in calls.items():
        fns = {name: make(m) for name, m in models.items()}
        number = {name: 200 if name == "pybullet" else 2000 for name in models}
        res = _interleaved(fns, number, repeats)
        for name, (med, best) in res.items():
            out.setdefault(name, {})[what] = (med * 1e6, best * 1e6)
    return out


def batched(robot: str, models: dict[str, object], steps: int, repeats: int) -> dict[str, tuple[float, float]]:
    """``(median, best)`` arm-steps/s of AnalyticBackend (numpy, RK4, 1 ms) with 256 arms for each model."""
    rng = np.random.default_rng(1)
    any_model = models["generated"]
    lo, hi = any_model.limits.position_low, any_model.limits.position_high
    q0 = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo), (N_ARMS, any_model.n_dof))
    tau = any_model.gravity(q0)
    fns, steps_of = {}, {}
    for name, m in models.items():
        backend = AnalyticBackend(m, dt=1e-3, integrator="rk4")
        steps_of[name] = steps if name != "pybullet" else 1  # PyBullet's model loops over the arms: slow

        def run(backend=backend, n_steps=steps_of[name]):
            backend.reset(q0)
            for _ in range(n_steps):
                backend.step(tau)

        fns[name] = run
    res = _interleaved(fns, dict.fromkeys(models, 1), repeats)
    return {name: (N_ARMS * steps_of[name] / med, N_ARMS * steps_of[name] / best) for name, (med, best) in res.items()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=50, help="RK4 steps per timed batched run")
    ap.add_argument("--robots", nargs="*", default=list(ROBOTS))
    args = ap.parse_args(argv)
    t_float, t_np = machine_figures(args.repeats)
    print(f"machine: {t_float:.1f} ns per Python float multiply-add, {t_np:.2f} µs per numpy multiply of 256 "
          f"float64 (medians, this run)")
    labels = {"generated": "generated URDF (numba)", "pybullet": "URDF via PyBullet", "seed": "seed generated code"}
    for robot in args.robots:
        models = {"generated": load_generated_urdf_model(robot), "pybullet": UrdfRobotModel(robot),
                  "seed": load_model(robot)}
        print(f"\n{robot}: one arm, µs per call, median (best) of {args.repeats}")
        res = one_arm(robot, models, args.repeats)
        print(f"  {'model':<26}{'M':>16}{'bias':>16}{'forward dynamics':>20}")
        for name, row in res.items():
            cells = [f"{row[w][0]:.1f} ({row[w][1]:.1f})" for w in ("M", "bias", "forward dynamics")]
            print(f"  {labels[name]:<26}{cells[0]:>16}{cells[1]:>16}{cells[2]:>20}")
        fd, fd_best = res["generated"]["forward dynamics"]
        verdict = "met" if fd <= ONE_ARM_TARGET_US else "MISSED"
        print(f"  target: generated forward dynamics ≤ {ONE_ARM_TARGET_US:.0f} µs: {fd:.1f} µs (best {fd_best:.1f}), "
              f"{verdict}; {res['pybullet']['forward dynamics'][0] / fd:.1f}x PyBullet's speed, "
              f"{res['seed']['forward dynamics'][0] / fd:.1f}x the seed's")
        rates = batched(robot, models, args.steps, args.repeats)
        print(f"{robot}: {N_ARMS} arms, AnalyticBackend numpy RK4 at 1 ms, arm-steps/s, median (best) of "
              f"{args.repeats}")
        for name, (rate, best) in rates.items():
            print(f"  {labels[name]:<26}{rate:>12,.0f} ({best:,.0f})")
        rate, best = rates["generated"]
        verdict = "met" if rate >= BATCH_TARGET else "MISSED"
        print(f"  target: generated ≥ {BATCH_TARGET:,}: {rate:,.0f} (best {best:,.0f}), {verdict}; "
              f"{rate / rates['pybullet'][0]:.1f}x PyBullet's, {rate / rates['seed'][0]:.1f}x the seed's")
        models["pybullet"].close()


if __name__ == "__main__":
    main()
