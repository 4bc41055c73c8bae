"""How an exported design's fixed point carries to scenarios its range run did not see: the golden model (what the
VHDL computes, bit for bit) against the float law in closed loop, per scenario, with and without the random states
of the range run (``ExportConfig.state_samples``).

    .venv/bin/python benchmarks/bench_hdl_scenarios.py [--robot puma560] [--controller dob-ismc] [--model plant]
        [--range-scenario nominal] [--scenarios nominal,time-varying,constant] [--state-samples 0,2000]
        [--seconds 2] [--plant pybullet] [--width W]

Target (the export's closed-loop check): the golden model's RMS tracking error within 5 % of the float law's, in
nominal and in a disturbed scenario the range run did not see. Prints one row per (state samples, scenario).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from armbench.hdl.export import ExportConfig, build_controller, plant_of, quantise
from armbench.hdl.golden import FloatStepper
from armbench.hdl.sim.plant import run_loop


def rms(loop) -> float:
    """RMS over joints and time of a finished :class:`~armbench.hdl.sim.plant.PlantLoop`, rad."""
    return float(np.sqrt(np.mean(loop.rms_error() ** 2)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="puma560", choices=["puma560", "prob"])
    ap.add_argument("--controller", default="dob-ismc")
    ap.add_argument("--model", default="plant", choices=["plant", "paper"])
    ap.add_argument("--range-scenario", default="nominal", help="the scenario of the range run (default nominal)")
    ap.add_argument("--scenarios", default="nominal,time-varying,constant", help="closed-loop scenarios")
    ap.add_argument("--state-samples", default="0,2000", help="random states added to the range run, per row")
    ap.add_argument("--seconds", type=float, default=2.0, help="closed-loop length, s (default 2)")
    ap.add_argument("--plant", default="pybullet", choices=["pybullet", "analytic"])
    ap.add_argument("--width", type=int, default=None, help="internal signal bits (default: the export's)")
    args = ap.parse_args()
    print("| state samples | scenario | float RMS (rad) | golden RMS (rad) | golden / float − 1 | within 5 % |")
    print("|---|---|---|---|---|---|")
    for samples in (int(s) for s in args.state_samples.split(",")):
        cfg = ExportConfig(robot=args.robot, controller=args.controller, model=args.model,
                           scenario=args.range_scenario, plant=args.plant, state_samples=samples,
                           width=args.width, simulate=False, synth=False)
        dag, overrides, _ = build_controller(cfg)
        t0 = time.perf_counter()
        qdag, _, _ = quantise(dag, cfg, overrides)
        print(f"<!-- {dag.name}: ranges on {args.range_scenario} + {samples} states in "
              f"{time.perf_counter() - t0:.0f} s -->", flush=True)
        for scenario in args.scenarios.split(","):
            loop_kwargs = dict(robot=args.robot, scenario=scenario, seconds=args.seconds, joints=cfg.joints,
                               seed=cfg.seed, **plant_of(cfg))
            float_loop, _ = run_loop(FloatStepper(dag).step, dag.inputs, **loop_kwargs)
            golden_loop, _ = run_loop(qdag.stepper().step, dag.inputs, **loop_kwargs)
            f, g = rms(float_loop), rms(golden_loop)
            print(f"| {samples} | {scenario} | {f:.4e} | {g:.4e} | {100 * (g / f - 1):+.2f} % | "
                  f"{'yes' if abs(g - f) <= 0.05 * f else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
