"""``armbench reproduce``: the papers' experiments re-run (argument definitions here, the work in the handler)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from armbench.experiments.reproduce import DEFAULT_OUT, NAMES


def register(sub: Any) -> None:
    """Add ``reproduce`` to the ``armbench`` subparsers ``sub``."""
    p = sub.add_parser(
        "reproduce", help="re-run a paper's experiments: markdown table paper vs ours",
        description="Re-run the experiments of one paper (" + ", ".join(NAMES) + "; or all; the papers are listed "
                    "in docs/references.md) on the analytic seed-model plant and on PyBullet; writes report.md "
                    "(tables paper vs ours), results.json and plots into --out/<name>/ and prints the report "
                    "(armbench.experiments.reproduce).")
    p.add_argument("name", choices=[*NAMES, "all"])
    p.add_argument("--out", help=f"root of the run folders (default {DEFAULT_OUT}; each reproduction in <out>/<name>)")
    p.add_argument("--seeds", type=int, help="random seeds of every noisy/uncertain case (default 5)")
    p.add_argument("--backends", nargs="+", choices=["analytic", "pybullet"], help="plants to run (default: both)")
    p.add_argument("--tuned-gains", help="fuzzy-gdo: a gains.yaml written by `armbench tune` to use as the tuned "
                                         "gains (default: run the tuner)")
    p.add_argument("--tiny", action="store_true", help="a tiny budget (short runs, one gain row, 2 seeds)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run_reproduce_command)


def run_reproduce_command(args: argparse.Namespace) -> int:
    """The handler: run the selected reproductions with the budget and options of ``args``; 0 when done."""
    from armbench.experiments.reproduce import FULL, TINY, Options, expand, run_reproductions

    tiny = bool(getattr(args, "tiny", False))
    budget = TINY if tiny else FULL
    argv = ["armbench", "reproduce", "{name}"]
    if getattr(args, "seeds", None) is not None:
        budget = dataclasses.replace(budget, n_seeds=int(args.seeds))
        argv += ["--seeds", str(args.seeds)]
    if getattr(args, "backends", None):
        budget = dataclasses.replace(budget, backends=tuple(args.backends))
        argv += ["--backends", *args.backends]
    if getattr(args, "tuned_gains", None):
        argv += ["--tuned-gains", str(args.tuned_gains)]
    if tiny:
        argv.append("--tiny")
    out_root = Path(args.out) if getattr(args, "out", None) else Path(DEFAULT_OUT)
    if getattr(args, "out", None):
        argv += ["--out", str(args.out)]
    quiet = bool(getattr(args, "quiet", False))
    options = Options(tuned_gains=getattr(args, "tuned_gains", None), progress=not quiet)
    run_reproductions(expand(args.name), out_root, budget, options, progress=not quiet, command=" ".join(argv))
    return 0


__all__ = ["register", "run_reproduce_command"]
