"""Random-action soak of the tracking environments, and the per-step cost of ``TrackingEnv.step``.

Soak: 100,000 steps on each robot and backend; prints the steps/s of each, the number of episodes (divergence ends
an episode early) and the number of non-finite values seen in observations, rewards and infos (must be 0). A
disturbed variant runs too.

Floor: on the PyBullet backend (1 ms physics step, control at every physics step), the µs per step of a bare
PyBullet loop (``setJointMotorControlArray`` TORQUE_CONTROL + ``stepSimulation`` + ``getJointStates``), of the
PyBullet floor (the bare loop plus the queries the plant cannot do without: with rotor inertia, as on the PUMA 560,
``calculateInverseDynamics`` and ``calculateMassMatrix`` at the state read; none on the P-Rob, whose URDF plant has
no rotor inertia), of the backend's step (rotor correction included), and of ``TrackingEnv.step`` with no
disturbance, with a ctc-pd sub-step controller (the registry's default gains, on ``controller_model()``) and under
the ``realistic`` scenario; each also with ``rotor_model="generated"``. The loops alternate within each round and
are timed in process CPU time (the machine may be shared): the ratios to the bare step and to the floor are taken
per round, and the medians are printed, against :data:`TARGETS`. What an env step costs beyond the floor is the
Python and compiled work of the env and backend, and the slower ``stepSimulation`` it causes (its caches are colder
when other work runs between steps).
Drift: max |Δq| between the default plant and ``rotor_model="generated"`` over a 5 s episode.
Vector: the native batched vector env's arm-steps/s at 1024 arms against the single envs, its fidelity to the
PyBullet plant and its soak (``benchmarks/bench_vector_env.py``, which also runs on its own).

Run: ``python benchmarks/bench_env.py [--steps 100000] [--only soak|floor|drift|vector]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import armbench  # noqa: F401

DISTURBED = ["constant", {"name": "band-limited-noise", "level": 0.05}, {"name": "sensor-noise", "q_std": 1e-4},
             {"name": "friction", "viscous": 0.5, "coulomb": 0.5}, {"name": "delay", "steps": 2}, "saturation"]


def soak(env_id: str, backend: str, steps: int, disturbance) -> dict:
    env = gym.make(env_id, backend=backend, disturbance=disturbance)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    non_finite, episodes, diverged = 0, 1, 0
    start = time.perf_counter()
    for _ in tqdm(range(steps), desc=f"{env_id} {backend}", leave=False, mininterval=1.0):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        non_finite += int(not np.all(np.isfinite(obs))) + int(not np.isfinite(reward))
        non_finite += sum(int(not np.all(np.isfinite(info[k]))) for k in ("tracking_error", "applied_torque"))
        if terminated or truncated:
            diverged += int(info["diverged"])
            episodes += 1
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return dict(rate=rate, non_finite=non_finite, episodes=episodes, diverged=diverged)


def soak_report(steps: int) -> None:
    print(f"{'env':22} {'backend':9} {'disturbed':9} {'steps/s':>9} {'episodes':>9} {'diverged':>9} {'non-finite':>10}")
    for env_id in ("armbench/Puma560-v0", "armbench/PRob-v0"):
        for backend in ("pybullet", "analytic"):
            for label, dist in (("no", None), ("yes", DISTURBED)):
                r = soak(env_id, backend, steps, dist)
                print(f"{env_id:22} {backend:9} {label:9} {r['rate']:9.0f} {r['episodes']:9d} {r['diverged']:9d} "
                      f"{r['non_finite']:10d}", flush=True)


#: the targets of TrackingEnv.step, as a multiple of the bare PyBullet step
TARGETS = {"env": 2.0, "env ctc-pd": 3.0, "env realistic": 4.0}


def _tracking_env(robot: str, case: str, rotor_model: str = "pybullet"):
    from armbench.baselines import attach_controller
    from armbench.baselines.registry import default_gains, make_controller
    from armbench.envs.scenarios import scenario_disturbances
    from armbench.envs.tracking_env import TrackingEnv

    disturbance = scenario_disturbances(robot, "realistic") if case == "realistic" else None
    env = TrackingEnv(robot, disturbance=disturbance, rotor_model=rotor_model)
    if case == "ctc-pd":
        attach_controller(make_controller("ctc-pd", env.controller_model(), **default_gains(robot, "ctc-pd")), env)
    return env


def floor_loops(robot: str, steps: int) -> dict:
    """name -> a function timing ``steps`` steps, s (setup outside the timing)."""
    import pybullet as p
    from armbench.core.robots import robot_spec
    from armbench.envs.backends import make_backend

    bare_b = make_backend("pybullet", robot=robot, dt=1e-3)
    cid, body, joints = bare_b.client, bare_b.body, list(bare_b._joints)
    q0 = np.array(robot_spec(robot).q_home, dtype=np.float64)
    backends = {m: make_backend("pybullet", robot=robot, dt=1e-3, rotor_model=m) for m in ("pybullet", "generated")}
    envs = {}
    for case in ("nominal", "ctc-pd", "realistic"):
        for model in ("pybullet", "generated"):
            envs[case, model] = _tracking_env(robot, case, model)
    zero = [0.0] * 6

    def bare() -> float:
        bare_b.reset(q0)
        start = time.process_time()
        for _ in range(steps):
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=zero, physicsClientId=cid)
            p.stepSimulation(cid)
            p.getJointStates(body, joints, cid)
        return time.process_time() - start

    queries = backends["pybullet"].correction_source == "pybullet"  # the plant's rotor correction needs them

    def floor() -> float:
        bare_b.reset(q0)
        q, qd = tuple(q0.tolist()), zero
        start = time.process_time()
        for _ in range(steps):
            if queries:
                p.calculateInverseDynamics(body, q, qd, zero, 0, cid)
                p.calculateMassMatrix(body, q, 0, cid)
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=zero, physicsClientId=cid)
            p.stepSimulation(cid)
            q, qd, _, _ = zip(*p.getJointStates(body, joints, cid), strict=True)
        return time.process_time() - start

    def backend_loop(b):
        def run() -> float:
            b.reset(q0)
            tau = np.zeros(6)
            start = time.process_time()
            for _ in range(steps):
                b.step_state(tau)
            return time.process_time() - start
        return run

    def env_loop(env):
        action = np.zeros(env.action_space.shape, dtype=np.float32)

        def run() -> float:
            env.reset(seed=0)
            start = time.process_time()
            for _ in range(steps):
                env.step(action)
            return time.process_time() - start
        return run

    loops = {"bare": bare, "floor": floor, "backend": backend_loop(backends["pybullet"]),
             "backend generated": backend_loop(backends["generated"])}
    for (case, model), env in envs.items():
        label = "env" + ("" if case == "nominal" else f" {case}") + (" generated" if model == "generated" else "")
        loops[label] = env_loop(env)
    return loops


def floor_report(steps: int, rounds: int) -> None:
    for robot in ("puma560", "prob"):
        loops = floor_loops(robot, steps)
        for run in loops.values():  # warm-up: compiled kernels, caches
            run()
        times: dict[str, list[float]] = {name: [] for name in loops}
        for _ in range(rounds):
            for name, run in loops.items():
                times[name].append(run() / steps * 1e6)
        bare, floor = np.array(times["bare"]), np.array(times["floor"])
        print(f"\n{robot}: {steps} steps x {rounds} rounds, 1 ms physics step (median of the rounds)")
        print(f"{'loop':26} {'us/step':>8} {'x bare':>7} {'x floor':>7} {'target':>7}")
        for name, values in times.items():
            ratio = float(np.median(np.array(values) / bare))
            over_floor = float(np.median(np.array(values) / floor))
            target = TARGETS.get(name.removesuffix(" generated"))
            mark = "" if target is None else f"{'<=' if ratio <= target else '> '}{target:.1f}"
            print(f"{name:26} {np.median(values):8.1f} {ratio:7.2f} {over_floor:7.2f} {mark:>7}", flush=True)


def drift_report(seconds: float = 5.0) -> None:
    """max |Δq| (rad) between the default plant and ``rotor_model="generated"`` over one episode."""
    print(f"\ndrift of rotor_model='generated' from the default over {seconds:g} s (max |dq|, rad)")
    for robot in ("puma560", "prob"):
        for case in ("nominal", "ctc-pd"):
            runs = []
            for model in ("pybullet", "generated"):
                env = _tracking_env(robot, case, model)
                rng = np.random.default_rng(0)
                env.reset(seed=0)
                qs = []
                for _ in range(int(round(seconds / env.control_dt))):
                    scale = 0.05 if case == "ctc-pd" else 0.2
                    env.step((rng.uniform(-1, 1, env.action_space.shape) * scale).astype(np.float32))
                    qs.append(env.measured_state[0])  # no sensor noise here: the true q
                runs.append(np.array(qs))
                env.close()
            what = "ctc-pd + random 5% actions" if case == "ctc-pd" else "random 20% actions"
            print(f"{robot:8} {what:28} {np.max(np.abs(runs[0] - runs[1])):.3e}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=100_000, help="soak steps per robot and backend")
    parser.add_argument("--floor-steps", type=int, default=3000, help="steps per timed loop (at most 5000)")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds of the floor loops")
    parser.add_argument("--only", choices=("soak", "floor", "drift", "vector"), default=None)
    args = parser.parse_args()
    if args.only in (None, "soak"):
        soak_report(args.steps)
    if args.only in (None, "floor"):
        floor_report(min(args.floor_steps, 5000), args.rounds)
    if args.only in (None, "drift"):
        drift_report()
    if args.only in (None, "vector"):
        from bench_vector_env import report  # the script's folder is on sys.path

        report()


if __name__ == "__main__":
    main()
