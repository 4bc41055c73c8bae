"""``armbench export-hdl``: quantise, generate, simulate and synthesise a controller as fixed-point VHDL."""

from __future__ import annotations

import argparse
import sys
from typing import Any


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
                   help="smc-cf (seed 000's model-free FPGA law) | smc-full (with τ_eq) | pd | ctc-pd | policy:PATH | "
                        "best:STUDY_DIR (default smc-cf)")
    p.add_argument("--out", default="build/hdl", help="output directory (default build/hdl)")
    p.add_argument("--joints", type=int, default=6, help="controlled joints 1..N (default 6)")
    p.add_argument("--scenario", default="nominal", help="scenario of the range-analysis and closed-loop runs")
    p.add_argument("--reuse", type=int, default=1, help="multiplier reuse factor (1 = fully parallel)")
    p.add_argument("--clock-mhz", type=float, default=150.0, help="target clock for pipelining and nextpnr")
    p.add_argument("--input-width", type=int, default=26, help="bits of every input port (default 26)")
    p.add_argument("--width", type=int, default=18, help="bits of internal signals (default 18)")
    p.add_argument("--output-width", type=int, default=18, help="bits of every output port (default 18)")
    p.add_argument("--max-width", type=int, default=48, help="widest signal allowed (default 48)")
    p.add_argument("--rounding", default=None, choices=["nearest", "truncate"],
                   help="rounding of every narrowing (default: truncate for smc-cf's shift-add form, where dropping "
                        "bits is a wire; nearest = round half up otherwise)")
    p.add_argument("--gain-digits", type=int, default=4,
                   help="smc-cf: folded gains rounded to at most this many signed powers of two and built from "
                        "shifts and adds (default 4); 0 = exact 18-bit gains on multipliers")
    p.add_argument("--architecture", default="auto", choices=["auto", "carry-save", "pipeline"],
                   help="smc-cf's shift-add form as the 4-cycle carry-save pipeline (hdl/carry_save.py) or as the "
                        "generic pipeline scheduled for --clock-mhz (hdl/vhdl.py); auto = carry-save where it "
                        "applies (smc-cf with gain digits), pipeline otherwise (default auto)")
    p.add_argument("--placer", default=None, choices=list(NEXTPNR_PLACERS),
                   help="nextpnr's placer (default: static for the carry-save smc-cf, which it places at 164–166 "
                        "MHz against heap's 125; nextpnr's own, heap, otherwise)")
    p.add_argument("--vectors", type=int, default=10_000, help="random vectors of the bit-exact check")
    p.add_argument("--seconds", type=float, default=2.0, help="closed-loop co-simulation length, s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-sim", action="store_true", help="skip the GHDL simulations")
    p.add_argument("--no-synth", action="store_true", help="skip synthesis")
    p.set_defaults(func=_export_hdl)


def _export_hdl(args: argparse.Namespace) -> int:
    from .export import ExportConfig, export
    from .sim.runner import GHDL_MISSING, ghdl_available

    if args.gain_digits < 0:
        print(f"error: --gain-digits must be ≥ 0 (0 = exact gains on multipliers), got {args.gain_digits}",
              file=sys.stderr)
        return 2
    cfg = ExportConfig(robot=args.robot, controller=args.controller, out=args.out, joints=args.joints,
                       scenario=args.scenario, reuse=args.reuse, clock_mhz=args.clock_mhz,
                       input_width=args.input_width, width=args.width, output_width=args.output_width,
                       max_width=args.max_width, rounding=args.rounding, vectors=args.vectors,
                       gain_digits=args.gain_digits or None, architecture=args.architecture,
                       closed_loop_seconds=args.seconds, seed=args.seed, simulate=not args.no_sim,
                       synth=not args.no_synth, placer=args.placer)
    if (cfg.simulate or cfg.synth) and not ghdl_available():
        print(f"error: {GHDL_MISSING}", file=sys.stderr)
        return 2
    try:
        report = export(cfg, progress=lambda msg: print(msg, flush=True))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a tool failed (GHDL, yosys, nextpnr): its log tail is in the message
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print()
    print(report["markdown"])
    ok = report.get("bit_exact", {}).get("passed", True) and report.get("closed_loop", {}).get("passed_golden", True)
    return 0 if ok else 1
