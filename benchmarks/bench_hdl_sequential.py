"""The sequential (time-multiplexed) HDL architecture per controller: ALUs for a latency budget, latency, and (with
``--synth``) its synthesis figures against the fully parallel pipeline of the same graph (ECP5, nextpnr-ecp5 Fmax).

    .venv/bin/python benchmarks/bench_hdl_sequential.py [--budget-us 10] [--clock-mhz 100]
        [--controllers smc-cf,pd,smc-full,ctc-pd,pid,ctc-pid,smc] [--robot puma560] [--model paper]
        [--synth] [--no-pipeline] [--bit-exact N] [--out build/bench_hdl_sequential]

``--model`` is the model of the model-based laws (smc-full, ctc-pd, ctc-pid, smc, dob-ismc, fuzzy-hybrid): "paper"
(default: the figures of docs/hdl.md) or "plant" (the URDF model of the PyBullet plant, as the study uses); the range
run is on the PyBullet plant either way.

Targets: smc-cf (6 joints, gains to 4 signed digits) ≤ 1,000 LUT4-equivalents and 0 MULT18X18D within the budget;
smc-full and dob-ismc (6 joints) fit an LFE5U-25F (24,288 LUT4, 28 MULT18X18D, 56 DP16KD) within the budget.
The budget is checked at the clock nextpnr reached (Fmax), and at ``--clock-mhz`` without synthesis.

LUT4-equivalents: LUT4 cells + 2 per CCU2C (a carry cell is two LUT4s and their carry logic) + 4 per
TRELLIS_DPR16X4 (a 16×4 LUT RAM occupies the four LUT4s of two slices); the slices' PFUMX/L6MUX21 wide-function
multiplexers are not counted (they are not LUTs). nextpnr's own count of used LUT4 sites (TRELLIS_COMB) is printed
beside it.

``--bit-exact N`` runs the export's GHDL check (:func:`armbench.hdl.export.simulate_bit_exact`, cocotb's
tb_vectors on the export's N test vectors, seed 0, the samples in sequence so that delays and states carry over)
on each sequential design and prints the outputs compared, differing, and the golden model's saturations.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from armbench.hdl.export import ExportConfig, build_controller, nodsp_of, quantise, simulate_bit_exact
from armbench.hdl.sequential import choose_units, generate_sequential_vhdl, sequential_latency
from armbench.hdl.synth import ECP5_45F_MULT18, synthesise
from armbench.hdl.vhdl import generate_vhdl

CONTROLLERS = ("smc-cf", "pd", "smc-full", "ctc-pd", "pid", "ctc-pid", "smc")
MODEL_BASED = ("smc-full", "ctc-pd", "ctc-pid", "smc", "dob-ismc", "fuzzy-hybrid")  # the laws with a model (--model)
LFE5U_25F = {"luts": 24_288, "mult18": 28, "dp16kd": 56}
SMC_CF_MAX_LUT4 = 1_000


def golden_model(controller: str, joints: int = 6, robot: str = "puma560", model: str = "paper"):
    """(golden model, config, logged inputs) of the controller as the export builds it (pipeline formats, which
    the sequential designs use too; ``model`` for the model-based laws)."""
    model = model if controller in MODEL_BASED else "plant"
    cfg = ExportConfig(robot=robot, controller=controller, joints=joints, range_seconds=3.0, architecture="pipeline",
                       model=model)
    dag, overrides, _ = build_controller(cfg)
    qdag, log, _ = quantise(dag, cfg, overrides)
    return qdag, cfg, log


def lut4_equivalents(cells: dict[str, int]) -> int:
    """LUT4 + 2·CCU2C + 4·TRELLIS_DPR16X4 (see the module docstring)."""
    return cells.get("LUT4", 0) + 2 * cells.get("CCU2C", 0) + 4 * cells.get("TRELLIS_DPR16X4", 0)


def nextpnr_comb(log_dir: Path) -> int | None:
    """nextpnr's count of used TRELLIS_COMB (LUT4 sites) from its log, or None."""
    log = Path(log_dir) / "nextpnr.log"
    if not log.exists():
        return None
    found = re.findall(r"TRELLIS_COMB:\s+(\d+)/", log.read_text(errors="replace"))
    return int(found[-1]) if found else None


def synth_row(text: str, entity: str, latency: int, out: Path, clock_mhz: float, nodsp: bool) -> dict:
    """Synthesise one design; its figures with LUT4-equivalents and the latency in µs at Fmax."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{entity}.vhd"
    path.write_text(text)
    t0 = time.perf_counter()
    syn = synthesise([path], entity, out / "synth", target_mhz=clock_mhz, nodsp=nodsp, timeout=7200)
    row = {**syn.as_dict(), "lut4_eq": lut4_equivalents(syn.cells), "dp16kd": syn.cells.get("DP16KD", 0),
           "comb": nextpnr_comb(out / "synth"), "latency_cycles": latency, "seconds": time.perf_counter() - t0}
    row["latency_us"] = latency / syn.fmax_mhz if syn.fmax_mhz else None
    return row


def target(controller: str, row: dict, budget_us: float) -> str:
    """"met"/"missed" against the controller's target (see the module docstring); "" for the others."""
    lat = row.get("latency_us")
    in_budget = lat is not None and lat <= budget_us
    if controller == "smc-cf":
        ok = row["lut4_eq"] <= SMC_CF_MAX_LUT4 and row["mult18"] == 0 and in_budget
        return f"≤ {SMC_CF_MAX_LUT4} LUT4-eq, 0 MULT18, ≤ {budget_us:g} µs: {'met' if ok else 'missed'}"
    if controller in ("smc-full", "dob-ismc"):
        ok = (row["lut4_eq"] <= LFE5U_25F["luts"] and row["mult18"] <= LFE5U_25F["mult18"]
              and row["dp16kd"] <= LFE5U_25F["dp16kd"] and in_budget)
        return f"fits LFE5U-25F, ≤ {budget_us:g} µs: {'met' if ok else 'missed'}"
    return ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-us", type=float, default=10.0, help="latency budget, µs (default 10)")
    ap.add_argument("--clock-mhz", type=float, default=100.0, help="clock for choosing the units and for nextpnr")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--robot", default="puma560", choices=["puma560", "prob"])
    ap.add_argument("--model", default="paper", choices=["paper", "plant"],
                    help="the model of the model-based laws (default paper)")
    ap.add_argument("--synth", action="store_true", help="synthesise (slow: nextpnr under WebAssembly)")
    ap.add_argument("--no-pipeline", action="store_true", help="with --synth: skip the pipeline architecture")
    ap.add_argument("--bit-exact", type=int, default=0, metavar="N",
                    help="check each sequential design bit for bit in GHDL on N vectors (0: skip; default 0)")
    ap.add_argument("--out", default="build/bench_hdl_sequential")
    args = ap.parse_args()
    rows = []
    checks = {}
    for controller in args.controllers.split(","):
        qdag, cfg, log = golden_model(controller, robot=args.robot, model=args.model)
        units = choose_units(qdag, args.budget_us, args.clock_mhz)
        lat = sequential_latency(qdag, units, latency_budget_us=args.budget_us, clock_mhz=args.clock_mhz)
        print(f"{controller}: {len(qdag.dag.nodes)} nodes; {units} ALU(s) for {args.budget_us:g} µs at "
              f"{args.clock_mhz:g} MHz; the design (cheapest schedule within the budget): {lat} cycles = "
              f"{lat / args.clock_mhz:.2f} µs; shortest schedules: 1 unit {sequential_latency(qdag, 1)}, "
              f"2: {sequential_latency(qdag, 2)}, 4: {sequential_latency(qdag, 4)} cycles", flush=True)
        name = controller.replace("-", "_")
        design = generate_sequential_vhdl(qdag, f"{name}_seq", clock_mhz=args.clock_mhz, units=units,
                                          latency_budget_us=args.budget_us)
        if args.bit_exact:
            out = Path(args.out) / controller / "bit_exact"
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{design.entity}.vhd").write_text(design.text)
            t0 = time.perf_counter()
            res = simulate_bit_exact(qdag, design, out / f"{design.entity}.vhd", out / "sim", args.bit_exact, 0, log)
            checks[controller] = res
            print(f"  bit-exact: {'pass' if res['passed'] else 'FAIL'}, {res['vectors']} vectors, "
                  f"{res['outputs_compared']} outputs compared, {res['outputs_differing']} differing, "
                  f"{res['golden_overflows']} golden-model saturations ({time.perf_counter() - t0:.0f} s)", flush=True)
        if not args.synth:
            continue
        row = synth_row(design.text, design.entity, design.latency, Path(args.out) / controller / "sequential",
                        args.clock_mhz, nodsp=False)
        rows.append((controller, f"sequential ({units} ALU)", row))
        print(f"  sequential: {row['lut4_eq']} LUT4-eq, {row['mult18']} MULT18X18D, Fmax {row['fmax_mhz']} MHz",
              flush=True)
        if args.no_pipeline:
            continue
        for reuse in (1, 2, 3, 4, 6, 8):  # the pipeline: the smallest reuse factor that fits the LFE5U-45F
            pipe = generate_vhdl(qdag, f"{name}_pipe", clock_mhz=args.clock_mhz, reuse=reuse)
            if pipe.dsp_estimate <= ECP5_45F_MULT18:
                break
        nodsp = nodsp_of(qdag, cfg)  # products by constants in LUTs at reuse 1, as the export does
        row = synth_row(pipe.text, pipe.entity, pipe.latency, Path(args.out) / controller / "pipeline",
                        args.clock_mhz, nodsp=nodsp and reuse == 1)
        rows.append((controller, f"pipeline (reuse {reuse})", row))
    if rows:
        print()
        print("| controller | architecture | LUT4-eq | (LUT4 + CCU2C + DPR16X4) | nextpnr LUT4 sites | FF | MULT18X18D "
              "| DP16KD | Fmax (MHz) | latency (cycles) | latency (µs) at Fmax | bit-exact (differing / compared) "
              "| target |")
        print("|---" * 13 + "|")
        for controller, arch, r in rows:
            c = r["cells"]
            lat_us = f"{r['latency_us']:.3f}" if r["latency_us"] else "—"
            fmax = f"{r['fmax_mhz']:.1f}" if r["fmax_mhz"] else "—"
            check = checks.get(controller) if arch.startswith("seq") else None
            exact = f"{check['outputs_differing']} / {check['outputs_compared']}" if check else ""
            print(f"| {controller} | {arch} | {r['lut4_eq']} | ({c.get('LUT4', 0)} + {c.get('CCU2C', 0)} + "
                  f"{c.get('TRELLIS_DPR16X4', 0)}) | {r['comb'] or '—'} | {r['flip_flops']} | {r['mult18']} | "
                  f"{r['dp16kd']} | {fmax} | {r['latency_cycles']} | {lat_us} | {exact} | "
                  f"{target(controller, r, args.budget_us) if arch.startswith('seq') else ''} |")


if __name__ == "__main__":
    main()
