"""``armbench study``: the classical-versus-learned study (argument definitions here, the work in the handler).

The handler builds the plan (checking every option) and checks ``--out`` before any cell runs; a bad input raises
``ValueError`` (or :class:`~armbench.core.errors.UsageError`), which ``armbench``'s error boundary prints as one
line (exit code 2)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from armbench.core.errors import int_at_least, positive_int


def register(sub: Any) -> None:
    """Add ``study`` to the ``armbench`` subparsers ``sub``."""
    p = sub.add_parser(
        "study", help="the classical-versus-learned study (the main job)",
        description="Run every cell (robot × controller × scenario × seed) of a profile as Ray tasks: the seeds' "
                    "controllers with default gains, tuned versions, residual agents and pure RL; writes results.csv, "
                    "report.md, best.json and plots into --out and prints the summary table. A rerun with the same "
                    "--out skips finished cells (armbench.experiments.study).")
    p.add_argument("--profile", default="quick", help="profile of experiments/study/profiles.yaml: quick or full "
                                                      "(default quick)")
    p.add_argument("--robots", nargs="+", help="subset of the profile's robots (puma560, prob)")
    p.add_argument("--controllers", nargs="+",
                   help="labels to keep: baseline names (pd, ctc-pd, ...), NAME:tuned, ALGO+BASE, ALGO")
    p.add_argument("--scenarios", nargs="+", help="scenario names (armbench.core.scenarios; join with '+')")
    p.add_argument("--seeds", type=int_at_least(2, "an integer >= 2 (a 95% confidence interval needs two)"),
                   help="evaluation seeds per cell, >= 2 (default: the profile's)")
    p.add_argument("--agents", nargs="+", metavar="RUN", help="agent run folders to evaluate instead of training "
                                                              "the profile's agents")
    p.add_argument("--reproduce", help="seed reproductions in the report: tiny, full, none, or the folder of an "
                                       "`armbench reproduce` run (default: the profile's)")
    p.add_argument("--out", help="run folder (default runs/study-<profile>); rerun with it to resume")
    p.add_argument("--ray-address", help="address of an existing Ray cluster (default: a local instance)")
    p.add_argument("--num-cpus", type=positive_int,
                   help="CPUs of the local Ray instance (default: all of this machine's)")
    p.add_argument("--serial", action="store_true", help="run in this process instead of Ray (debugging)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_study_command)


def run_study_command(args: argparse.Namespace) -> int:
    """The handler: plan (checking the options), check ``--out``, run, report, print the summary; 1 if a cell or
    job failed (the report still shows the rest)."""
    from armbench.core.files import check_output_dir
    from armbench.experiments.study import run_study

    out = args.out if args.out is not None else f"runs/study-{args.profile}"
    argv = ["armbench", "study", "--profile", args.profile]
    for flag in ("robots", "controllers", "scenarios", "agents"):
        if getattr(args, flag):
            argv += [f"--{flag}", *getattr(args, flag)]
    if args.seeds is not None:
        argv += ["--seeds", str(args.seeds)]
    if args.reproduce:
        argv += ["--reproduce", args.reproduce]
    argv += ["--out", out]
    from armbench.experiments.study import build_plan

    # bad input: ValueError (one clear line from the error boundary), before anything runs or is created
    build_plan(args.profile, robots=args.robots, controllers=args.controllers, scenarios=args.scenarios,
               seeds=args.seeds, agents=args.agents, reproduce=args.reproduce)
    check_output_dir(out)
    result = run_study(args.profile, out, robots=args.robots, controllers=args.controllers, scenarios=args.scenarios,
                       seeds=args.seeds, agents=args.agents, reproduce=args.reproduce,
                       executor="serial" if args.serial else "ray", ray_address=args.ray_address,
                       num_cpus=args.num_cpus, plots=not args.no_plots, progress=not args.quiet,
                       command=" ".join(argv))
    print(result.summary_text())
    if result.run.failures:
        print(f"\n{len(result.run.failures)} cell(s)/job(s) failed:", file=sys.stderr)
        for key, err in list(result.run.failures.items())[:20]:
            print(f"  {key}: {err.splitlines()[0]}", file=sys.stderr)
        return 1
    return 0
