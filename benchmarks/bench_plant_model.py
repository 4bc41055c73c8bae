"""What the controller's model costs on the PyBullet plant: each model-based controller on the study's nominal
scenario (3 s, 1 ms, the robot's standard task), handed the plant's own model (``plant``) or the seed paper's
(``paper``), against the same controller on the analytic plant with its own model (the exact-model reference).

Prints, per robot and controller, the RMS error over the whole episode and after the transient (t ≥ 1 s,
``rms_tracking``) in mrad, and the ratio PyBullet-plant / analytic-own of the latter (target: ≤ 2). A fourth column
runs the URDF model on the analytic backend with PyBullet's integration scheme (semi-implicit Euler, 1 ms): it
separates what the integrator contributes from what the model does. The paper's
P-Rob task (seed 002's Table 1) is the reproduction's: ``armbench reproduce prob-dob-ismc``.

    python benchmarks/bench_plant_model.py [--robots puma560 prob] [--seed 100000]
"""

from __future__ import annotations

import argparse

from armbench.baselines import attach_controller, make_controller
from armbench.core.episodes import record_episode
from armbench.core.metrics import summarize
from armbench.envs.scenarios import make_scenario_env

CONTROLLERS = ("ctc-pd", "ctc-pid", "smc-cf", "fuzzy-hybrid", "dob-ismc")
#: (plant backend, controller model) of each column; on the analytic plant the paper model is the plant's own
RUNS = {"analytic, own model": ("analytic", "plant", {}),
        "analytic URDF, semi-implicit Euler": ("analytic", "plant", {"model_source": "urdf",
                                                                     "integrator": "semi-implicit-euler"}),
        "PyBullet, plant model": ("pybullet", "plant", {}), "PyBullet, paper model": ("pybullet", "paper", {})}
TARGET_RATIO = 2.0


def run(robot: str, controller: str, backend: str, model: str, options: dict, seed: int) -> tuple[float, float, bool]:
    """(RMS, RMS after 1 s, diverged) of one nominal episode, rad."""
    env = make_scenario_env(robot, "nominal", backend=backend, control_dt=0.01, **options)
    try:
        attach_controller(make_controller(controller, env.unwrapped.controller_model(model)), env)
        rec = record_episode(env, None, seed=seed)
    finally:
        env.close()
    m = summarize(rec.t, rec.e, rec.tau)
    return float(m["rms_overall"]), float(m["rms_tracking"]), rec.diverged


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", nargs="+", default=["puma560", "prob"])
    ap.add_argument("--seed", type=int, default=100_000)
    args = ap.parse_args()
    for robot in args.robots:
        print(f"\n{robot}, nominal scenario, mrad: RMS over 3 s / RMS over t ≥ 1 s")
        print(f"| controller | {' | '.join(RUNS)} | PyBullet-plant / analytic (t ≥ 1 s) |")
        print("|---|" + "---|" * (len(RUNS) + 1))
        for controller in CONTROLLERS:
            res = {label: run(robot, controller, b, m, o, args.seed) for label, (b, m, o) in RUNS.items()}
            ratio = res["PyBullet, plant model"][1] / res["analytic, own model"][1]
            cells = [f"{1e3 * r:.3f} / {1e3 * t:.4f}" + (" (diverged)" if d else "") for r, t, d in res.values()]
            verdict = "met" if ratio <= TARGET_RATIO else "MISSED"
            print(f"| {controller} | {' | '.join(cells)} | {ratio:.2f} ({verdict}, target ≤ {TARGET_RATIO:g}) |")


if __name__ == "__main__":
    main()
