"""Synthesis benchmark of the HDL exports against their first targets (ECP5 LFE5U-45F, nextpnr-ecp5 Fmax).

    .venv/bin/python benchmarks/bench_hdl.py [--out build/bench_hdl] [--clock-mhz 150] [--skip-full] [--skip-cf]
        [--policy RUN]
        [--dsp auto|on|off] [--seeds 1,2,3] [--smc-cf-clock-mhz MHZ] [--gain-digits D]
        [--architecture auto|carry-save|pipeline] [--placer heap|sa|static]

Targets: smc-cf (6 joints) ≥ 150 MHz with ≤ 4 cycles latency; smc-full ≥ 100 MHz with ≤ 1 µs latency; the
policy's latency at its Fmax for the chosen reuse factor. smc-cf and smc-full take the smallest reuse factor whose
design fits the 72 MULT18X18D of the LFE5U-45F. smc-cf is built in the export's architecture (``--architecture``,
default auto: the 4-cycle carry-save pipeline of armbench.hdl.carry_save). Prints the table beside seed 000's
Spartan-3E figures; designs that cannot be synthesised here are reported with the reason.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from armbench.hdl.export import (
    ExportConfig,
    architecture_of,
    build_controller,
    generate,
    nodsp_of,
    placer_of,
    quantise,
)
from armbench.hdl.report import synthesis_table
from armbench.hdl.synth import ECP5_45F_MULT18, NEXTPNR_PLACERS, synthesise


def run(controller: str, clock_mhz: float, out: str, reuse: int | None = None, dsp: str = "auto",
        seed: int = 1, schedule_mhz: float | None = None, gain_digits: int | None = 4,
        architecture: str = "auto", placer: str | None = None) -> dict:
    """Synthesise ``controller``; ``reuse=None``: the smallest reuse factor whose design fits the 72 MULT18X18D.

    ``dsp``: "auto" builds the products in LUTs (``synth_ecp5 -nodsp``) when they all have a constant operand and
    are not shared (reuse 1) or the design is carry-save, "on" always uses MULT18X18D, "off" never."""
    cfg = ExportConfig(controller=controller, joints=6, clock_mhz=clock_mhz, range_seconds=3.0,
                       gain_digits=gain_digits, architecture=architecture, placer=placer)
    dag, overrides, _ = build_controller(cfg)
    qdag, _, _ = quantise(dag, cfg, overrides)
    for r in ([reuse] if reuse else [1, 2, 3, 4, 6, 8, 12, 16]):
        design = generate(qdag, dataclasses.replace(cfg, reuse=r, clock_mhz=schedule_mhz or clock_mhz))
        if design.dsp_estimate <= ECP5_45F_MULT18:
            break
    else:
        raise ValueError(f"{design.multipliers} multipliers need about {design.dsp_estimate} MULT18X18D even at "
                         f"reuse {r}; the LFE5U-45F has {ECP5_45F_MULT18}")
    path = f"{out}/{controller}/{design.entity}.vhd"
    import pathlib

    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(path).write_text(design.text)
    t0 = time.perf_counter()
    nodsp = dsp == "off" or (dsp == "auto" and nodsp_of(qdag, dataclasses.replace(cfg, reuse=r)))
    syn = synthesise([path], design.entity, f"{out}/{controller}/synth", target_mhz=clock_mhz, nodsp=nodsp,
                     seed=seed, placer=placer_of(cfg))
    row = {**syn.as_dict(), "latency_cycles": design.latency, "seconds": time.perf_counter() - t0, "reuse": r,
           "nodsp": nodsp, "seed": seed, "architecture": architecture_of(cfg), "placer": placer_of(cfg) or "heap"}
    if syn.fmax_mhz:
        row["latency_ns"] = design.latency * 1000.0 / syn.fmax_mhz
    ins = [qdag.input_format(n).width for n in dag.inputs]
    outs = [qdag.output_format(n).width for n in dag.outputs]
    row["io_bits"] = f"{max(ins)} / {max(outs)}"
    return row


def run_policy(path: str, reuse: int, out: str) -> dict:
    """The policy through the layer-structured MLP path (armbench.hdl.mlp) at ``reuse``, synthesised at 100 MHz."""
    from armbench.hdl import mlp
    from armbench.hdl.frontends.policy import load_policy

    qmlp = mlp.quantise_mlp(load_policy(path), None)
    emitted = mlp.emit_mlp_vhdl(qmlp, reuse=reuse, out_dir=f"{out}/policy")
    t0 = time.perf_counter()
    syn = synthesise([emitted.path], emitted.entity, f"{out}/policy/synth", target_mhz=100.0)
    row = {**syn.as_dict(), "latency_cycles": emitted.latency, "seconds": time.perf_counter() - t0, "reuse": reuse,
           "io_bits": f"{qmlp.in_fmt.width} / {qmlp.out_fmt.width}"}
    if syn.fmax_mhz:
        row["latency_ns"] = emitted.latency * 1000.0 / syn.fmax_mhz
    return row


def products(name: str, row: dict, gain_digits: int) -> str:
    if name == "smc-cf" and gain_digits:
        form = "carry-save sums" if row.get("architecture") == "carry-save" else "shift-add trees"
        return f"as {form} (gains to {gain_digits} signed digits)"
    return "in LUTs" if row.get("nodsp") else "on MULT18X18D"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/bench_hdl")
    ap.add_argument("--clock-mhz", type=float, default=150.0)
    ap.add_argument("--skip-full", action="store_true", help="skip smc-full")
    ap.add_argument("--skip-cf", action="store_true", help="skip smc-cf")
    ap.add_argument("--dsp", choices=("auto", "on", "off"), default="auto",
                    help="MULT18X18D for the products: auto = LUTs when all are by constants at reuse 1 (default)")
    ap.add_argument("--seeds", default="1", help="nextpnr seeds, comma-separated: each design is placed once per "
                    "seed and the table shows the median; every seed's Fmax is printed")
    ap.add_argument("--smc-cf-clock-mhz", type=float, default=None,
                    help="schedule smc-cf for this clock instead of --clock-mhz (trades latency for Fmax)")
    ap.add_argument("--gain-digits", type=int, default=4,
                    help="smc-cf: gains to D signed powers of two, shift-add (default 4); 0 = exact gains on "
                         "multipliers")
    ap.add_argument("--architecture", default="auto", choices=("auto", "carry-save", "pipeline"),
                    help="smc-cf: the 4-cycle carry-save pipeline or the generic one scheduled for the clock "
                         "(default auto = carry-save with gain digits)")
    ap.add_argument("--placer", default=None, choices=NEXTPNR_PLACERS,
                    help="nextpnr placer (default: static for the carry-save smc-cf, nextpnr's own, heap, otherwise)")
    ap.add_argument("--policy", default=None, help="an SB3 run folder or model .zip to synthesise as well")
    ap.add_argument("--policy-reuse", type=int, default=128, help="the policy's reuse factor (default 128)")
    args = ap.parse_args()
    rows, notes = {}, []
    for controller, clock in (("smc-cf", args.clock_mhz), ("smc-full", 100.0)):
        if (controller == "smc-full" and args.skip_full) or (controller == "smc-cf" and args.skip_cf):
            continue
        try:
            seeds = [int(x) for x in args.seeds.split(",")]
            extra = ({"schedule_mhz": args.smc_cf_clock_mhz, "gain_digits": args.gain_digits or None,
                      "architecture": args.architecture} if controller == "smc-cf" else {})
            runs = [run(controller, clock, f"{args.out}/seed{sd}" if len(seeds) > 1 else args.out, dsp=args.dsp,
                        seed=sd, placer=args.placer, **extra) for sd in seeds]
            runs.sort(key=lambda row: row["fmax_mhz"] or 0.0)
            rows[controller] = runs[(len(runs) - 1) // 2]  # the median (the lower one of an even count)
            if len(runs) > 1:
                notes.append(f"{controller}: Fmax over nextpnr seeds " + ", ".join(
                    f"{row['seed']}: {row['fmax_mhz']:.1f}" for row in sorted(runs, key=lambda x: x["seed"]))
                    + f" MHz; the table shows seed {rows[controller]['seed']} (median)")
        except (ValueError, RuntimeError, ImportError) as exc:
            notes.append(f"{controller}: not synthesised: {str(exc).splitlines()[0]}")
    if args.policy:
        try:
            rows["policy"] = run_policy(args.policy, args.policy_reuse, args.out)
        except (ValueError, RuntimeError, ImportError) as exc:
            notes.append(f"policy: not synthesised: {str(exc).splitlines()[0]}")
    else:
        notes.append("policy: pass --policy RUN_DIR (and --policy-reuse R) to synthesise an SB3 policy")
    print(synthesis_table(rows))
    print()
    targets = {"smc-cf": (150.0, None, 4), "smc-full": (100.0, 1000.0, None)}
    for name, row in rows.items():
        if name not in targets:
            print(f"{name}: reuse {row['reuse']}, Fmax {row['fmax_mhz']} MHz, latency {row['latency_cycles']} cycles "
                  f"= {row.get('latency_ns', float('nan')):.1f} ns at Fmax")
            continue
        fmin, ns_max, cyc_max = targets[name]
        ok_f = row["fmax_mhz"] is not None and row["fmax_mhz"] >= fmin
        ok_l = (cyc_max is None or row["latency_cycles"] <= cyc_max) and (
            ns_max is None or (row.get("latency_ns") or 1e9) <= ns_max)
        target = f"≤ {cyc_max} cycles" if cyc_max else f"≤ {ns_max:g} ns"
        print(f"{name}: Fmax {row['fmax_mhz']:.1f} MHz (target ≥ {fmin:g}: {'met' if ok_f else 'NOT met'}), latency "
              f"{row['latency_cycles']} cycles = {row.get('latency_ns', float('nan')):.1f} ns (target "
              f"{target}: {'met' if ok_l else 'NOT met'}); "
              f"reuse {row['reuse']}; products {products(name, row, args.gain_digits)}; nextpnr seed "
              f"{row.get('seed', 1)}, placer {row.get('placer', 'heap')}; synthesis + place and route "
              f"{row['seconds']:.0f} s")
    for n in notes:
        print(n)


if __name__ == "__main__":
    main()
