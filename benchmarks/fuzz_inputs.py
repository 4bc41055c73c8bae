"""Fuzz the environment and the controllers with bad inputs: each must be refused with one clear error.

The cases (several hundred) cover every option of ``TrackingEnv`` (values of the wrong type, NaN, ±inf, zero,
negative, out of range, wrongly shaped), the references (names, waypoints, final positions, callables returning
junk, references that leave the joint limits), actions (NaN, ±inf, complex, strings, wrong shapes), every numeric
parameter of every disturbance (checked through the env, so what only a reset can check is covered too), every
input of every controller (q, q̇, the reference, the time), a controller built on the other robot's model, and the
env's state after a failure (step before reset, after close, after a step or a reset that raised).

Each case is classed as

- ``ok``: a ``ValueError`` or ``TypeError`` (``ResetNeeded`` for the state cases) whose message is one line naming
  the input (the option, parameter or argument) — and, for actions and controller inputs, the env or controller
  works on as if the bad call had not been made;
- ``traceback``: an exception of another type;
- ``unclear``: the right type, but a message of several lines or one that does not name the input;
- ``silent``: no exception (a silent acceptance);
- ``broken``: refused, but the env or controller no longer behaves as before (state poisoned or clock skewed).

    .venv/bin/python benchmarks/fuzz_inputs.py              # all cases, figures and the failures
    .venv/bin/python benchmarks/fuzz_inputs.py --show 3     # and a few sample messages of each group
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
from armbench.baselines import CONTROLLERS, ControllerDrive, ControllerPolicy, attach_controller, make_controller
from armbench.envs.disturbances import DISTURBANCES
from armbench.envs.dynamics import load_model
from armbench.envs.tracking_env import ResetNeeded, TrackingEnv

import armbench  # noqa: F401  (registers the envs)

N = 6
Q0 = [0.0] * N
#: quick env settings of the construction cases (an error must come before any of it matters)
QUICK = dict(backend="analytic", episode_seconds=0.05, control_dt=0.01)

#: values that are not a finite real number
NOT_A_NUMBER = [math.nan, math.inf, -math.inf, "1", b"1", 1j, None, True, [1.0], {"x": 1}, object()]
#: values that are not a finite real number > 0
NOT_POSITIVE = [0, 0.0, -1, -1e-9, *NOT_A_NUMBER]
#: values that are not six finite reals
NOT_A_VECTOR = [[math.nan] * N, [math.inf] + [0.0] * 5, [0.0] * 5, [0.0] * 7, [[0.0] * N], "000000", [1j] * N,
                ["0"] * N, [True] * N, None if False else 0.5, {"q": 0}, [[0.0], [0.0, 0.0]], [None] * N]


@dataclasses.dataclass
class Case:
    """One bad input: ``run()`` must raise one of ``errors`` with a one-line message containing ``token``;
    ``after()`` (if given) must then return True (the env or controller still works as before)."""

    group: str
    label: str
    run: Callable[[], Any]
    token: str
    errors: tuple[type[BaseException], ...] = (ValueError, TypeError)
    after: Callable[[], bool] | None = None


def _env(**kw: Any) -> TrackingEnv:
    return TrackingEnv(**{**QUICK, **kw})


def _reset_env(**kw: Any) -> None:
    env = _env(**kw)
    try:
        env.reset(seed=0)
    finally:
        env.close()


# ------------------------------------------------------------------------------------------ env options
def env_option_cases() -> list[Case]:
    cases = []

    def add(option: str, value: Any, token: str | None = None, **extra: Any) -> None:
        kw = {**extra, option: value}
        cases.append(Case("env options", f"{option}={value!r} {extra or ''}", lambda kw=kw: _env(**kw),
                          token or option))

    for option in ("physics_dt", "episode_seconds", "divergence_speed_factor", "move_seconds", "control_dt"):
        for v in NOT_POSITIVE:
            if v is not None or option in ("physics_dt", "episode_seconds", "divergence_speed_factor"):
                add(option, v)  # None is the default of move_seconds and control_dt
    for v in (0.0015, 0.0005):
        add("control_dt", v)
    for v in (0.0105, 0.005, 0.011):
        add("episode_seconds", v)
    add("physics_dt", 0.003)  # control_dt 0.01 is no whole multiple of it
    for option, values in {
        "robot": ["ur5", 3, None, ["puma560"], "", "PUMA560"],
        "backend": ["mujoco", 1, None, "", "PyBullet", ["analytic"]],
        "model_source": ["bogus", 1, None, "URDF", ""],
        "integrator": ["euler", 3, None, "RK4"],
        "render_mode": ["rgb", 1, "HUMAN", ""],
        "check_reference_limits": ["yes", 1, None, 0.0],
    }.items():
        for v in values:
            add(option, v)
    for v in ("semi-implicit-euler",):
        add("integrator", v, backend="pybullet")
    for v in ("bogus", 2):
        add("model_source", v, backend="pybullet")
    for option in ("render_width", "render_height"):
        for v in (0, -1, 320.5, "320", True, 10**6, math.nan, None):
            add(option, v)
    for v in ([0.7, 1.2], [], [0, 0], [6], [-1], "012", [True, False], [2, 0], {0, 1}, 3, [math.nan], [0, None],
              np.array([0.0, 1.0]), [[0, 1]]):
        add("active_joints", v)
    for v in ("q", ["q", "jerk"], [], ["q", "q"], [1], None, {"q": 1}, ["Q"]):
        add("observation", v)
    for v in ({"error": "1"}, {"error": math.nan}, {"error": -1}, {"speed": 1.0}, [1, 2], "error", {"error": 1j},
              {"error": True}, {1: 2.0}, {"rate": math.inf}, {"effort": None}):
        add("reward_weights", v)
    for v in NOT_A_VECTOR:
        add("initial_state", v)
    for v in (([0.0] * N, [math.nan] * N), ([0.0] * N, [0.0] * 5), ([10.0] * N, Q0), (Q0, [100.0] * N),
              [3.0] * N, [0.0, -4.0, 0.0, 0.0, 0.0, 0.0]):
        add("initial_state", v)
    for v in (object(), 3, "pd", len):
        add("substep_controller", v)
    cases.append(Case("env options", "unknown keyword foo=1", lambda: _env(foo=1), "foo"))
    return cases


# ------------------------------------------------------------------------------------------ references
def _junk_callable(out: Any) -> Callable[[float], Any]:
    return lambda t: out


def reference_cases() -> list[Case]:
    cases = []
    good = ([0.0] * N, [0.0] * N, [0.0] * N)

    def add(label: str, token: str, **kw: Any) -> None:
        cases.append(Case("references", label, lambda kw=kw: _env(**kw), token))

    for v in ("cosine", 3, b"sine", {"t": 1}, 2.5, "", "Step"):
        add(f"reference={v!r}", "reference", reference=v)
    q = [0.1] * N
    waypoint_sets = {
        "one waypoint": [(0.0, q)],
        "short positions": [(0.0, [0.0] * 5), (1.0, [0.0] * 5)],
        "decreasing times": [(1.0, q), (0.0, q)],
        "repeated times": [(0.0, q), (0.0, q)],
        "NaN time": [(math.nan, q), (1.0, q)],
        "inf time": [(0.0, q), (math.inf, q)],
        "NaN position": [(0.0, [math.nan] * N), (1.0, q)],
        "strings": ["ab", "cd"],
        "numbers": [1, 2],
        "triples": [(0.0, q, 1), (1.0, q, 1)],
        "string time": [("0", q), (1.0, q)],
        "complex position": [(0.0, [1j] * N), (1.0, q)],
        "beyond the limits": [(0.0, Q0), (0.04, [3.0] * N)],
    }
    for label, spec in waypoint_sets.items():
        add(f"waypoints: {label}", "waypoint" if label != "beyond the limits" else "joint", reference=spec)
    junk = {
        "None": None, "a number": 1.0, "two vectors": good[:2], "short q": ([0.0] * 5, *good[1:]),
        "NaN q": ([math.nan] * N, *good[1:]), "inf qd": (good[0], [math.inf] * N, good[2]),
        "strings": (["a"] * N, *good[1:]), "complex": ([1j] * N, *good[1:]), "a dict": {"q": 0},
        "out of limits": ([3.0] * N, *good[1:]), "too fast": (good[0], [50.0] * N, good[2]),
    }
    for label, out in junk.items():
        token = "joint" if label in ("out of limits", "too fast") else "reference"
        add(f"callable returning {label}", token, reference=_junk_callable(out))
    for v in NOT_A_VECTOR:
        add(f"q_final={v!r}", "q_final", reference="step", q_final=v)
    add("q_final with the sine", "q_final", reference="sine", q_final=Q0, robot="prob")
    add("q_final beyond the limits", "joint", reference="step", q_final=[0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    add("ramp too fast", "speed", reference="ramp", q_final=[0.5] * N, move_seconds=0.01)
    add("quintic too fast", "speed", reference="quintic", q_final=[0.5] * N, move_seconds=0.02)
    add("PUMA sine", "joint 3", reference="sine", episode_seconds=2.0)
    add("step with no q_final on the P-Rob", "q_final", reference="step", robot="prob")
    return cases


# ------------------------------------------------------------------------------------------ actions
def action_cases() -> list[Case]:
    env = _env(episode_seconds=5.0)
    env.reset(seed=0)
    cases = []

    def still_steps() -> bool:
        t = env.time
        _, _, _, _, info = env.step(np.zeros(N, dtype=np.float32))
        return math.isclose(info["time"], t + env.control_dt)

    bad = [[math.nan] * N, [math.inf] * N, [-math.inf] + [0.0] * 5, [1j] * N, np.full(N, 1 + 0j), ["0.1"] * N,
           [0.0] * 5, [0.0] * 7, [[0.0] * N], np.zeros((2, 3)), None, "abc", object(), [True] * N, {0: 1},
           [[0.0, 0.0], [0.0]], [None] * N, np.array(["a"] * N), 0.5, [b"1"] * N, np.zeros(N, dtype=bool)]
    for a in bad:
        cases.append(Case("actions", f"action={a!r}", lambda a=a: env.step(a), "action", after=still_steps))
    return cases


# ------------------------------------------------------------------------------------------ disturbances
def _bad_values_of(check: Any) -> list[Any]:
    """Values a parameter with this Check must refuse."""
    out: list[Any] = [math.nan, math.inf, -math.inf, "1", 1j, True, [[1.0]], [], {"x": 1}, object(),
                      {"uniform": [2.0, 1.0]}, {"uniform": [math.nan, 1.0]}, {"uniform": ["a", "b"]},
                      {"uniform": [True, 2]}, {"uniform": 1}, {"low": 0, "high": 1}]
    if not check.optional:
        out.append(None)
    if check.minimum is not None:
        out += [check.minimum - 1.0, {"uniform": [check.minimum - 1.0, check.minimum + 1.0]}]
        if check.strict:
            out.append(check.minimum)
    if check.maximum is not None:
        out.append(check.maximum + 1)
    if check.integer:
        out += [1.5, {"uniform": [0.5, 2]}]
    if check.shape == "scalar":
        out.append([1.0, 2.0])
    elif check.shape == "3":
        out += [[1.0, 2.0], 1.0]
    else:
        out.append([1.0] * 5)  # one value per joint: the robot has 6 (the env's dry run finds it)
    return out


def disturbance_cases() -> list[Case]:
    cases = []

    def add(label: str, spec: Any, token: str, **kw: Any) -> None:
        cases.append(Case("disturbances", label, lambda: _env(disturbance=spec, **kw), token))

    for name, cls in DISTURBANCES.items():
        for f in dataclasses.fields(cls):
            check = f.metadata.get("check")
            if check is None:
                continue
            for v in _bad_values_of(check):
                add(f"{name}: {f.name}={v!r}", {"name": name, f.name: v}, f.name)
        if any(f.name == "joints" for f in dataclasses.fields(cls)):
            for v in ([6], [-1], [0, 0], [1.5], "0", {"uniform": [0, 3]}, [], [True], 10**30):
                add(f"{name}: joints={v!r}", {"name": name, "joints": v}, "joints")
    for spec, token in [("earthquake", "earthquake"), ({"value": 1}, "name"), (42, "spec"), ({"name": 3}, "3"),
                        ({"name": "constant", "valu": 1}, "valu"), ({"name": "constant", 3: 4}, "3"),
                        ({"name": "band-limited-noise", "std": 1, "power": 1}, "power"),
                        ({"name": "band-limited-noise", "std": 1, "amplitude": 5}, "amplitude"),
                        ({"name": "saturation", "fraction": 0.5, "limit": 10}, "limit"),
                        ({"name": "parameter-uncertainty", "tolerance_fraction": 1e10}, "tolerance_fraction"),
                        ({"name": "parameter-uncertainty", "inertia_scale": 1.1}, "inertia_scale"),
                        ({"name": "parameter-uncertainty", "mass_scale": [1.0] * 3}, "mass_scale"),
                        ([None], "spec"), ({"name": ["constant"]}, "constant"), (b"constant", "spec")]:
        backend = "pybullet" if isinstance(spec, dict) and "inertia_scale" in spec else "analytic"
        add(f"spec {spec!r}", spec, token, backend=backend)
    return cases


# ------------------------------------------------------------------------------------------ controllers
def _ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.full(N, 0.1 * math.sin(t)), np.full(N, 0.1 * math.cos(t)), np.full(N, -0.1 * math.sin(t))


def _state(k: int) -> tuple[float, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(k)
    return k * 1e-3, rng.uniform(-0.3, 0.3, N), rng.uniform(-0.5, 0.5, N)


def _signals(ctrl: Any) -> list[np.ndarray]:
    out = [np.asarray(getattr(ctrl, s)) for s in type(ctrl).signals]
    for attr in ("integral", "theta", "qdd_hat"):
        if hasattr(ctrl, attr):
            out.append(np.asarray(getattr(ctrl, attr)))
    return out


def controller_cases() -> list[Case]:
    model = load_model("puma560")
    cases = []
    bad_arrays = {"NaN entry": np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0]), "inf entry": np.full(N, math.inf),
                  "-inf entry": np.array([-math.inf] + [0.0] * 5), "shape (5,)": np.zeros(5),
                  "shape (1,)": np.zeros(1), "shape (6, 1)": np.zeros((N, 1)), "a list": [0.0] * N,
                  "complex": np.zeros(N, dtype=complex), "strings": np.array(["0"] * N), "None": None}
    t, q, qd = _state(3)
    for name in CONTROLLERS:
        def pair(name=name):
            a, b = make_controller(name, model), make_controller(name, model)
            for k in range(3):  # the same history on both
                t, q, qd = _state(k)
                a.compute(t, q, qd, _ref(t))
                b.compute(t, q, qd, _ref(t))
            return a, b

        def case(label: str, token: str, bad_call: Callable[[Any], Any], name=name) -> None:
            holder: dict[str, Any] = {}

            def run():
                holder["a"], holder["b"] = pair(name)
                return bad_call(holder["a"])

            def after() -> bool:  # the controller that saw the bad call continues exactly as its twin
                a, b = holder["a"], holder["b"]
                t, q, qd = _state(3)
                same = np.array_equal(a.compute(t, q, qd, _ref(t)), b.compute(t, q, qd, _ref(t)))
                return same and all(np.array_equal(x, y) for x, y in zip(_signals(a), _signals(b), strict=True))

            cases.append(Case("controllers", f"{name}: {label}", run, token, after=after))

        for label, x in bad_arrays.items():
            case(f"q {label}", "q is", lambda c, x=x: c.compute(t, x, qd, _ref(t)))
            case(f"qd {label}", "qd is", lambda c, x=x: c.compute(t, q, x, _ref(t)))
            for i, which in enumerate(("q_d", "qd_d", "qdd_d")):
                def bad_ref(c, x=x, i=i):
                    ref = list(_ref(t))
                    ref[i] = x
                    return c.compute(t, q, qd, tuple(ref))

                case(f"{which} {label}", f"{which} is", bad_ref)
        for label, tt in {"t NaN": math.nan, "t inf": math.inf, "t string": "0.003", "t None": None, "t complex": 1j,
                          "t earlier": 0.0}.items():
            case(label, "t", lambda c, tt=tt: c.compute(tt, q, qd, _ref(t)))
        for label, ref in {"ref None": None, "ref of two": _ref(t)[:2], "ref of four": (*_ref(t), q)}.items():
            case(label, "ref", lambda c, ref=ref: c.compute(t, q, qd, ref))
    return cases


def robot_mismatch_cases() -> list[Case]:
    cases = []
    for name in CONTROLLERS:
        for ctrl_robot, env_robot in (("puma560", "prob"), ("prob", "puma560")):
            def ctrl(name=name, ctrl_robot=ctrl_robot):
                return make_controller(name, load_model(ctrl_robot))

            def env(env_robot=env_robot):
                return _env(robot=env_robot)

            label = f"{name} on {ctrl_robot}'s model into a {env_robot} env"
            cases += [
                Case("robot mismatch", f"ControllerPolicy: {label}", lambda c=ctrl, e=env: ControllerPolicy(c(), e()),
                     ctrl_robot),
                Case("robot mismatch", f"attach_controller: {label}",
                     lambda c=ctrl, e=env: attach_controller(c(), e()), ctrl_robot),
                Case("robot mismatch", f"set_substep_controller(ControllerDrive): {label}",
                     lambda c=ctrl, e=env, env_robot=env_robot: e().set_substep_controller(
                         ControllerDrive(c(), load_model(env_robot).limits.torque)), ctrl_robot),
                Case("robot mismatch", f"TrackingEnv(substep_controller=...): {label}",
                     lambda c=ctrl, env_robot=env_robot: _env(
                         robot=env_robot, substep_controller=ControllerDrive(c(), load_model(env_robot).limits.torque)),
                     ctrl_robot),
            ]
    return cases


# ------------------------------------------------------------------------------------------ env state
class _Raises:
    """A sub-step controller that raises at its ``at``-th call."""

    def __init__(self, at: int):
        self.at, self.calls = at, 0

    def reset(self) -> None:
        self.calls = 0

    def torque(self, t, q, qd, ref):
        self.calls += 1
        if self.calls == self.at:
            raise ValueError("a sub-step controller's own error")
        return np.zeros(N)


def _after_substep_error() -> None:
    env = _env(substep_controller=_Raises(13))  # raises in the second control step, after 2 physics steps
    env.reset(seed=0)
    env.step(np.zeros(N))
    try:
        env.step(np.zeros(N))
    except ValueError:
        pass
    env.step(np.zeros(N))


def _after_bad_reset() -> None:
    draws = iter([(Q0, Q0), "junk"])
    env = _env(initial_state=lambda rng: next(draws))
    env.reset(seed=0)
    try:
        env.reset(seed=1)
    except ValueError:
        pass
    env.step(np.zeros(N))


def _after_close() -> None:
    env = _env()
    env.reset(seed=0)
    env.close()
    env.step(np.zeros(N))


def _reset_recovers() -> bool:
    env = _env(substep_controller=_Raises(13))
    env.reset(seed=0)
    env.step(np.zeros(N))
    try:
        env.step(np.zeros(N))
    except ValueError:
        pass
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(N))
    return math.isclose(info["time"], env.control_dt) and math.isclose(env._plant.time, env.control_dt)


def state_cases() -> list[Case]:
    state = (ResetNeeded,)
    return [
        Case("env state", "step() before reset()", lambda: _env().step(np.zeros(N)), "reset", state),
        Case("env state", "step() after close()", _after_close, "close", state),
        Case("env state", "step() after a sub-step controller raised", _after_substep_error, "reset", state,
             after=_reset_recovers),
        Case("env state", "step() after a reset() raised", _after_bad_reset, "reset", state),
        Case("env state", "initial_state(rng) returning junk", lambda: _reset_env(initial_state=lambda rng: "junk"),
             "initial_state"),
        Case("env state", "initial_state(rng) returning NaN",
             lambda: _reset_env(initial_state=lambda rng: ([math.nan] * N, Q0)), "initial_state"),
        Case("env state", "initial_state(rng) beyond the limits",
             lambda: _reset_env(initial_state=lambda rng: ([5.0] * N, Q0)), "initial_state"),
        Case("env state", "reset(options=...)", lambda: _env().reset(options={"q": 1}), "options"),
        Case("env state", "sub-step torque of shape (5,)",
             lambda: _step_with(ControllerDrive(make_controller("pd", load_model("puma560")), np.ones(5))),
             "ControllerDrive"),
    ]


def method_cases() -> list[Case]:
    """Bad arguments of the env's and the drive's other entry points."""
    env = _env()
    env.reset(seed=0)
    ctrl = make_controller("pd", load_model("puma560"))
    limits = load_model("puma560").limits.torque
    cases = [Case("env methods", f"reset(seed={v!r})", lambda v=v: _env().reset(seed=v), "seed")
             for v in ("a", -1, 1.5, True, [1], math.nan)]
    cases += [Case("env methods", f"reference({v!r})", lambda v=v: env.reference(v), "t")
              for v in (math.nan, math.inf, "0.1", None, 1j, [0.1])]
    cases += [Case("env methods", "remove_physics_observer(never added)",
                   lambda: env.remove_physics_observer(object()), "remove_physics_observer"),
              Case("env methods", "add_physics_observer(3)", lambda: env.add_physics_observer(3), "observer"),
              Case("env methods", "controller_model('exact')", lambda: env.controller_model("exact"),
                   "controller model")]
    for label, kw in {"torque_limit NaN": dict(torque_limit=[math.nan] * N),
                      "torque_limit 0": dict(torque_limit=[0.0] * N),
                      "torque_limit strings": dict(torque_limit=["1"] * N),
                      "torque_limit of 5": dict(torque_limit=[1.0] * 5),
                      "locked index 6": dict(locked=[6]), "locked 1.5": dict(locked=[1.5]),
                      "locked string": dict(locked="012"), "clip 'yes'": dict(clip="yes")}.items():
        token = label.split()[0]
        cases.append(Case("env methods", f"ControllerDrive({label})",
                          lambda kw=kw: ControllerDrive(ctrl, **{"torque_limit": limits, **kw}), token))
    return cases


def _step_with(substep: Any) -> None:
    env = _env(substep_controller=substep)
    env.reset(seed=0)
    env.step(np.zeros(N))


# ------------------------------------------------------------------------------------------ running
def run_case(case: Case) -> tuple[str, str]:
    """(class, message) of one case (see the module docstring)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case.run()
    except case.errors as exc:
        message = str(exc)
        if "\n" in message or case.token.lower() not in message.lower():
            return "unclear", f"{type(exc).__name__}: {message}"
        if case.after is not None:
            try:
                if not case.after():
                    return "broken", f"{type(exc).__name__}: {message} (but the state changed)"
            except Exception as later:  # noqa: BLE001 - any failure of the follow-up call is the finding
                return "broken", f"{type(exc).__name__}: {message}; then {type(later).__name__}: {later}"
        return "ok", f"{type(exc).__name__}: {message}"
    except Exception as exc:  # noqa: BLE001 - an exception of another type is what this script counts
        return "traceback", f"{type(exc).__name__}: {exc}"
    return "silent", "(no exception)"


def build_cases() -> list[Case]:
    """Every case, in groups."""
    return [*env_option_cases(), *reference_cases(), *action_cases(), *disturbance_cases(), *controller_cases(),
            *robot_mismatch_cases(), *state_cases(), *method_cases()]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--show", type=int, default=0, help="print this many sample messages of each group")
    args = parser.parse_args()
    t0 = time.perf_counter()
    cases = build_cases()
    results = [(case, *run_case(case)) for case in cases]
    counts = Counter(r[1] for r in results)
    groups = Counter(r[0].group for r in results)
    print(f"armbench input fuzz: {len(results)} bad inputs in {time.perf_counter() - t0:.1f} s "
          f"({', '.join(f'{g} {n}' for g, n in groups.items())})")
    print(f"  ok (one clear line, state intact):       {counts['ok']}")
    print(f"  tracebacks (other exception types):      {counts['traceback']}")
    print(f"  silent acceptances:                      {counts['silent']}")
    print(f"  unclear (several lines / input unnamed): {counts['unclear']}")
    print(f"  broken state after the refusal:          {counts['broken']}")
    bad = [r for r in results if r[1] != "ok"]
    for case, cls, message in bad[:40]:
        print(f"\n[{cls}] {case.group}: {case.label}\n    {message[:400]}")
    if args.show:
        for group in groups:
            print(f"\n{group}:")
            for case, _, message in [r for r in results if r[0].group == group][:args.show]:
                print(f"  {case.label}\n    {message[:300]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
