"""Speed and soundness of the batched vector env (prints; no assertions).

For each robot, measured in the same run (medians of ``--repeats``, the cases timed in turn within every repeat so
that a change of machine load affects all of them), in arm-steps/s (arms × control steps per second; 1 ms physics
and control step, one process, the compiled kernels single-threaded):

- :class:`~armbench.envs.vector_env.TrackingVectorEnv` at ``--arms`` arms (default 1024): RK4 (target ≥ 200,000),
  semi-implicit Euler (≥ 400,000), RK4 with the batched ctc-pd sub-step controller (≥ 100,000), random actions;
- baselines: the single :class:`~armbench.envs.tracking_env.TrackingEnv` on PyBullet (its default) and on the
  analytic URDF backend (RK4), one arm;
- a soak: ``--soak`` random arm-steps (default 10⁶) with actions uniform in [-1, 1], counting non-finite
  observations, rewards and tracking errors (must be 0);
- fidelity: ctc-pd (registry gains, the plant's model) on the batched env and on the PyBullet single env
  (``gym.make(env_id)``), same seed: RMS over the episode of the q difference (rad), and the relative difference of
  the RMS tracking error.

Run: ``python benchmarks/bench_vector_env.py [--arms 1024] [--steps 200] [--repeats 5] [--soak 1000000]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from armbench.baselines import attach_controller, make_controller
from armbench.baselines.batched import batched_drive
from armbench.envs.tracking_env import TrackingEnv
from armbench.envs.vector_env import TrackingVectorEnv

ROBOTS = {"puma560": "armbench/Puma560-v0", "prob": "armbench/PRob-v0"}
TARGETS = {"rk4": 200_000, "semi-implicit-euler": 400_000, "ctc-pd": 100_000}


def _vector(robot: str, arms: int, case: str) -> TrackingVectorEnv:
    venv = TrackingVectorEnv(arms, robot, integrator="rk4" if case == "ctc-pd" else case)
    if case == "ctc-pd":
        venv.set_substep_controller(batched_drive(make_controller("ctc-pd", venv.plant_model), venv))
    venv.reset(seed=0)
    return venv


def _rate(env, actions: np.ndarray, arms: int) -> tuple[float, float]:
    """Arm-steps per wall-clock second and per CPU second of this process over ``len(actions)`` steps (the single
    env reset when an episode ends)."""
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        out = env.step(a)
        if arms == 1 and (out[2] or out[3]):
            env.reset()
    return len(actions) * arms / (time.perf_counter() - t0), len(actions) * arms / (time.process_time() - c0)


def speed(robot: str, arms: int, steps: int, repeats: int) -> dict[str, tuple[float, float]]:
    rng = np.random.default_rng(0)
    cases = {case: (_vector(robot, arms, case), arms) for case in TARGETS}
    single_pb = gym.make(ROBOTS[robot]).unwrapped
    single_an = TrackingEnv(robot, backend="analytic", model_source="urdf")
    for env in (single_pb, single_an):
        env.reset(seed=0)
    cases["single pybullet"] = (single_pb, 1)
    cases["single analytic"] = (single_an, 1)
    samples: dict[str, list[tuple[float, float]]] = {k: [] for k in cases}
    for _ in range(repeats + 1):  # the first round warms up (compilation, caches)
        for name, (env, n) in cases.items():
            shape = (steps, n, 6) if n > 1 else (steps, 6)
            actions = (0.2 * rng.uniform(-1, 1, shape)).astype(np.float32)
            samples[name].append(_rate(env, actions, n))
    return {k: tuple(float(x) for x in np.median(np.array(v[1:]), axis=0)) for k, v in samples.items()}


def soak(robot: str, arm_steps: int, arms: int) -> int:
    venv = TrackingVectorEnv(arms, robot)
    venv.reset(seed=1)
    rng = np.random.default_rng(1)
    bad = 0
    for _ in range(max(1, arm_steps // arms)):
        obs, reward, _, _, info = venv.step(rng.uniform(-1, 1, (arms, 6)).astype(np.float32))
        bad += int(np.count_nonzero(~np.isfinite(obs)) + np.count_nonzero(~np.isfinite(reward))
                   + np.count_nonzero(~np.isfinite(info["tracking_error"])))
    return bad


def fidelity(robot: str, integrator: str, seed: int = 0) -> tuple[float, float, float]:
    """(RMS of q_batched − q_pybullet over the episode, rad; RMS tracking error batched and PyBullet, rad)."""
    venv = TrackingVectorEnv(1, robot, integrator=integrator)
    venv.set_substep_controller(batched_drive(make_controller("ctc-pd", venv.plant_model), venv))
    env = gym.make(ROBOTS[robot])
    attach_controller(make_controller("ctc-pd", env.unwrapped.controller_model()), env)
    venv.reset(seed=seed)
    env.reset(seed=seed)
    qb, qp, eb, ep = [], [], [], []
    for _ in range(venv.episode_steps):
        _, _, _, _, info_b = venv.step(np.zeros((1, 6), np.float32))
        _, _, _, _, info_p = env.step(np.zeros(6, np.float32))
        qb.append(venv.state[0][0])
        qp.append(env.unwrapped.measured_state[0])
        eb.append(info_b["tracking_error"][0])
        ep.append(info_p["tracking_error"])
    env.close()
    rms_dq = float(np.sqrt(np.mean((np.array(qb) - np.array(qp)) ** 2)))
    rms_b, rms_p = (float(np.sqrt(np.mean(np.array(e) ** 2))) for e in (eb, ep))
    return rms_dq, rms_b, rms_p


def report(arms: int = 1024, steps: int = 200, repeats: int = 5, soak_steps: int = 1_000_000,
           robots: tuple[str, ...] = tuple(ROBOTS)) -> None:
    """Print the speed table, the fidelity and the soak of each robot (module docstring)."""
    for robot in robots:
        rates = speed(robot, arms, steps, repeats)
        single = rates["single pybullet"][0]
        print(f"{robot}: arm-steps/s at {arms} arms (median of {repeats}): per wall-clock second, per CPU second of "
              "this process, and the wall-clock ratio to the single PyBullet env")
        for name, (wall, cpu) in rates.items():
            target = TARGETS.get(name)
            mark = "" if target is None else f"  (target {target:,}: {'met' if wall >= target else 'missed'} wall, " \
                f"{'met' if cpu >= target else 'missed'} CPU)"
            print(f"  {name:20s} {wall:12,.0f} {cpu:12,.0f} {wall / single:8.1f}x{mark}")
        for integrator in ("rk4", "semi-implicit-euler"):
            rms_dq, rms_b, rms_p = fidelity(robot, integrator)
            print(f"  fidelity ctc-pd, batched {integrator} vs PyBullet: rms(q diff) {rms_dq:.3e} rad; RMS tracking "
                  f"error {rms_b:.4e} vs {rms_p:.4e} rad ({100 * abs(rms_b - rms_p) / rms_p:.3f} % apart)")
        if soak_steps:
            t0 = time.perf_counter()
            bad = soak(robot, soak_steps, min(arms, soak_steps))
            print(f"  soak: {soak_steps:,} random arm-steps, {bad} non-finite values "
                  f"({time.perf_counter() - t0:.1f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--arms", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=200, help="control steps per timed run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--soak", type=int, default=1_000_000, help="random arm-steps of the soak (0: none)")
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    args = parser.parse_args()
    report(args.arms, args.steps, args.repeats, args.soak, tuple(args.robots))


if __name__ == "__main__":
    main()
