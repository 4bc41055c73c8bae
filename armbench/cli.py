"""The ``armbench`` command line: one subcommand per job.

    armbench demo      both robots under computed-torque control, tracking error per joint
    armbench models    model reports: corrections and the comparison with the seeds' printed terms
    armbench tune      tune a controller's gains on a scenario (gradient descent, PSO or SPSA)
    armbench reproduce re-run a seed paper's experiments: markdown tables "paper vs ours" and plots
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

        from armbench.files import write_text_atomically

        write_text_atomically(Path(args.out), text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _tune(args: argparse.Namespace) -> int:
    from armbench.baselines.tuning import run_tune_command

    return run_tune_command(args)


def _reproduce(args: argparse.Namespace) -> int:
    from armbench.experiments.reproduce import run_reproduce_command

    return run_reproduce_command(args)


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

    tune = sub.add_parser("tune", help="tune a controller's gains on a scenario (gd, pso or spsa)",
                          description="Tune a controller's gains on a named scenario; writes gains.yaml and "
                                      "convergence.png into --out and prints the cost of the seed and tuned gains "
                                      "on the tuning seeds and on held-out seeds (armbench.baselines.tuning).")
    tune.add_argument("--robot", required=True, choices=["puma560", "prob"])
    tune.add_argument("--controller", required=True, help="controller name (armbench.baselines.make_controller)")
    tune.add_argument("--method", default="gd", choices=["gd", "pso", "spsa"],
                      help="gd (torch gradient descent), pso (particle swarm) or spsa (on the env's plant); default gd")
    tune.add_argument("--scenario", required=True, help="scenario name (armbench.baselines.tuning.SCENARIOS)")
    tune.add_argument("--out", required=True, help="output folder (created), e.g. runs/tune-ctc-pd")
    tune.add_argument("--gains", help="comma-separated gains to tune (default: the controller's main gains)")
    tune.add_argument("--per-joint", action="store_true", help="one factor per joint instead of per gain")
    tune.add_argument("--bound-factor", type=float, default=10.0, help="each gain within [g0/R, R·g0] (default 10)")
    tune.add_argument("--iterations", type=int, help="gd steps / pso generations / spsa steps (30 / 15 / 30)")
    tune.add_argument("--lr", type=float, default=0.2, help="gd: Adam learning rate on log-gains (default 0.2)")
    tune.add_argument("--eps", type=float, default=0.02, help="gd: ε of the tanh(S/ε) sign surrogate, rad/s")
    tune.add_argument("--particles", type=int, default=12, help="pso: swarm size (default 12)")
    tune.add_argument("--seeds", type=int, default=8, help="number of tuning seeds 0..N-1 (default 8)")
    tune.add_argument("--held-out", type=int, default=5, help="number of held-out seeds 1000.. (default 5)")
    tune.add_argument("--plant", default="pybullet", choices=["pybullet", "analytic"],
                      help="spsa (and pso without a torch law): the env plant tuned on (default pybullet)")
    tune.add_argument("--eval-plant", choices=["pybullet", "analytic"],
                      help="plant of the reported costs (default: analytic for gd/pso, --plant for spsa)")
    tune.add_argument("--seed", type=int, default=0, help="seed of the optimiser's random generator")
    tune.add_argument("--quiet", action="store_true", help="no progress bars")
    tune.set_defaults(func=_tune)

    reproduce = sub.add_parser("reproduce", help="re-run a seed paper's experiment: markdown table paper vs ours",
                               description="Re-run the experiments of seed 000, 001, 002 or 003 (or all) on the "
                                           "analytic seed-model plant and on PyBullet; writes report.md (tables "
                                           "paper vs ours), results.json and plots into --out/<seed>/ and prints "
                                           "the report (armbench.experiments.reproduce).")
    reproduce.add_argument("name", choices=["seed000", "seed001", "seed002", "seed003", "all"])
    reproduce.add_argument("--out", help="root of the run folders (default runs/reproduce; each seed in <out>/<seed>)")
    reproduce.add_argument("--seeds", type=int, help="random seeds of every noisy/uncertain case (default 5)")
    reproduce.add_argument("--backends", nargs="+", choices=["analytic", "pybullet"],
                           help="plants to run (default: both)")
    reproduce.add_argument("--tuned-gains", help="seed003: a gains.yaml written by `armbench tune` to use as the "
                                                 "tuned gains (default: run the tuner)")
    reproduce.add_argument("--tiny", action="store_true", help="a tiny budget (short runs, one gain row, 2 seeds)")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bars")
    reproduce.set_defaults(func=_reproduce)

    # the later jobs define their own subcommands (argument definitions only; heavy imports happen in the handlers)
    from armbench.agents.commands import register as register_agents
    from armbench.experiments.study.commands import register as register_study
    from armbench.hdl.commands import register as register_hdl

    for register in (register_agents, register_study, register_hdl):
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
