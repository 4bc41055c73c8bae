"""``armbench tune`` (argument definitions; the tuner is imported by the handler)."""

from __future__ import annotations

import argparse
from typing import Any

from armbench.baselines.tuning.settings import DEFAULT_ITERATIONS, METHODS, PLANTS, TuneSettings
from armbench.core.errors import float_above, int_at_least, non_negative_int, positive_float, positive_int
from armbench.core.robots import ROBOTS
from armbench.core.seeds import TUNE_HELD_OUT_SEEDS, TUNE_SEEDS
from armbench.envs.dynamics import CONTROLLER_MODELS


def register(sub: Any) -> None:
    """Add ``tune`` to the ``armbench`` subparsers ``sub``."""
    d = TuneSettings()  # the defaults
    p = sub.add_parser(
        "tune", help="tune a controller's gains on a tuning task (gd, pso or spsa)",
        description="Tune a controller's gains on a named tuning task; writes gains.yaml and convergence.png into "
                    "--out and prints the cost of the seed and tuned gains on the tuning seeds and on held-out "
                    "seeds (armbench.baselines.tuning).")
    p.add_argument("--robot", required=True, choices=list(ROBOTS))
    p.add_argument("--controller", required=True, help="controller name (armbench.baselines.make_controller)")
    p.add_argument("--method", default=d.method, choices=list(METHODS),
                   help=f"gd (torch gradient descent), pso (particle swarm) or spsa (on the env's plant); "
                        f"default {d.method}")
    p.add_argument("--task", required=True, help="tuning task name (armbench.baselines.tuning.TUNING_TASKS)")
    p.add_argument("--out", required=True, help="output folder (created), e.g. runs/tune-ctc-pd")
    p.add_argument("--gains", help="comma-separated gains to tune (default: the controller's main gains)")
    p.add_argument("--per-joint", action="store_true", help="one factor per joint instead of per gain")
    p.add_argument("--bound-factor", type=float_above(1.0), default=d.bound_factor,
                   help=f"R > 1: each gain within [g0/R, R·g0] (default {d.bound_factor:g})")
    p.add_argument("--iterations", type=positive_int, help="gd steps / pso generations / spsa steps (default "
                   + " / ".join(str(DEFAULT_ITERATIONS[m]) for m in METHODS) + ")")
    p.add_argument("--lr", type=positive_float, default=d.lr,
                   help=f"gd: Adam learning rate on log-gains (default {d.lr:g})")
    p.add_argument("--eps", type=positive_float, default=d.eps,
                   help=f"gd: ε of the tanh(S/ε) sign surrogate, rad/s (default {d.eps:g})")
    p.add_argument("--particles", type=int_at_least(2), default=d.particles,
                   help=f"pso: swarm size, >= 2 (default {d.particles})")
    p.add_argument("--seeds", type=positive_int, default=len(TUNE_SEEDS),
                   help=f"number of tuning seeds {TUNE_SEEDS[0]}..N-1 (default {len(TUNE_SEEDS)})")
    p.add_argument("--held-out", type=positive_int, default=len(TUNE_HELD_OUT_SEEDS),
                   help=f"number of held-out seeds {TUNE_HELD_OUT_SEEDS[0]}.. (default {len(TUNE_HELD_OUT_SEEDS)})")
    p.add_argument("--plant", default=d.plant, choices=list(PLANTS),
                   help=f"the plant tuned for: spsa's env plant, and the model gd/pso's torch rollout simulates "
                        f"(pybullet: the URDF model with rotor inertia; analytic: the seed model) (default {d.plant})")
    p.add_argument("--eval-plant", choices=list(PLANTS), help="plant of the reported costs (default: --plant)")
    p.add_argument("--model", default=d.model, choices=list(CONTROLLER_MODELS),
                   help="the controller's model: plant (the nominal model of --plant) or paper (the seed paper's "
                        "closed form; differs from the plant's by <= 0.14 %% on the PUMA 560, 13-58 %% on the P-Rob) "
                        f"(default {d.model})")
    p.add_argument("--seed", type=non_negative_int, default=d.seed, help="seed of the optimiser's random generator")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run_tune_command)


def settings_from_args(args: argparse.Namespace) -> TuneSettings:
    """The :class:`TuneSettings` of parsed ``armbench tune`` arguments (``ValueError`` for a bad value)."""
    gains = [g.strip() for g in (args.gains or "").split(",") if g.strip()] or None
    return TuneSettings(method=args.method, robot=args.robot, gains=gains, per_joint=args.per_joint,
                        bound_factor=args.bound_factor, iterations=args.iterations, lr=args.lr, eps=args.eps,
                        particles=args.particles, tune_seeds=_first(TUNE_SEEDS, args.seeds),
                        held_out_seeds=_first(TUNE_HELD_OUT_SEEDS, args.held_out), plant=args.plant,
                        eval_plant=args.eval_plant, model=args.model, seed=args.seed, progress=not args.quiet)


def _first(plan: tuple[int, ...], n: int) -> tuple[int, ...]:
    """``n`` consecutive seeds from the first seed of ``plan`` (the seed plan's range)."""
    return tuple(range(plan[0], plan[0] + int(n)))


def run_tune_command(args: argparse.Namespace) -> int:
    """``armbench tune``: run :func:`~armbench.baselines.tuning.tune` from parsed arguments, write the outputs,
    print the figures.

    The settings and the ``--out`` folder are checked before the tuner starts. A bad input (unknown controller,
    task or gain, a robot that does not match the task, an unusable ``--out``, …) raises ``ValueError`` (or
    :class:`~armbench.core.errors.UsageError`), which ``armbench``'s error boundary prints as
    ``armbench tune: error: …`` (exit code 2)."""
    from armbench.baselines.registry import accepted_gains
    from armbench.baselines.tuning.tasks import get_task, tasks_on
    from armbench.core.files import check_output_dir

    settings = settings_from_args(args)
    accepted_gains(args.controller)  # cheap checks first: ValueError for an unknown controller or task
    task = get_task(args.task)
    if task.robot != args.robot:
        raise ValueError(f"--task {task.name!r} is on robot {task.robot!r}, not --robot {args.robot!r}; tasks on "
                         f"{args.robot}: {tasks_on(args.robot)}")
    out = check_output_dir(args.out)
    from armbench.baselines.tuning.outputs import write_outputs  # the tuner (torch) loads once the inputs are checked
    from armbench.baselines.tuning.tuner import tune

    result = tune(args.controller, args.task, settings)
    paths = write_outputs(result, out)
    for line in result.summary_lines():
        print(line)
    print(f"wrote {paths['yaml']} and {paths['png']} ({result.seconds:.0f} s of tuning)")
    return 0


__all__ = ["register", "run_tune_command", "settings_from_args"]
