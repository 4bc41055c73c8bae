"""Figures of the "smc-full"/"ctc-pd" front ends (operation counts) and of the policy MLP in hardware.

    .venv/bin/python benchmarks/bench_hdl_policy.py [--policy RUN_DIR] [--net 64,64] [--reuse R] [--synth]
        [--router router2] [--placer heap|static|sa] [--timeout-min 180] [--out build/bench_hdl_policy]

Prints the op counts (multiplies split into signal×signal and signal×constant, adds, sin/cos) of the smc-full and
ctc-pd graphs for both trig forms; then quantises a policy (``--policy``: a trained SB3 run; default: an untrained
SAC actor with ``--net`` hidden layers on the armbench PUMA env's spaces, weights from seed 0, observations drawn
from the env's reference episodes), prints its quantisation report, its schedule at every reuse factor from the
smallest that fits the LFE5U-45F's 72 MULT18X18D up to ``--reuse``, and with ``--synth`` synthesises the design at
``--reuse`` (ghdl --synth → Yosys synth_ecp5 → nextpnr-ecp5) and prints LUTs, flip-flops, MULT18X18D, Fmax and the
latency in µs at that Fmax.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from armbench.hdl.synth import NEXTPNR_PLACERS, NEXTPNR_ROUTERS


def op_counts() -> None:
    from armbench.hdl.frontends import smc_full

    print("| graph | trig | mul (sig×sig) | mul (sig×const) | add/sub/neg | sin | cos | clamp | nodes |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, build in (("smc-full", smc_full.build_dag), ("ctc-pd", smc_full.build_ctc_dag)):
        for trig in smc_full.TRIG_FORMS:
            s = smc_full.op_summary(build("puma560", trig=trig))
            print(f"| {name} | {trig} | {s['mul_var']} | {s['mul_const']} | {s['add']} | {s['sin']} | {s['cos']} | "
                  f"{s['clamp']} | {s['nodes']} |")


def _default_policy(net: tuple[int, ...], out: Path):
    """An untrained SAC actor on the armbench PUMA env (seed 0) and env observations from zero-action episodes."""
    import armbench.envs  # noqa: F401 - registers the env ids
    import gymnasium as gym
    from armbench.hdl.frontends.policy import load_policy
    from stable_baselines3 import SAC

    env = gym.make("armbench/Puma560-v0")
    obs = []
    for ep in range(3):
        o, _ = env.reset(seed=ep)
        for _ in range(300):
            obs.append(o)
            o, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
            if term or trunc:
                break
    model = SAC("MlpPolicy", env, policy_kwargs=dict(net_arch=list(net)), seed=0, device="cpu")
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    return load_policy(out / "model.zip"), np.array(obs, dtype=np.float64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", help="SB3 run folder or model .zip (default: an untrained SAC actor)")
    ap.add_argument("--net", default="64,64", help="hidden layers of the default actor (default 64,64)")
    ap.add_argument("--reuse", type=int, default=None, help="reuse factor to emit/synthesise (default: the smallest "
                                                              "that fits the device)")
    ap.add_argument("--synth", action="store_true", help="synthesise and place-and-route the MLP (slow)")
    ap.add_argument("--clock-mhz", type=float, default=100.0, help="nextpnr target clock (default 100)")
    ap.add_argument("--router", default="router2", choices=NEXTPNR_ROUTERS,
                    help="nextpnr router (default router2: router1 had not finished a 64×64 actor after 2 h)")
    ap.add_argument("--placer", default=None, choices=NEXTPNR_PLACERS,
                    help="nextpnr placer (default: nextpnr's own, heap)")
    ap.add_argument("--timeout-min", type=float, default=180.0, help="place-and-route time limit, min (default 180)")
    ap.add_argument("--out", default="build/bench_hdl_policy")
    args = ap.parse_args()
    from armbench.hdl import mlp

    out = Path(args.out)
    t0 = time.perf_counter()
    op_counts()
    print(f"(op counts in {time.perf_counter() - t0:.1f} s)\n")
    if args.policy:
        from armbench.hdl.frontends.policy import load_policy

        spec, obs = load_policy(args.policy), None
    else:
        spec, obs = _default_policy(tuple(int(v) for v in args.net.split(",")), out / "policy")
    q = mlp.quantise_mlp(spec, obs)
    rep = q.report(obs if obs is not None else np.random.default_rng(1).normal(spec.obs_mean, spec.obs_std,
                                                                               (2000, spec.n_obs)))
    print(f"policy {spec.algorithm}: {spec.n_obs} -> {[la.n_out for la in spec.layers]}, output {spec.output}; "
          f"SQNR {rep['sqnr_db']:.1f} dB, max |action error| {rep['max_abs_error']:.4g} on {rep['samples']} obs")
    for s in rep["signals"]:
        print(f"  {s['signal']:14s} {s['format']:9s} overflows {s['overflows']}")
    r_min = mlp._min_reuse(q, mlp.ECP5_45F_MULTIPLIERS)
    reuse = args.reuse or r_min
    print(f"\nsmallest reuse that fits 72 MULT18X18D: {r_min}")
    print("| reuse | multipliers | MULT18 | latency (cycles) |")
    print("|---|---|---|---|")
    for r in sorted({r_min, reuse, 2 * r_min, 4 * r_min}):
        sched = mlp.schedule_mlp(q, r)
        print(f"| {r} | {sum(s.multipliers for s in sched)} | "
              f"{sum(s.multipliers * s.dsp_per_multiplier for s in sched)} | {sum(s.latency for s in sched)} |")
    em = mlp.emit_mlp_vhdl(q, reuse=reuse, out_dir=out / "hdl")
    print(f"\nemitted {em.path}: reuse {reuse}, latency {em.latency} cycles, {em.multipliers} multipliers, "
          f"{em.rom_bits} ROM bits")
    if args.synth:
        from armbench.hdl.synth import synthesise

        t1 = time.perf_counter()
        try:
            syn = synthesise([em.path], em.entity, out / "synth", target_mhz=args.clock_mhz,
                             timeout=args.timeout_min * 60.0, router=args.router, placer=args.placer)
        except RuntimeError as exc:
            print(f"synthesis ({time.perf_counter() - t1:.0f} s): not finished: {exc}")
            return
        lat = f"{em.latency / syn.fmax_mhz:.3f} µs" if syn.fmax_mhz else "n/a"
        print(f"synthesis ({time.perf_counter() - t1:.0f} s): LUT4 {syn.luts}, FF {syn.flip_flops}, "
              f"MULT18X18D {syn.mult18}, Fmax {syn.fmax_mhz} MHz, latency {em.latency} cycles = {lat}")


if __name__ == "__main__":
    main()
