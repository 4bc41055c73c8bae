"""The export report as markdown: synthesis beside seed 000's Spartan-3E figures, verification, quantisation."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: seed 000's FPGA implementation of the model-free smc-cf part (Spartan-3E; its synthesis summary)
SEED000 = {"device": "Spartan-3E", "fmax_mhz": 63.6, "period_ns": 15.7, "flip_flops": 216, "luts": 610,
           "mult18": 27, "input_bits": 30, "output_bits": 35}


def _f(x: Any, fmt: str = ".1f") -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return format(x, fmt)


def synthesis_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """Markdown table: one column per design (synthesis dicts with latency), plus seed 000's column."""
    names = list(rows)
    head = "| | " + " | ".join(names) + " | seed 000 (Spartan-3E) |"
    lines = [head, "|---" * (len(names) + 2) + "|"]

    def row(label: str, key, seed_value) -> None:
        vals = [_f(key(r)) if not isinstance(key(r), str) else key(r) for r in rows.values()]
        lines.append(f"| {label} | " + " | ".join(vals) + f" | {seed_value} |")

    row("device", lambda r: "LFE5U-45F", SEED000["device"])
    row("Fmax (MHz)", lambda r: r.get("fmax_mhz"), SEED000["fmax_mhz"])
    row("latency (cycles)", lambda r: _f(r.get("latency_cycles"), "d"), "—")
    row("latency (ns) at Fmax", lambda r: r.get("latency_ns"), f"{SEED000['period_ns']} (one period)")
    row("LUT4", lambda r: _f(r.get("luts"), "d"), SEED000["luts"])
    row("flip-flops", lambda r: _f(r.get("flip_flops"), "d"), SEED000["flip_flops"])
    row("MULT18X18D", lambda r: _f(r.get("mult18"), "d"), f"{SEED000['mult18']} (MULT18X18)")
    row("input / output bits", lambda r: r.get("io_bits", "—"),
        f"{SEED000['input_bits']} / {SEED000['output_bits']}")
    return "\n".join(lines)


def markdown_report(report: Mapping[str, Any]) -> str:
    """The whole report of :func:`armbench.hdl.export.export` as markdown."""
    cfg = report["config"]
    q = report["quantisation"]
    out = [f"# HDL export: {cfg['controller']} on {cfg['robot']} ({cfg['joints']} joints)", "",
           f"Entity `{report['entity']}` in `{report['vhdl']}`: latency {report['latency_cycles']} clock cycles "
           f"from the strobe to `valid`; {report['multipliers']} multipliers.", ""]
    syn = report.get("synthesis")
    if syn:
        ins = [s for s in q["signals"] if s["op"] == "input"]
        outs = [s for s in q["signals"] if s["op"] == "output"]
        row = {**syn, "latency_cycles": report["latency_cycles"],
               "io_bits": f"{ins[0]['width'] if ins else '—'} / {outs[0]['width'] if outs else '—'}"}
        out += ["## Synthesis (ghdl --synth → yosys synth_ecp5 → nextpnr-ecp5)", "",
                synthesis_table({report["entity"]: row}), "",
                f"Target clock {syn['target_mhz']:g} MHz; Fmax from nextpnr's timing analysis after place and route.",
                ""]
        fmax, budget = syn.get("fmax_mhz"), cfg.get("latency_budget_us")
        if fmax and budget:
            at_fmax = report["latency_cycles"] / float(fmax)
            out += [f"- target clock: **{'met' if fmax >= syn['target_mhz'] else 'missed'}** (Fmax {fmax:.1f} MHz); "
                    f"latency at Fmax {at_fmax:.2f} µs, latency budget {budget:g} µs: "
                    f"**{'met' if at_fmax <= budget else 'missed'}**", ""]
    be = report.get("bit_exact")
    if be:
        out += ["## Verification (GHDL + cocotb)", "",
                f"- bit-exact vs the golden model: **{'pass' if be['passed'] else 'FAIL'}**, {be['vectors']} vectors "
                f"(extremes, full-range random, typical), {be['outputs_compared']} outputs compared, "
                f"{be['outputs_differing']} differing; the golden model saturated {be['golden_overflows']} times on "
                + ("these vectors (overflow cases exercised)." if be["golden_overflows"] else
                   "these vectors: the formats prove that no internal signal can overflow.")]
        if "overflow_samples" in be:
            out += [f"- `overflow` flag vs the golden model: {be['overflow_differing']} of {be['vectors']} samples "
                    f"differing ({be['overflow_samples']} samples saturated); `overflow_count` and `missed_count` "
                    "checked after every sample."]
    cl = report.get("closed_loop")
    if cl and "rms_hdl_all" in cl:
        out += [f"- closed loop, {cl['seconds']:g} s on the analytic plant ({cl['samples']} control periods): RMS "
                f"tracking error HDL {cl['rms_hdl_all']:.4e} rad vs float {cl['rms_float_all']:.4e} rad "
                f"({cl.get('reference', 'the float graph')}) "
                f"(difference {100 * cl['relative_difference']:.2f} %, criterion ≤ 5 %: "
                f"**{'met' if cl['within_5_percent'] else 'NOT met'}**); HDL = golden at every period: "
                f"{cl['golden_mismatches'] == 0}.",
                "- per joint (rad): HDL " + ", ".join(f"{v:.3e}" for v in cl["rms_hdl"]) + "; float "
                + ", ".join(f"{v:.3e}" for v in cl["rms_float"])]
    out += ["", "## Quantisation", "",
            f"Ranges from {q['samples']} samples of the float controller in scenario `{cfg['scenario']}`; "
            f"rounding `{report.get('rounding', cfg['rounding'])}`, saturation wherever the formats do not prove that "
            f"a value fits; {q['overflows_total']} saturations on the logged run.", "",
            "| output | format | SQNR (dB) | max abs error |", "|---|---|---|---|"]
    for name, o in q["outputs"].items():
        out.append(f"| {name} | {o['format']} | {_f(o['sqnr_db'])} | {o['max_abs_error']:.3g} |")
    out += ["", "| signal | op | format | logged range | overflows |", "|---|---|---|---|---|"]
    for s in q["signals"]:
        lo, hi = s["range"]
        out.append(f"| {s['name']} | {s['op']} | {s['format']} | [{lo:.4g}, {hi:.4g}] | {s['overflows']} |")
    return "\n".join(out) + "\n"


def policy_markdown_report(report: Mapping[str, Any], source: str) -> str:
    """The report of :func:`armbench.hdl.export.export_policy` (policy ``source``) as markdown."""
    lines = [f"# HDL export: policy {source}", "",
             f"Entity `{report['entity']}` in `{report['vhdl']}`: reuse factor {report['reuse']}, "
             f"{report['multipliers']} multipliers, latency {report['latency_cycles']} cycles.", ""]
    if "synthesis" in report:
        lines += [synthesis_table({report["entity"]: {**report["synthesis"],
                                                      "latency_cycles": report["latency_cycles"]}}), ""]
    if "bit_exact" in report:
        be = report["bit_exact"]
        lines.append(f"- bit-exact vs the golden model: **{'pass' if be['passed'] else 'FAIL'}**, {be['vectors']} "
                     f"vectors, {be['outputs_differing']} of {be['outputs_compared']} outputs differing, "
                     f"{be.get('overflow_flags_differing', 0)} overflow flags and {be.get('counters_differing', 0)} "
                     f"counter readings differing (the golden model's overflow on "
                     f"{be.get('golden_overflow_samples', 0)} samples).")
    lines.append("- closed loop: not run for policies (the policy observes the env, not the plant-signal ports).")
    return "\n".join(lines) + "\n"


__all__ = ["SEED000", "markdown_report", "policy_markdown_report", "synthesis_table"]
