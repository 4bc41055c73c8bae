"""The ``armbench`` command line: one subcommand per job.

    armbench demo      both robots under computed-torque control, tracking error per joint
    armbench models    model reports: corrections and the comparison with the seeds' printed terms
    armbench tune      tune a controller's gains on a scenario (gradient descent, PSO or SPSA)
    armbench reproduce re-run a paper's experiments: markdown tables "paper vs ours" and plots
    armbench train     train a residual (or pure) RL agent with Stable-Baselines3
    armbench evaluate  evaluate a trained agent against its base controller
    armbench study     the classical-versus-learned study (the main job)
    armbench export-hdl  quantise a controller or policy into fixed-point VHDL, simulate and synthesise it
"""

from __future__ import annotations

import argparse
import sys

from armbench import __version__


def _demo(args: argparse.Namespace) -> int:
    from armbench.experiments.demo import main

    main(args.robots, args.backends)
    return 0


def _models(args: argparse.Namespace) -> int:
    from armbench.envs.dynamics.report import model_report

    text = model_report(args.robot)
    if args.out:
        from pathlib import Path

        from armbench.core.files import write_text_atomically

        write_text_atomically(Path(args.out), text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="armbench", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"armbench {__version__}")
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


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
