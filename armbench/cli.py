"""The ``armbench`` command line: one subcommand per job.

    armbench demo      both robots under computed-torque control, tracking error per joint
    armbench models    model reports: corrections and the comparison with the seeds' printed terms
    armbench tune      tune a controller's gains on a scenario (gradient descent, PSO or SPSA)
    armbench reproduce re-run a paper's experiments: markdown tables "paper vs ours" and plots
    armbench train     train a residual (or pure) RL agent with Stable-Baselines3
    armbench evaluate  evaluate a trained agent against its base controller
    armbench study     the classical-versus-learned study (the main job)
    armbench export-hdl  quantise a controller or policy into fixed-point VHDL, simulate and synthesise it

Errors: every expected failure ends in one line on stderr, ``armbench <command>: error: <what was wrong and what
was expected>``, and exit code 2; Ctrl-C and SIGTERM end in ``armbench <command>: interrupted`` (or how to
continue, from a job that stopped cleanly) and exit code 130. The rule
of the error boundary in :func:`main`:

- option values are checked while parsing (the ``type=`` callables of :mod:`armbench.core.errors`): argparse
  prints one line and exits with 2 before any handler runs;
- each handler checks its files and its output folder (:func:`armbench.core.files.check_output_dir`) before any
  work starts and raises :class:`armbench.core.errors.UsageError` naming the option or file;
- expected, and printed as one line: ``UsageError``; ``ValueError``, which every layer raises for an invalid
  input (its subclasses ``UnicodeDecodeError`` and ``json.JSONDecodeError`` included); ``OSError``, a file that
  cannot be read or written; ``yaml.YAMLError``, a malformed YAML file;
- anything else (``TypeError``, ``KeyError``, ``AttributeError``, ``RuntimeError``, …) is a bug and keeps its
  traceback. ``armbench --traceback <command> …`` shows the traceback of expected failures too.
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from armbench import __version__


def _demo(args: argparse.Namespace) -> int:
    from armbench.experiments.demo import main

    main(args.robots, args.backends)
    return 0


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``prog: error: message``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        from armbench.core.errors import one_line

        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> object:
        # Python 3.11's argparse drops the value "--" of a one-value option (``--seeds=--``) and stores [] unchecked
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def _models(args: argparse.Namespace) -> int:
    from armbench.core.files import check_output_file, write_text_atomically
    from armbench.envs.dynamics.report import model_report

    out = check_output_file(args.out) if args.out is not None else None
    text = model_report(args.robot)
    if out is not None:
        write_text_atomically(out, text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="armbench", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"armbench {__version__}")
    parser.add_argument("--traceback", action="store_true",
                        help="show the traceback of an expected error too (bad input, unreadable file), for debugging")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="simulate both robots under computed-torque control")
    demo.add_argument("--robots", nargs="+", default=["puma560", "prob"], choices=["puma560", "prob"])
    demo.add_argument("--backends", nargs="+", default=["pybullet", "analytic"], choices=["pybullet", "analytic"],
                      help="plants to run (default: both)")
    demo.set_defaults(func=_demo)

    models = sub.add_parser("models", help="report a robot model's corrections and its comparison with the seed")
    models.add_argument("robot", choices=["puma560", "prob"])
    models.add_argument("--out", help="write the markdown report to this file instead of printing it")
    models.set_defaults(func=_models)

    # the later jobs define their own subcommands (argument definitions only; heavy imports happen in the handlers)
    from armbench.agents.commands import register as register_agents
    from armbench.baselines.tuning.commands import register as register_tune
    from armbench.experiments.reproduce.commands import register as register_reproduce
    from armbench.experiments.study.commands import register as register_study
    from armbench.hdl.commands import register as register_hdl

    for register in (register_tune, register_reproduce, register_agents, register_study, register_hdl):
        register(sub)
    return parser


def describe_error(exc: BaseException) -> str:
    """The one-line message of an expected failure (see the module docstring)."""
    from armbench.core.errors import one_line, yaml_problem

    if isinstance(exc, OSError) and exc.filename is not None:
        where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 is not None else "")
        return f"{where}: {exc.strerror or type(exc).__name__}"
    if type(exc).__module__.startswith("yaml"):
        return f"malformed YAML: {yaml_problem(exc)}"
    return one_line(str(exc)) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the ``armbench`` command line ``argv`` (default ``sys.argv[1:]``) and return its exit code: 0 done,
    1 a job or check failed (the command says which), 2 bad input (one line on stderr), 130 interrupted."""
    import yaml

    from armbench.core.errors import UsageError, one_line
    from armbench.core.files import ProcessSignals

    with ProcessSignals("armbench") as signals:  # also over the exit path: a late second Ctrl-C is no traceback
        prog, show_traceback = "armbench", False
        try:
            args = build_parser().parse_args(argv)
            prog, show_traceback = f"armbench {args.command}", args.traceback
            signals.what = prog
            return args.func(args)
        except KeyboardInterrupt as exc:
            signals.request()  # stopping: a further signal is ignored while the exit goes on
            if show_traceback:
                raise
            print(f"{prog}: {one_line(str(exc)) or 'interrupted'}", file=sys.stderr)
            return 130
        except (UsageError, ValueError, OSError, yaml.YAMLError) as exc:
            if show_traceback:
                raise
            print(f"{prog}: error: {describe_error(exc)}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
