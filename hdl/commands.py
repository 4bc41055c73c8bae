"""``armbench export-hdl``: quantise, generate, simulate and synthesise a controller as fixed-point VHDL.

Option values are checked while parsing, ``--joints`` against the robot and ``--out`` before anything runs; a bad
input raises ``ValueError`` (or :class:`~armbench.core.errors.UsageError`), which ``armbench``'s error boundary
prints as one line (exit code 2). A tool that fails (GHDL, yosys, nextpnr) gives exit code 1 with its log tail."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from armbench.core.errors import UsageError, int_at_least, non_negative_int, positive_float, positive_int
from armbench.envs.dynamics import CONTROLLER_MODELS

#: the narrowest signal the fixed-point formats allow (armbench.hdl.ranges.assign_formats)
MIN_WIDTH = 2
#: the fewest random vectors of the bit-exact check (armbench.hdl.export.test_vectors)
MIN_VECTORS = 8


def register(sub: Any) -> None:
    """Add ``export-hdl`` to the ``armbench`` subparsers ``sub``."""
    from .synth import NEXTPNR_PLACERS

    p = sub.add_parser("export-hdl", help="controller → fixed-point VHDL, verified in GHDL, synthesised for ECP5",
                       description="Quantise a controller (range analysis on a closed-loop float run), generate "
                                   "VHDL-2008, check it bit-exact against the golden model and in closed loop with "
                                   "GHDL + cocotb, and synthesise it with ghdl/yosys/nextpnr-ecp5. Writes OUT/*.vhd, "
                                   "OUT/report.json and OUT/report.md.")
    p.add_argument("--robot", default="puma560", choices=["puma560", "prob"])
    p.add_argument("--controller", default="smc-cf",
                   help="smc-cf (seed 000's model-free FPGA law) | smc-full (with τ_eq) | pd | pid | ctc-pd | ctc-pid "
                        "| smc (sign or sat switching) | dob-ismc (observer, LDLT solves) | fuzzy-hybrid (adaptive "
                        "fuzzy weights, membership tables) | policy:PATH | best:STUDY_DIR (default smc-cf)")
    p.add_argument("--model", default="plant", choices=list(CONTROLLER_MODELS),
                   help="the model of a model-based law (smc-full, ctc-pd, ctc-pid, smc, dob-ismc, fuzzy-hybrid, pid "
                        "with gravity compensation): plant (the URDF model of the PyBullet plant) or paper (the seed "
                        "paper's closed form); unused by smc-cf, pd and policies; best: takes the study's (default "
                        "plant)")
    p.add_argument("--state-samples", type=non_negative_int, default=None,
                   help="random states (joint ranges, speed limits, errors up to 0.05 rad and 0.5 rad/s) added to "
                        "the range run, so that the formats hold the model over the state space (default: 2000 for "
                        "a law on the plant model, 0 otherwise)")
    p.add_argument("--plant", default="pybullet", choices=["pybullet", "analytic"],
                   help="the plant of the range-analysis and closed-loop runs: pybullet (the study's plant) or "
                        "analytic (RK4 on the model --model names: URDF for plant, the seed closed form for paper; "
                        "default pybullet)")
    p.add_argument("--out", default="build/hdl", help="output directory (default build/hdl)")
    p.add_argument("--joints", type=positive_int, default=6, help="controlled joints 1..N (default 6)")
    p.add_argument("--scenario", default="nominal", help="scenario of the range-analysis and closed-loop runs")
    p.add_argument("--reuse", type=positive_int, default=1, help="multiplier reuse factor (1 = fully parallel)")
    p.add_argument("--clock-mhz", type=positive_float, default=None,
                   help="target clock for scheduling and nextpnr, MHz > 0 (default: the architecture's, 80 for "
                        "sequential, 150 for pipeline and carry-save)")
    width = int_at_least(MIN_WIDTH, f"a number of bits >= {MIN_WIDTH}")
    p.add_argument("--input-width", type=width, default=26, help="bits of every input port (default 26)")
    p.add_argument("--width", type=width, default=None,
                   help="bits of internal signals (default 18; fuzzy-hybrid 20)")
    p.add_argument("--output-width", type=width, default=18, help="bits of every output port (default 18)")
    p.add_argument("--max-width", type=width, default=48, help="widest signal allowed (default 48)")
    p.add_argument("--rounding", default=None, choices=["nearest", "truncate"],
                   help="rounding of every narrowing (default: truncate for smc-cf's shift-add form, where dropping "
                        "bits is a wire; nearest = round half up otherwise)")
    p.add_argument("--gain-digits", type=non_negative_int, default=4,
                   help="smc-cf: folded gains rounded to at most this many signed powers of two and built from "
                        "shifts and adds (default 4); 0 = exact 18-bit gains on multipliers")
    p.add_argument("--architecture", default="auto", choices=["auto", "sequential", "carry-save", "pipeline"],
                   help="sequential: the graph as a program on the fewest shared ALUs that meet --latency-budget-us "
                        "(hdl/sequential.py; smallest area); carry-save: smc-cf's shift-add form as a 4-cycle "
                        "pipeline (hdl/carry_save.py; explicit only); pipeline: fully parallel, scheduled for "
                        "--clock-mhz (hdl/vhdl.py); auto = the smallest that meets the budget: sequential when it "
                        "does at its clock (and --reuse is 1), else pipeline (default auto)")
    p.add_argument("--latency-budget-us", dest="latency_budget_us", type=positive_float, default=10.0,
                   help="latency budget, µs, of the sequential architecture and of auto's choice (default 10: 1 %% "
                        "of a 1 ms period)")
    p.add_argument("--placer", default=None, choices=list(NEXTPNR_PLACERS),
                   help="nextpnr's placer (default: static for the carry-save smc-cf, which it places at 164–166 "
                        "MHz against heap's 125; nextpnr's own, heap, otherwise)")
    p.add_argument("--vectors", type=int_at_least(MIN_VECTORS), default=10_000,
                   help=f"random vectors of the bit-exact check, >= {MIN_VECTORS} (default 10000)")
    p.add_argument("--seconds", type=positive_float, default=2.0, help="closed-loop co-simulation length, s > 0")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the vectors and runs (default 0)")
    p.add_argument("--no-sim", action="store_true", help="skip the GHDL simulations")
    p.add_argument("--no-synth", action="store_true", help="skip synthesis")
    p.set_defaults(func=_export_hdl)


def _check_controller(spec: str, accepted: tuple[str, ...]) -> None:
    """``UsageError`` for a ``--controller`` that is no known law, or whose ``policy:``/``best:`` path is missing."""
    from pathlib import Path

    kind, sep, path = spec.partition(":")
    if sep and kind in ("policy", "best"):
        if not path.strip():
            raise UsageError(f"--controller {spec}: expected a path after '{kind}:'")
        if not Path(path).exists():
            raise UsageError(f"--controller {spec}: {path} does not exist (expected "
                             f"{'an agent run folder or model .zip' if kind == 'policy' else 'a study folder'})")
        return
    if spec not in accepted:
        raise UsageError(f"--controller: unknown controller {spec!r}; accepted: {', '.join(accepted)}")


def _export_hdl(args: argparse.Namespace) -> int:
    from armbench.core.files import check_output_dir
    from armbench.core.robots import ROBOTS
    from armbench.core.scenarios import scenario_names

    from .export import CONTROLLERS, ExportConfig, export
    from .sim.runner import GHDL_MISSING, ghdl_available

    _check_controller(args.controller, CONTROLLERS)
    try:
        scenario_names(args.scenario)
    except ValueError as exc:
        raise UsageError(f"--scenario: {exc}") from None
    if args.gain_digits < 0:  # also refused while parsing
        raise UsageError(f"--gain-digits must be >= 0 (0 = exact gains on multipliers), got {args.gain_digits}")
    n_dof = ROBOTS[args.robot].n_dof
    if args.joints > n_dof:
        raise UsageError(f"--joints must be an integer from 1 to {n_dof} for {args.robot}, got {args.joints}")
    cfg = ExportConfig(robot=args.robot, controller=args.controller, model=args.model, out=args.out,
                       joints=args.joints,
                       scenario=args.scenario, reuse=args.reuse, clock_mhz=args.clock_mhz,
                       input_width=args.input_width, width=args.width, output_width=args.output_width,
                       max_width=args.max_width, rounding=args.rounding, vectors=args.vectors,
                       gain_digits=args.gain_digits or None, architecture=args.architecture,
                       latency_budget_us=args.latency_budget_us,
                       closed_loop_seconds=args.seconds, seed=args.seed, plant=args.plant,
                       state_samples=args.state_samples, simulate=not args.no_sim,
                       synth=not args.no_synth, placer=args.placer)
    check_output_dir(cfg.out)
    if (cfg.simulate or cfg.synth) and not ghdl_available():
        raise UsageError(GHDL_MISSING)
    try:
        report = export(cfg, progress=lambda msg: print(msg, flush=True))
    except RuntimeError as exc:  # a tool failed (GHDL, yosys, nextpnr): its log tail is in the message
        print(f"armbench export-hdl: error: {exc}", file=sys.stderr)
        return 1
    print()
    print(report["markdown"])
    ok = report.get("bit_exact", {}).get("passed", True) and report.get("closed_loop", {}).get("passed_golden", True)
    return 0 if ok else 1
