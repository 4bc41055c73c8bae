"""``armbench reproduce``: the papers' experiments re-run (argument definitions here, the work in the handler).

The handler checks ``--tuned-gains`` and the ``--out`` folders before any reproduction runs; a bad input raises
:class:`~armbench.core.errors.UsageError`, which ``armbench``'s error boundary prints as one line (exit code 2)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from armbench.core.errors import UsageError, one_line, positive_int
from armbench.experiments.reproduce import DEFAULT_OUT, NAMES

#: the reproductions that read ``--tuned-gains``
TUNED_GAINS_USERS = ("fuzzy-gdo",)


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
    p.add_argument("--seeds", type=positive_int, help="random seeds of every noisy/uncertain case (default 5)")
    p.add_argument("--backends", nargs="+", choices=["analytic", "pybullet"], help="plants to run (default: both)")
    p.add_argument("--tuned-gains", help="fuzzy-gdo (or all): a gains.yaml of fuzzy-hybrid written by `armbench "
                                         "tune` to use as the tuned gains (default: run the tuner)")
    p.add_argument("--tiny", action="store_true", help="a tiny budget (short runs, one gain row, 2 seeds)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run_reproduce_command)


def check_tuned_gains(path: str, names: list[str]) -> None:
    """``UsageError`` unless ``path`` is a gains file of ``armbench tune`` for fuzzy-gdo and one of ``names`` reads
    it."""
    from armbench.experiments.reproduce import fuzzy_gdo

    if not any(n in TUNED_GAINS_USERS for n in names):
        raise UsageError(f"--tuned-gains is read by {', '.join(TUNED_GAINS_USERS)} (or all) only, not by "
                         f"{', '.join(names)}")
    file = Path(path)
    if not str(path).strip():
        raise UsageError("--tuned-gains: expected a gains.yaml written by `armbench tune`, got ''")
    if file.is_dir():
        raise UsageError(f"--tuned-gains {path}: expected a gains.yaml written by `armbench tune`, but it is a folder")
    if not file.is_file():
        raise UsageError(f"--tuned-gains {path}: no such file (expected a gains.yaml written by `armbench tune`)")
    try:  # only the loader runs here: any of these means the file is not a usable gains file
        fuzzy_gdo.load_gains_file(file)
    except OSError as exc:
        raise UsageError(f"--tuned-gains {path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise UsageError(f"--tuned-gains {path}: expected a UTF-8 YAML file, got binary data") from None
    except (ValueError, TypeError, AttributeError) as exc:  # malformed YAML, another controller's gains, ...
        text = one_line(str(exc))
        if text.startswith(f"{file}: "):  # the loader's own message names the file
            raise UsageError(f"--tuned-gains {text}") from None
        raise UsageError(f"--tuned-gains {path}: not a gains file of `armbench tune` ({text})") from None


def run_reproduce_command(args: argparse.Namespace) -> int:
    """The handler: check the inputs and the ``--out`` folders, then run the selected reproductions with the budget
    and options of ``args``; 0 when done."""
    from armbench.core.files import check_output_dir
    from armbench.experiments.reproduce import FULL, TINY, Options, expand, run_reproductions

    names = expand(args.name)
    if getattr(args, "tuned_gains", None) is not None:
        check_tuned_gains(args.tuned_gains, names)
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
    if getattr(args, "out", None):
        argv += ["--out", str(args.out)]
    quiet = bool(getattr(args, "quiet", False))
    options = Options(tuned_gains=getattr(args, "tuned_gains", None), progress=not quiet)
    given_out = getattr(args, "out", None) is not None
    out_root = check_output_dir(args.out) if given_out else Path(DEFAULT_OUT)
    for name in names:  # each reproduction writes into <out>/<name>
        check_output_dir(out_root / name, "--out" if given_out else "the run folder")
    run_reproductions(names, out_root, budget, options, progress=not quiet, command=" ".join(argv))
    return 0


__all__ = ["TUNED_GAINS_USERS", "check_tuned_gains", "register", "run_reproduce_command"]
