"""Bad input is refused with one clear line, and nothing is left broken after a refusal (property-based).

Covered: every ``TrackingEnv`` option and the reference (finite, right type and shape, in range, within the joint
limits over the episode), actions, disturbance specs, the controllers' state and reference inputs, a controller
built on the other robot's model, and the env's state after a failure. The sample counts keep the file well under a
minute; ``benchmarks/fuzz_inputs.py`` runs a larger fixed set.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from armbench.baselines import CONTROLLERS, ControllerDrive, ControllerPolicy, attach_controller, make_controller
from armbench.core.robots import ROBOTS
from armbench.core.scenarios import SCENARIOS
from armbench.envs.disturbances import DISTURBANCES, make_disturbance
from armbench.envs.dynamics import load_model
from armbench.envs.scenarios import scenario_env_kwargs
from armbench.envs.tracking_env import ResetNeeded, TrackingEnv
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

N = 6
QUICK = dict(backend="analytic", episode_seconds=0.05, control_dt=0.01)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PUMA = load_model("puma560")


def _env(**kw) -> TrackingEnv:
    return TrackingEnv(**{**QUICK, **kw})


def _refused(call, *names: str, errors=(ValueError, TypeError)) -> str:
    """The message of the error ``call()`` must raise: one line containing every one of ``names``."""
    with pytest.raises(errors) as info:
        call()
    message = str(info.value)
    assert "\n" not in message, message
    for name in names:
        assert name in message, (name, message)
    return message


# ------------------------------------------------------------------------------------------ strategies
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
not_a_number = st.one_of(non_finite, st.text(max_size=3), st.complex_numbers(allow_nan=False).filter(
    lambda z: z.imag != 0), st.booleans(), st.lists(st.floats(), max_size=2), st.just(b"1"), st.just({"x": 1}))
not_positive = st.one_of(not_a_number, st.floats(max_value=0.0, allow_nan=False), st.integers(max_value=0))


# ------------------------------------------------------------------------------------------ env options
@FAST
@given(option=st.sampled_from(["physics_dt", "episode_seconds", "divergence_speed_factor", "move_seconds",
                               "control_dt"]), value=not_positive)
def test_every_time_and_factor_option_must_be_a_finite_positive_number(option, value):
    _refused(lambda: _env(**{option: value}), f"TrackingEnv: {option} must be")


@FAST
@given(physics_dt=st.sampled_from([5e-4, 1e-3, 2e-3]), decimation=st.integers(1, 10), steps=st.integers(1, 20))
def test_whole_multiples_are_accepted_and_the_rest_refused(physics_dt, decimation, steps):
    env = TrackingEnv(backend="analytic", physics_dt=physics_dt, control_dt=decimation * physics_dt,
                      episode_seconds=steps * decimation * physics_dt)
    assert (env.decimation, env.episode_steps) == (decimation, steps)
    _refused(lambda: TrackingEnv(backend="analytic", physics_dt=physics_dt, control_dt=(decimation + 0.5) *
                                 physics_dt), "control_dt", "whole multiple")
    _refused(lambda: TrackingEnv(backend="analytic", physics_dt=physics_dt, control_dt=decimation * physics_dt,
                                 episode_seconds=(steps + 0.5) * decimation * physics_dt), "episode_seconds")


@FAST
@given(option=st.sampled_from(["robot", "backend", "model_source", "integrator", "render_mode"]),
       value=st.one_of(st.text(max_size=8), st.integers(), st.lists(st.just("analytic"), min_size=1, max_size=1)))
def test_choice_options_list_what_is_accepted(option, value):
    accepted = {"robot": list(ROBOTS), "backend": ["pybullet", "analytic"], "model_source": ["seed", "urdf"],
                "integrator": ["rk4", "semi-implicit-euler"], "render_mode": ["rgb_array", "human"]}[option]
    if value in accepted:
        return
    _refused(lambda: _env(**{option: value}), f"TrackingEnv: unknown {option}", "accepted")


def test_model_source_is_checked_on_pybullet_too():
    _refused(lambda: TrackingEnv(model_source="bogus"), "TrackingEnv: unknown model_source 'bogus'")


@FAST
@given(joints=st.one_of(
    st.lists(st.floats(allow_nan=True).filter(lambda x: x != int(x) if math.isfinite(x) else True), min_size=1,
             max_size=3),
    st.lists(st.integers(0, 5), min_size=2, max_size=4).filter(
        lambda j: any(b <= a for a, b in zip(j, j[1:], strict=False))),
    st.lists(st.integers(6, 100) | st.integers(max_value=-1), min_size=1, max_size=2),
    st.just([]), st.just("012"), st.just([True]), st.just({0, 1}), st.integers(0, 5)))
def test_active_joints_must_be_increasing_integer_indices(joints):
    _refused(lambda: _env(active_joints=joints), "TrackingEnv: active_joints must be")


@FAST
@given(weight=st.sampled_from(["error", "effort", "rate"]),
       value=st.one_of(not_a_number, st.floats(max_value=-1e-12, allow_nan=False)))
def test_reward_weights_must_be_finite_and_non_negative(weight, value):
    _refused(lambda: _env(reward_weights={weight: value}), f"reward_weights[{weight!r}]")


@FAST
@given(size=st.sampled_from(["render_width", "render_height"]),
       value=st.one_of(st.integers(max_value=0), st.integers(min_value=4097), st.floats(), st.text(max_size=3),
                       st.booleans()))
def test_render_sizes_are_whole_pixels(size, value):
    _refused(lambda: _env(**{size: value}), f"TrackingEnv: {size} must be")


@FAST
@given(terms=st.one_of(st.just("q"), st.just([]), st.lists(st.sampled_from(["q", "qd", "jerk", 1]), min_size=1,
                                                           max_size=4)))
def test_observation_terms_must_be_known_and_distinct(terms):
    if isinstance(terms, list) and terms and all(t in ("q", "qd") for t in terms) and len(set(terms)) == len(terms):
        assert _env(observation=terms).observation_terms == tuple(terms)
        return
    _refused(lambda: _env(observation=terms), "observation")


@FAST
@given(which=st.sampled_from(["q", "qd"]), entry=st.integers(0, N - 1), bad=non_finite)
def test_initial_state_must_be_finite(which, entry, bad):
    q, qd = np.zeros(N), np.zeros(N)
    (q if which == "q" else qd)[entry] = bad
    _refused(lambda: _env(initial_state=(q, qd)), f"initial_state's {which}")


@FAST
@given(joint=st.integers(0, N - 1), beyond=st.floats(1e-6, 2.0))
def test_initial_state_within_the_position_limits_unless_told_otherwise(joint, beyond):
    q = np.zeros(N)
    q[joint] = PUMA.limits.position_high[joint] + beyond
    _refused(lambda: _env(initial_state=q, reference="step", q_final=np.zeros(N)), f"joint {joint + 1} (index "
             f"{joint})", "upper limit", "check_reference_limits=False")
    _env(initial_state=q, reference="step", q_final=np.zeros(N), check_reference_limits=False)


def test_a_callable_initial_state_is_checked_at_each_reset_and_the_env_recovers():
    draws = iter([(np.zeros(N), np.zeros(N)), ("junk",), (np.full(N, np.nan), np.zeros(N)), (np.zeros(N),) * 2])
    env = _env(initial_state=lambda rng: next(draws))
    env.reset(seed=0)
    _refused(lambda: env.reset(seed=1), "initial_state(rng)")
    _refused(lambda: env.step(np.zeros(N)), "reset", errors=ResetNeeded)
    _refused(lambda: env.reset(seed=2), "initial_state(rng)'s q")
    env.reset(seed=3)
    assert env.step(np.zeros(N))[4]["time"] == pytest.approx(0.01)


# ------------------------------------------------------------------------------------------ references
@FAST
@given(joint=st.integers(0, N - 1), beyond=st.floats(1e-6, 1.0), upper=st.booleans(),
       kind=st.sampled_from(["step", "ramp", "quintic"]))
def test_a_reference_leaving_the_position_limits_names_the_joint_and_by_how_much(joint, beyond, upper, kind):
    lim = PUMA.limits
    q_final = np.zeros(N)
    q_final[joint] = lim.position_high[joint] + beyond if upper else lim.position_low[joint] - beyond
    kw = dict(reference=kind, q_final=q_final, move_seconds=0.04, episode_seconds=2.0)
    message = _refused(lambda: _env(**kw), "TrackingEnv: the reference leaves the joint limits",
                       f"joint {joint + 1} (index {joint})", "upper limit" if upper else "lower limit")
    assert f"{beyond:.3g}"[:4] in message or "rad above" in message or "rad below" in message
    env = _env(check_reference_limits=False, **kw)  # the explicit opt-out accepts it
    np.testing.assert_allclose(env.reference(2.0)[0], q_final)


@FAST
@given(speed_factor=st.floats(1.01, 5.0), joint=st.integers(0, N - 1))
def test_a_reference_faster_than_the_speed_limit_is_refused(speed_factor, joint):
    v = PUMA.limits.velocity[joint] * speed_factor
    q_final = np.zeros(N)
    q_final[joint] = 0.04 * v * (1 if joint != 2 else 1)  # ramp speed = q_final / move_seconds
    _refused(lambda: _env(reference="ramp", q_final=q_final, move_seconds=0.04), f"joint {joint + 1}", "speed")


def test_the_puma_sine_leaves_joints_2_and_3_limits_and_the_opt_out_accepts_it():
    """sin(πt) reaches ±1 rad; the PUMA's joint 2 upper limit and joint 3 lower limit are ±0.785 rad."""
    message = _refused(lambda: _env(reference="sine", episode_seconds=2.0), "joint 2 (index 1) reaches 1 rad",
                       "0.2146 rad above its upper limit 0.7854", "joint 3 (index 2) reaches -1 rad",
                       "0.2146 rad below its lower limit -0.7854")
    assert "joint 1 " not in message
    _env(reference="sine", episode_seconds=2.0, check_reference_limits=False)
    _env(reference="sine", episode_seconds=0.05)  # sin(π · 0.05) = 0.16 rad: within the limits over the episode


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_standard_task_and_scenario_passes_the_checks(robot):
    TrackingEnv(robot=robot, backend="analytic")
    for name in SCENARIOS:
        TrackingEnv(**scenario_env_kwargs(robot, name, backend="analytic", control_dt=0.01))


@FAST
@given(out=st.sampled_from([None, 1.0, "q", ([0.0] * 5, [0.0] * N, [0.0] * N), ([math.nan] * N, [0.0] * N, [0.0] * N),
                            ([1j] * N, [0.0] * N, [0.0] * N), (["a"] * N, [0.0] * N, [0.0] * N)]))
def test_a_callable_reference_returning_junk_is_refused_at_construction(out):
    _refused(lambda: _env(reference=lambda t: out), "reference")


@FAST
@given(waypoints=st.one_of(
    st.just([(0.0, [0.1] * N)]),
    st.lists(st.tuples(st.floats(0, 1), st.just([0.1] * N)), min_size=2, max_size=4).filter(
        lambda w: any(b[0] <= a[0] for a, b in zip(w, w[1:], strict=False))),
    st.just([(math.nan, [0.1] * N), (1.0, [0.1] * N)]), st.just([(0.0, [0.1] * 5), (1.0, [0.1] * 5)]),
    st.just([1, 2]), st.just(["ab", "cd"])))
def test_bad_waypoints_are_refused(waypoints):
    _refused(lambda: _env(reference=waypoints), "TrackingEnv: reference")


@FAST
@given(q_final=st.one_of(st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=5),
                         st.lists(non_finite, min_size=N, max_size=N), st.just("000000"), st.just([1j] * N)))
def test_q_final_must_be_six_finite_numbers(q_final):
    _refused(lambda: _env(reference="step", q_final=q_final), "TrackingEnv: q_final")


def test_q_final_with_a_reference_that_ignores_it_is_refused():
    _refused(lambda: _env(robot="prob", reference="sine", q_final=[0.0] * N), "q_final is used only by")


# ------------------------------------------------------------------------------------------ actions
_ACTION_ENV = _env(episode_seconds=100.0)
_ACTION_ENV.reset(seed=0)


@FAST
@given(action=st.one_of(
    st.lists(st.floats(-1, 1), min_size=N, max_size=N).flatmap(
        lambda a: st.tuples(st.integers(0, N - 1), non_finite).map(lambda b: a[:b[0]] + [b[1]] + a[b[0] + 1:])),
    st.lists(st.floats(-1, 1), min_size=0, max_size=5), st.lists(st.floats(-1, 1), min_size=7, max_size=9),
    st.just([1j] * N), st.just(["0.1"] * N), st.just(None), st.just("abc"), st.just([[0.0] * N]),
    st.just([True] * N), st.just([[0.0, 0.0], [0.0]])))
def test_bad_actions_are_refused_and_the_env_steps_on(action):
    env = _ACTION_ENV
    t = env.time
    _refused(lambda: env.step(action), "TrackingEnv: action")
    assert env.time == t  # nothing moved
    assert env.step(np.zeros(N))[4]["time"] == pytest.approx(t + env.control_dt)


@FAST
@given(action=st.lists(st.floats(-3, 3), min_size=N, max_size=N))
def test_finite_actions_are_clipped_and_counted(action):
    info = _ACTION_ENV.step(np.asarray(action, dtype=np.float32))[4]
    assert info["action_clipped"] == sum(abs(float(np.float32(a))) > 1 for a in action)


# ------------------------------------------------------------------------------------------ disturbances
_NUMERIC_FIELDS = [(name, f.name, f.metadata["check"]) for name, cls in DISTURBANCES.items()
                   for f in dataclasses.fields(cls) if f.metadata.get("check") is not None]


@FAST
@given(field=st.sampled_from(_NUMERIC_FIELDS), value=st.one_of(non_finite, st.text(min_size=1, max_size=3),
                                                                st.just(1j), st.booleans(), st.just([[1.0]])))
def test_every_numeric_disturbance_parameter_refuses_non_numbers(field, value):
    name, param, _ = field
    _refused(lambda: make_disturbance({"name": name, param: value}), f"disturbance {name!r}", repr(param))


@FAST
@given(field=st.sampled_from([f for f in _NUMERIC_FIELDS if f[2].minimum is not None]), below=st.floats(1e-9, 1e6))
def test_every_bounded_disturbance_parameter_refuses_values_below_its_minimum(field, below):
    name, param, check = field
    _refused(lambda: make_disturbance({"name": name, param: check.minimum - below}), repr(param), "must be")


@FAST
@given(field=st.sampled_from([f for f in _NUMERIC_FIELDS if f[2].shape == "vector"
                              and f[0] != "parameter-uncertainty"]), length=st.sampled_from([2, 3, 4, 5, 7]))
def test_per_joint_lengths_are_checked_when_the_env_is_built(field, length):
    """What a disturbance can only check against the robot (one value per joint) fails at construction."""
    name, param, check = field
    low = 0.5 if check.minimum is None else check.minimum + 0.5
    spec = {"name": name, param: [low] * length}
    if name == "band-limited-noise" and param == "amplitude":
        spec["level"] = 0.1
    _refused(lambda: _env(disturbance=spec), repr(param), "values")


def test_plant_disturbances_are_checked_against_the_plant_when_the_env_is_built():
    _refused(lambda: _env(robot="prob", disturbance={"name": "parameter-uncertainty", "mass_scale": [1.0] * 4}),
             "'mass_scale'", "5 values")
    _refused(lambda: _env(disturbance={"name": "parameter-uncertainty", "mass_scale": [1.0] * 6}), "'mass_scale'",
             "single factor")
    _refused(lambda: _env(disturbance={"name": "parameter-uncertainty", "tolerance_fraction": 1e10}),
             "'tolerance_fraction'", "too large")


@FAST
@given(joints=st.one_of(st.lists(st.integers(6, 50), min_size=1, max_size=2), st.just([0, 0]), st.just([1.5]),
                        st.just("0"), st.just([])),
       name=st.sampled_from([n for n, cls in DISTURBANCES.items()
                             if "joints" in {f.name for f in dataclasses.fields(cls)}]))
def test_disturbance_joints_are_checked_against_the_robot(joints, name):
    _refused(lambda: _env(disturbance={"name": name, "joints": joints}), "'joints'")


def test_a_delay_longer_than_the_maximum_is_refused():
    _refused(lambda: make_disturbance({"name": "delay", "steps": 10**12}), "'steps' must be <=")


# ------------------------------------------------------------------------------------------ controllers
def _ref(t):
    return np.full(N, 0.1 * math.sin(t)), np.full(N, 0.1 * math.cos(t)), np.full(N, -0.1 * math.sin(t))


def _warm_pair(name):
    a, b = make_controller(name, PUMA), make_controller(name, PUMA)
    rng = np.random.default_rng(0)
    for k in range(3):
        q, qd = rng.uniform(-0.3, 0.3, N), rng.uniform(-0.5, 0.5, N)
        a.compute(k * 1e-3, q, qd, _ref(k * 1e-3))
        b.compute(k * 1e-3, q, qd, _ref(k * 1e-3))
    return a, b


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(list(CONTROLLERS)), which=st.integers(0, 4), entry=st.integers(0, N - 1),
       bad=non_finite)
def test_a_non_finite_state_is_refused_and_leaves_the_controller_as_it_was(name, which, entry, bad):
    a, b = _warm_pair(name)
    t = 3e-3
    q, qd = np.full(N, 0.05), np.full(N, -0.1)
    vectors = [q.copy(), qd.copy(), *(r.copy() for r in _ref(t))]
    vectors[which][entry] = bad
    label = ("q", "qd", "q_d", "qd_d", "qdd_d")[which]
    _refused(lambda: a.compute(t, vectors[0], vectors[1], tuple(vectors[2:])), f"{type(a).__name__}.compute",
             f"{label} is not finite")
    np.testing.assert_array_equal(a.compute(t, q, qd, _ref(t)), b.compute(t, q, qd, _ref(t)))  # not poisoned
    for signal in type(a).signals:
        np.testing.assert_array_equal(getattr(a, signal), getattr(b, signal))


@FAST
@given(name=st.sampled_from(list(CONTROLLERS)),
       bad=st.sampled_from([np.zeros(5), np.zeros(1), np.zeros((N, 1)), [0.0] * N, np.zeros(N, dtype=complex),
                            np.array(["0"] * N), None]),
       which=st.integers(0, 4))
def test_a_wrongly_shaped_or_typed_state_is_refused(name, bad, which):
    ctrl = make_controller(name, PUMA)
    vectors = [np.zeros(N), np.zeros(N), *_ref(0.0)]
    vectors[which] = bad
    label = ("q", "qd", "q_d", "qd_d", "qdd_d")[which]
    _refused(lambda: ctrl.compute(0.0, vectors[0], vectors[1], tuple(vectors[2:])), f"{label} is not a real array")


@FAST
@given(name=st.sampled_from(list(CONTROLLERS)), t=st.one_of(non_finite, st.text(max_size=3), st.none(),
                                                           st.just(1j), st.booleans()))
def test_a_bad_time_is_refused(name, t):
    _refused(lambda: make_controller(name, PUMA).compute(t, np.zeros(N), np.zeros(N), _ref(0.0)), "t ")


@FAST
@given(name=st.sampled_from(list(CONTROLLERS)),
       q=st.lists(st.floats(-2, 2), min_size=N, max_size=N), qd=st.lists(st.floats(-3, 3), min_size=N, max_size=N))
def test_finite_states_are_accepted(name, q, qd):
    tau = make_controller(name, PUMA).compute(0.0, np.array(q), np.array(qd), _ref(0.0))
    assert tau.shape == (N,) and np.all(np.isfinite(tau))


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_a_controller_on_the_other_robots_model_is_refused_everywhere(name):
    ctrl = make_controller(name, load_model("puma560"))
    env = _env(robot="prob")
    _refused(lambda: ControllerPolicy(ctrl, env), "ControllerPolicy", "'puma560'", "'prob'")
    _refused(lambda: attach_controller(ctrl, env), "'puma560'", "'prob'")
    drive = ControllerDrive(ctrl, load_model("prob").limits.torque)
    _refused(lambda: env.set_substep_controller(drive), "TrackingEnv: substep_controller", "'puma560'")
    _refused(lambda: _env(robot="prob", substep_controller=drive), "TrackingEnv: substep_controller")
    assert env.substep_controller is None
    attach_controller(make_controller(name, env.controller_model()), env)  # its own robot's model is fine


# ------------------------------------------------------------------------------------------ env state
class _RaisesAt:
    def __init__(self, at):
        self.at, self.calls = at, 0

    def reset(self):
        self.calls = 0

    def torque(self, t, q, qd, ref):
        self.calls += 1
        if self.calls == self.at:
            raise ValueError("the sub-step controller's own error")
        return np.zeros(N)


@FAST
@given(at=st.integers(1, 40))
def test_after_a_step_raised_midway_the_env_refuses_to_step_until_reset(at):
    env = _env(episode_seconds=0.05, substep_controller=_RaisesAt(at))  # 5 control steps × 10 physics steps
    env.reset(seed=0)
    steps_before = (at - 1) // 10
    for _ in range(steps_before):
        env.step(np.zeros(N))
    with pytest.raises(ValueError, match="own error"):
        env.step(np.zeros(N))
    message = _refused(lambda: env.step(np.zeros(N)), "previous step() raised ValueError", "call reset()",
                       errors=ResetNeeded)
    assert f"episode clock at {steps_before * 0.01:.6g} s" in message
    env.reset(seed=0)  # a fresh episode: plant and clock agree again
    if at > 10:
        info = env.step(np.zeros(N))[4]
        assert info["time"] == pytest.approx(0.01) and env._plant.time == pytest.approx(0.01)


def test_step_before_reset_and_after_close_say_so():
    env = _env()
    _refused(lambda: env.step(np.zeros(N)), "before reset()", errors=ResetNeeded)
    env.reset(seed=0)
    env.step(np.zeros(N))
    env.close()
    _refused(lambda: env.step(np.zeros(N)), "after close()", errors=ResetNeeded)
    env.reset(seed=0)  # reset after close builds a new plant
    assert env.step(np.zeros(N))[4]["time"] == pytest.approx(0.01)
    assert issubclass(ResetNeeded, RuntimeError)


def test_a_sub_step_torque_of_the_wrong_shape_is_refused():
    class Short:
        def reset(self):
            pass

        def torque(self, t, q, qd, ref):
            return np.zeros(1)  # would broadcast to every joint

    env = _env(substep_controller=Short())
    env.reset(seed=0)
    _refused(lambda: env.step(np.zeros(N)), "sub-step controller's torque must have shape (6,)")
