"""``armbench export-hdl``: quantise → generate → simulate → synthesise a controller, and write the report.

Steps (each reported through ``progress``):

1. front end: the controller as a float :class:`~armbench.hdl.dag.Dag` (:mod:`armbench.hdl.frontends`); a policy
   goes through the layer-structured MLP path instead (:func:`export_policy`, :mod:`armbench.hdl.mlp`);
2. ranges: the float graph controls the analytic plant in the scenario (:func:`~armbench.hdl.ranges.log_closed_loop`),
   min/max of every node → formats (:func:`~armbench.hdl.ranges.assign_formats`);
3. golden model and quantisation report (bits per signal, SQNR of the outputs, overflows on the log);
4. VHDL in the architecture of :func:`architecture_of` ("auto": the sequential datapath of
   :mod:`armbench.hdl.sequential` when it meets the latency budget, else the pipeline of
   :func:`~armbench.hdl.vhdl.generate_vhdl`) → ``OUT/<entity>.vhd``;
5. GHDL + cocotb: bit-exact on random vectors (extremes and overflow cases included), closed loop vs float;
6. synthesis (ghdl --synth → yosys synth_ecp5 → nextpnr-ecp5), unless skipped.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core.files import write_text_atomically

from .dag import Dag, node_label
from .fixed import FixedFormat
from .frontends.shift_add import is_shift_add
from .frontends.smc_full import model_description
from .golden import FloatStepper, QuantisedDag, sqnr_db
from .ranges import assign_formats, log_closed_loop, node_ranges
from .synth import ECP5_45F_MULT18
from .vhdl import VhdlDesign, generate_vhdl

CONTROLLERS = ("smc-cf", "smc-full", "pd", "pid", "ctc-pd", "ctc-pid", "smc", "dob-ismc", "fuzzy-hybrid", "policy:PATH",
               "best:STUDY_DIR")
ARCHITECTURES = ("auto", "sequential", "carry-save", "pipeline")
PLANTS = ("pybullet", "analytic")
#: bits of the internal signals when ExportConfig.width is None (:func:`width_of`): one MULT18X18D per product
DEFAULT_WIDTH = 18
#: random states added to the range run of a law on the plant model by default (ExportConfig.state_samples)
STATE_SAMPLES = 2000
#: the target clock of each architecture when ``ExportConfig.clock_mhz`` is None, MHz: the sequential designs
#: closed at 82–143 MHz on the LFE5U-45F (docs/hdl.md; ctc-pid 82.2, smc 86.2), so the budget is judged at 80 MHz,
#: which they all reach (at 100 MHz ctc-pid's 836-cycle schedule took 10.17 µs at its Fmax); the pipeline and
#: carry-save forms are scheduled for 150
DEFAULT_CLOCK_MHZ = {"sequential": 80.0, "carry-save": 150.0, "pipeline": 150.0}
# the carry-save form's golden model keeps every sum exact (up to ~50 bits for the defaults); its hardware vectors
# are checked against ExportConfig.max_width instead (armbench.hdl.carry_save.plan_joints)
CARRY_SAVE_GOLDEN_MAX_WIDTH = 96


@dataclasses.dataclass
class ExportConfig:
    """Parameters of one export (widths in bits; clock in MHz; seconds of simulated plant time)."""

    robot: str = "puma560"
    controller: str = "smc-cf"
    #: the model of a model-based law (smc-full, ctc-pd, ctc-pid, smc, dob-ismc, fuzzy-hybrid, pid with gravity
    #: compensation):
    #: "plant" (the URDF model of the PyBullet plant, frontends.plant_model) or "paper" (the seed paper's closed
    #: form; armbench.envs.dynamics.CONTROLLER_MODELS). The model-free laws (smc-cf, pd) and policies use no
    #: model. best:STUDY_DIR takes the study's.
    model: str = "plant"
    out: str = "build/hdl"
    joints: int = 6
    scenario: str = "nominal"
    input_width: int = 26
    #: bits of the internal signals; None = the controller's default (:func:`width_of`: 18, fuzzy-hybrid 20)
    width: int | None = None
    output_width: int = 18
    margin_bits: int = 1
    max_width: int = 48
    #: None = the controller's default: "truncate" for a shift-add form (dropping bits is then a wire),
    #: "nearest" (round half up) otherwise
    rounding: str | None = None
    #: smc-cf and pd: gains rounded to at most this many signed powers of two, products as shift-add trees
    #: (no multipliers); None = exact 18-bit gains on multipliers
    gain_digits: int | None = 4
    #: "sequential" (:mod:`armbench.hdl.sequential`: the graph as a program on the fewest shared ALUs that meet
    #: ``latency_budget_us`` at the clock), "carry-save" (:mod:`armbench.hdl.carry_save`: 4 cycles, smc-cf's
    #: shift-add form only, never chosen by auto), "pipeline" (:mod:`armbench.hdl.vhdl`: stages scheduled for the
    #: clock), "auto" = the smallest that meets the budget: sequential when it does (and reuse is 1), else pipeline
    architecture: str = "auto"
    #: the latency budget, µs (1 % of a 1 ms control period by default): the sequential design's, and auto's test
    latency_budget_us: float = 10.0
    exact_products: bool = True
    #: target clock, MHz; None = the architecture's default (:data:`DEFAULT_CLOCK_MHZ`: 80 for sequential, 150
    #: for pipeline and carry-save)
    clock_mhz: float | None = None
    reuse: int = 1
    vectors: int = 10_000
    closed_loop_seconds: float = 2.0
    range_seconds: float = 3.0
    #: the plant of the range-analysis and closed-loop runs: "pybullet" (the study's plant) or "analytic" (the
    #: RK4-integrated model ``model`` names: the URDF model for "plant", the seed paper's closed form for "paper")
    plant: str = "pybullet"
    #: random states (q inside the joint ranges, q̇ inside the speed limits, tracking errors up to 0.05 rad and
    #: 0.5 rad/s: :func:`~armbench.hdl.frontends.smc_full.reference_inputs`) added to the range run, so that the
    #: formats hold the model's terms over the state space and tracking errors beyond the run's; None = the
    #: default, :data:`STATE_SAMPLES` for a law on the plant model (whose recursions have terms that a nominal
    #: run hardly moves: 42 % RMS excess under the time-varying disturbance without them), 0 otherwise
    state_samples: int | None = None
    seed: int = 0
    simulate: bool = True
    synth: bool = True
    #: nextpnr's placer (``hdl.synth.NEXTPNR_PLACERS``); None = :func:`placer_of`'s default
    placer: str | None = None
    overrides: Mapping[str, int] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        """Every field checked against its range (``ValueError`` naming the first bad one)."""
        from armbench.core.errors import is_finite_real, is_integer
        from armbench.core.robots import ROBOTS, check_robot
        from armbench.envs.dynamics import check_controller_model

        from .fixed import ROUNDINGS
        from .synth import NEXTPNR_PLACERS

        def positive(v: Any) -> bool:
            return is_finite_real(v) and v > 0

        check_robot(self.robot)
        check_controller_model(self.model)
        n_dof = ROBOTS[self.robot].n_dof
        checks = [
            ("controller", isinstance(self.controller, str) and bool(self.controller),
             f"one of {', '.join(CONTROLLERS)}"),
            ("joints", is_integer(self.joints) and 1 <= self.joints <= n_dof, f"an integer from 1 to {n_dof}"),
            *((name, is_integer(getattr(self, name)) and getattr(self, name) >= 2, "a number of bits >= 2")
              for name in ("input_width", "output_width", "max_width")),
            ("width", self.width is None or (is_integer(self.width) and self.width >= 2),
             "None (the controller's default) or a number of bits >= 2"),
            ("margin_bits", is_integer(self.margin_bits) and self.margin_bits >= 0, "an integer >= 0"),
            ("rounding", self.rounding is None or self.rounding in ROUNDINGS, f"None or one of {ROUNDINGS}"),
            ("gain_digits", self.gain_digits is None or (is_integer(self.gain_digits) and self.gain_digits >= 1),
             "None (exact gains) or an integer >= 1"),
            ("architecture", self.architecture in ARCHITECTURES, f"one of {ARCHITECTURES}"),
            ("clock_mhz", self.clock_mhz is None or positive(self.clock_mhz),
             "None (the architecture's default) or a finite number > 0 (MHz)"),
            ("latency_budget_us", positive(self.latency_budget_us), "a finite number > 0 (µs)"),
            ("reuse", is_integer(self.reuse) and self.reuse >= 1, "an integer >= 1"),
            ("vectors", is_integer(self.vectors) and self.vectors >= 1, "an integer >= 1"),
            ("closed_loop_seconds", positive(self.closed_loop_seconds), "a finite number > 0 (s)"),
            ("range_seconds", positive(self.range_seconds), "a finite number > 0 (s)"),
            ("plant", self.plant in PLANTS, f"one of {PLANTS}"),
            ("state_samples", self.state_samples is None or (is_integer(self.state_samples)
                                                              and self.state_samples >= 0),
             "None (the default) or an integer >= 0"),
            ("seed", is_integer(self.seed) and self.seed >= 0, "an integer >= 0"),
            ("placer", self.placer is None or self.placer in NEXTPNR_PLACERS, f"None or one of {NEXTPNR_PLACERS}"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"ExportConfig.{name} must be {expected}, got {getattr(self, name)!r}")


def build_controller(cfg: ExportConfig) -> tuple[Dag, dict[str, int], dict[str, Any]]:
    """(float graph, format overrides the front end asks for, parameters for the header) of ``cfg.controller``.

    ``best:STUDY_DIR`` builds the study's best controller of ``cfg.robot`` with the gains the study used."""
    spec, gains, model = cfg.controller, None, cfg.model
    if spec.startswith("best:"):
        spec, gains, model = resolve_best(Path(spec[5:]), cfg.robot)
    if spec == "smc-cf":
        from .frontends import smc_cf

        dag = smc_cf.build_dag(cfg.robot, gains, joints=cfg.joints, gain_digits=cfg.gain_digits)
        params = {**_gain_parameters("smc-cf (seed 000 model-free part)", cfg,
                                     smc_cf.smc_cf_gains(cfg.robot, gains, joints=cfg.joints)),
                  "Ts": smc_cf.SAMPLE_TIME}
        if cfg.gain_digits is not None:
            folded = smc_cf.folded_gains(cfg.robot, gains, joints=cfg.joints, gain_digits=cfg.gain_digits)
            worst = max(abs(v) for row in folded for k, v in row.items() if k.endswith("_rel_error"))
            params["gain_digits"] = (f"{cfg.gain_digits} signed powers of two per folded gain (shift-add, no "
                                     f"multipliers); largest relative gain error {worst:.2e}")
        carry_save = _explicit_architecture(cfg) == "carry-save"
        if carry_save:
            params["architecture"] = "carry-save (every sum exact up to the clamps)"
        return dag, smc_cf.format_overrides(dag, cfg.output_width, carry_save=carry_save), params
    if spec == "pd":
        from .frontends import pd

        dag = pd.build_dag(cfg.robot, gains, joints=cfg.joints, gain_digits=cfg.gain_digits)
        params = _gain_parameters("pd (independent-joint)", cfg, pd.pd_gains(cfg.robot, gains, joints=cfg.joints))
        if cfg.gain_digits is not None:
            params["gain_digits"] = f"{cfg.gain_digits} signed powers of two per gain (shift-add, no multipliers)"
        return dag, pd.format_overrides(dag, cfg.output_width), params
    if spec == "pid":
        from .frontends import pid

        dag = pid.build_dag(cfg.robot, gains, joints=cfg.joints, model=model)
        g = pid.pid_gains(cfg.robot, gains, joints=cfg.joints)
        params = {**_gain_parameters("pid (independent-joint)", cfg, {k: v for k, v in g.items()
                                                                     if k != "gravity_compensation"}),
                  "gravity_compensation": g["gravity_compensation"]}
        params["integrator"] = f"∫e ← ∫e + e·Ts, Ts = {pid.SAMPLE_TIME:g} s, {pid.INTEGRAL_WIDTH}-bit accumulators"
        if g["gravity_compensation"]:
            params["model"] = model_description(model)
        return dag, pid.format_overrides(dag), params
    if spec in ("ctc-pid", "smc"):
        from .frontends import ctc_pid, smc

        front = ctc_pid if spec == "ctc-pid" else smc
        dag = front.build_dag(cfg.robot, gains, joints=cfg.joints, model=model)
        return dag, front.format_overrides(dag), {"controller": spec, "robot": cfg.robot, "joints": cfg.joints,
                                                  "model": model_description(model)}
    if spec == "dob-ismc":
        from .frontends import dob_ismc

        dag = dob_ismc.build_dag(cfg.robot, gains, joints=cfg.joints, model=model)
        overrides = dob_ismc.format_overrides(dag, cfg.robot, gains, width=width_of(cfg, dag),
                                              margin_bits=cfg.margin_bits,
                                              model=model)
        return dag, overrides, dob_ismc.header_parameters(cfg.robot, cfg.joints, model=model)
    if spec == "fuzzy-hybrid":
        from .frontends import fuzzy_hybrid

        dag = fuzzy_hybrid.build_dag(cfg.robot, gains, joints=cfg.joints, model=model)
        overrides = fuzzy_hybrid.format_overrides(dag, gains, cfg.robot, model, width=width_of(cfg, dag),
                                                  margin_bits=cfg.margin_bits)
        return dag, overrides, fuzzy_hybrid.header_parameters(cfg.robot, cfg.joints, model, gains)
    if spec in ("ctc-pd", "smc-full"):
        from .frontends import smc_full

        build = smc_full.build_ctc_dag if spec == "ctc-pd" else smc_full.build_dag
        dag = build(cfg.robot, gains, joints=cfg.joints, model=model)
        return dag, {}, {"controller": spec, "robot": cfg.robot, "joints": cfg.joints,
                         "model": model_description(model)}
    if spec.startswith("policy:"):
        raise ValueError("policies go through the layer-structured MLP path: use export(), which calls "
                         "export_policy() for 'policy:PATH'")
    raise ValueError(f"unknown controller {cfg.controller!r}; accepted: {', '.join(CONTROLLERS)}")


def _gain_parameters(controller: str, cfg: ExportConfig, gains: Mapping[str, Any]) -> dict[str, Any]:
    """The header's parameters of a per-joint law: its name, robot, joints and gains (rounded to 6 decimals)."""
    return {"controller": controller, "robot": cfg.robot, "joints": cfg.joints,
            **{k: np.round(v, 6).tolist() for k, v in gains.items()}}


def _explicit_architecture(cfg: ExportConfig) -> str:
    """``cfg.architecture`` checked, "auto" left unresolved.

    :raises ValueError: an unknown architecture, or carry-save asked for a controller it does not map."""
    if cfg.architecture not in ARCHITECTURES:
        raise ValueError(f"architecture must be one of {', '.join(ARCHITECTURES)}, got {cfg.architecture!r}")
    if cfg.architecture == "carry-save" and not (cfg.controller == "smc-cf" and cfg.gain_digits is not None):
        raise ValueError(f"architecture 'carry-save' maps smc-cf's shift-add form only (controller smc-cf with "
                         f"gain digits), not controller {cfg.controller!r} with gain_digits={cfg.gain_digits!r}; "
                         "use --architecture pipeline")
    return cfg.architecture


def sequential_fits(qdag: QuantisedDag, cfg: ExportConfig) -> bool:
    """Whether the sequential datapath maps ``qdag`` within ``cfg.latency_budget_us`` at its clock
    (:func:`clock_of`), on any number of ALUs (:func:`~armbench.hdl.sequential.choose_units`)."""
    from .sequential import choose_units

    try:
        choose_units(qdag, cfg.latency_budget_us, clock_of(cfg, "sequential"))
    except ValueError:  # the budget cannot be met, or an op has no sequential mapping
        return False
    return True


def architecture_of(cfg: ExportConfig, qdag: QuantisedDag | None = None) -> str:
    """"sequential", "carry-save" or "pipeline": ``cfg.architecture``, with "auto" resolved by area under the
    latency budget: "sequential" (the smallest) when it meets ``cfg.latency_budget_us`` at its clock
    (:func:`sequential_fits`) and ``cfg.reuse`` is 1, else "pipeline". Carry-save is never chosen by auto.

    :param qdag: the quantised graph that auto tests; None: built from ``cfg`` (front end, range run,
        formats), which takes seconds.
    :raises ValueError: an unknown architecture, or carry-save asked for a controller it does not map."""
    arch = _explicit_architecture(cfg)
    if arch != "auto":
        return arch
    if cfg.reuse != 1:  # a reuse factor shares the pipeline's multipliers; the sequential ALUs share everything
        return "pipeline"
    if qdag is None:
        dag, overrides, _ = build_controller(cfg)
        qdag = quantise(dag, cfg, overrides)[0]
    return "sequential" if sequential_fits(qdag, cfg) else "pipeline"


def clock_of(cfg: ExportConfig, architecture: str | None = None, qdag: QuantisedDag | None = None) -> float:
    """The target clock of ``cfg``'s design, MHz: ``cfg.clock_mhz``, or :data:`DEFAULT_CLOCK_MHZ` of
    ``architecture`` (default: :func:`architecture_of` ``(cfg, qdag)``) when it is None."""
    if cfg.clock_mhz is not None:
        return float(cfg.clock_mhz)
    arch = architecture or architecture_of(cfg, qdag)
    if arch not in DEFAULT_CLOCK_MHZ:
        raise ValueError(f"architecture must be one of {', '.join(DEFAULT_CLOCK_MHZ)}, got {arch!r}")
    return DEFAULT_CLOCK_MHZ[arch]


def placer_of(cfg: ExportConfig) -> str | None:
    """nextpnr's placer for ``cfg``: ``cfg.placer``, or by default "static" for the carry-save architecture (it
    places that design at 164–166 MHz where nextpnr's default, heap, reaches 125 MHz; docs/hdl.md) and nextpnr's
    own default (None) otherwise. (Auto never resolves to carry-save, so no graph is needed.)"""
    if cfg.placer is not None:
        return cfg.placer
    return "static" if _explicit_architecture(cfg) == "carry-save" else None


def nodsp_of(qdag: QuantisedDag, cfg: ExportConfig) -> bool:
    """Whether synthesis builds the products in LUTs (``synth_ecp5 -nodsp``): unshared (reuse 1) and either the
    carry-save form (no products at all) or every product by a constant (smc-cf's folded gains), where adders in
    LUTs close faster than MULT18X18D."""
    from .vhdl import constant_products

    arch = architecture_of(cfg, qdag)
    return cfg.reuse == 1 and arch != "sequential" and (arch == "carry-save" or constant_products(qdag))


def generate(qdag: QuantisedDag, cfg: ExportConfig, parameters: Mapping[str, Any] | None = None) -> VhdlDesign:
    """The VHDL of ``qdag`` in ``cfg``'s architecture (see :func:`architecture_of`), for :func:`clock_of`."""
    arch = architecture_of(cfg, qdag)
    clock = clock_of(cfg, arch)
    if arch == "sequential":
        from .sequential import choose_units, generate_sequential_vhdl

        if cfg.reuse != 1:
            raise ValueError(f"the sequential architecture shares its units by itself: reuse must be 1, got "
                             f"{cfg.reuse}")
        units = choose_units(qdag, cfg.latency_budget_us, clock)
        return generate_sequential_vhdl(qdag, qdag.dag.name, clock_mhz=clock, units=units,
                                        parameters=parameters, latency_budget_us=cfg.latency_budget_us)
    if arch == "carry-save":
        from .carry_save import generate_carry_save_vhdl

        if cfg.reuse != 1:
            raise ValueError(f"the carry-save form has no multipliers to share: reuse must be 1, got {cfg.reuse}")
        return generate_carry_save_vhdl(qdag, qdag.dag.name, clock_mhz=clock, parameters=parameters,
                                        max_width=cfg.max_width)
    return generate_vhdl(qdag, qdag.dag.name, clock_mhz=clock, reuse=cfg.reuse, parameters=parameters)


def width_of(cfg: ExportConfig, dag: Dag) -> int:
    """The internal signal width of ``cfg``'s design of ``dag``: ``cfg.width``, or when None :data:`DEFAULT_WIDTH`
    (one MULT18X18D per product), except for fuzzy-hybrid: its front end's
    :data:`~armbench.hdl.frontends.fuzzy_hybrid.SIGNAL_WIDTH`."""
    from .frontends import fuzzy_hybrid

    if cfg.width is not None:
        return int(cfg.width)
    return fuzzy_hybrid.SIGNAL_WIDTH if fuzzy_hybrid.is_fuzzy_hybrid(dag) else DEFAULT_WIDTH


def rounding_of(cfg: ExportConfig, dag: Dag | None = None) -> str:
    """The rounding of ``cfg``'s design of ``dag``: ``cfg.rounding``, or the default when None ("truncate" for the
    shift-add forms of smc-cf and pd, where dropping bits is a wire; "nearest" for everything else)."""
    if cfg.rounding is not None:
        return cfg.rounding
    return "truncate" if dag is not None and is_shift_add(dag) else "nearest"


def reference_dag(cfg: ExportConfig, dag: Dag) -> Dag:
    """The float controller the closed loop is judged against: the same controller with its exact gains when the
    design rounds them to signed digits (so the comparison includes that approximation), otherwise ``dag``."""
    if is_shift_add(dag):
        return build_controller(dataclasses.replace(cfg, gain_digits=None, architecture="pipeline"))[0]
    return dag


def resolve_best(study_dir: Path, robot: str) -> tuple[str, dict[str, Any] | None, str]:
    """(HDL controller spec, gains, controller model) of ``robot``'s best controller in ``study_dir/best.json``,
    with the study's gains and model: the study's "smc-cf" (:mod:`armbench.baselines.smc`, with τ_eq) is the HDL's
    "smc-full"; "pd", "pid", "ctc-pd", "ctc-pid", "smc", "dob-ismc" and "fuzzy-hybrid" are themselves; a residual/rl
    agent is
    ``policy:RUN``. A best.json written before the study recorded the model gives ``"paper"`` (the model those
    studies used)."""
    path = study_dir / "best.json"
    if not path.exists():
        raise ValueError(f"best:{study_dir}: no best.json there (written by the study)")
    try:
        best = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"best:{study_dir}: cannot read {path} ({exc})") from None
    if not isinstance(best, dict) or not all(isinstance(v, dict) for v in best.values()):
        raise ValueError(f"best:{study_dir}: {path} must map robot -> best controller (as the study writes it)")
    if robot not in best:
        raise ValueError(f"best:{study_dir}: best.json has no entry for robot {robot!r} (has {list(best)})")
    entry = best[robot]
    name, kind, run = entry.get("controller"), entry.get("kind"), entry.get("run")
    model = entry.get("model", "paper")
    hdl_names = {"smc-cf": "smc-full", "pd": "pd", "pid": "pid", "ctc-pd": "ctc-pd", "ctc-pid": "ctc-pid",
                 "smc": "smc", "dob-ismc": "dob-ismc", "fuzzy-hybrid": "fuzzy-hybrid"}
    if name in hdl_names and kind not in ("residual", "rl"):
        return hdl_names[name], dict(entry.get("gains") or {}) or None, model
    if kind in ("residual", "rl") and run:
        return f"policy:{run}", None, model
    raise ValueError(f"best:{study_dir}: the best controller of {robot} is {name!r} (kind {kind!r}), which the HDL "
                     "generator cannot map; mapped: smc-cf (as smc-full), pd, pid, ctc-pd, ctc-pid, smc, dob-ismc, "
                     "fuzzy-hybrid, "
                     "and residual/rl policies with a run directory")


def plant_of(cfg: ExportConfig) -> dict[str, str]:
    """The :class:`~armbench.hdl.sim.plant.PlantLoop` plant arguments of ``cfg`` (``ExportConfig.plant``)."""
    if cfg.plant == "pybullet":
        return {"backend": "pybullet"}
    return {"backend": "analytic", "model_source": "urdf" if cfg.model == "plant" else "seed"}


def state_samples_of(cfg: ExportConfig, dag: Dag) -> int:
    """The random states of ``dag``'s range run (``ExportConfig.state_samples``; None: :data:`STATE_SAMPLES` for a
    law on the plant model, 0 otherwise)."""
    from .frontends.smc_full import model_suffix

    if cfg.state_samples is not None:
        return int(cfg.state_samples)
    return STATE_SAMPLES if dag.name.endswith(model_suffix("plant")) else 0


def quantise(dag: Dag, cfg: ExportConfig, overrides: Mapping[str, int] | None = None
             ) -> tuple[QuantisedDag, dict[str, np.ndarray], dict[int, tuple[float, float]]]:
    """Range analysis on a closed-loop float run (followed by :func:`state_samples_of` random states) and the
    formats: (golden model, logged inputs, ranges)."""
    from .frontends.smc_full import reference_inputs

    log = log_closed_loop(dag, cfg.robot, cfg.scenario, cfg.range_seconds, joints=cfg.joints, seed=cfg.seed,
                          **plant_of(cfg))
    extra = state_samples_of(cfg, dag)
    if extra:
        states = reference_inputs(cfg.robot, extra, seed=cfg.seed + 1)
        log = {k: np.concatenate([v, np.asarray(states[k], dtype=np.float64)]) for k, v in log.items()}
    ranges = node_ranges(dag, log)
    max_width = CARRY_SAVE_GOLDEN_MAX_WIDTH if _explicit_architecture(cfg) == "carry-save" else cfg.max_width
    formats = assign_formats(dag, ranges, width=width_of(cfg, dag), input_width=cfg.input_width,
                             output_width=cfg.output_width, margin_bits=cfg.margin_bits, max_width=max_width,
                             exact_products=cfg.exact_products,
                             overrides={**dict(overrides or {}), **dict(cfg.overrides)})
    return QuantisedDag(dag, formats, rounding=rounding_of(cfg, dag)), log, ranges


def quantisation_report(qdag: QuantisedDag, log: Mapping[str, np.ndarray],
                        ranges: Mapping[int, tuple[float, float]]) -> dict[str, Any]:
    """Bits per signal, SQNR of every output vs the float graph, overflow counts, on the logged inputs."""
    dag = qdag.dag
    fixed_out, res = qdag.evaluate(log)
    float_out = dag.evaluate(log)
    _, in_over = qdag.quantise_inputs(log)
    signals = []
    for i, node in enumerate(dag.nodes):
        f: FixedFormat = qdag.formats[i]
        signals.append({"id": i, "name": node_label(dag, i), "op": node.op, "format": str(f), "width": f.width,
                        "frac": f.frac, "range": list(ranges.get(i, (node.param, node.param)))
                        if node.op != "const" else [node.param, node.param],
                        "overflows": int(in_over.get(node.param, 0)) if node.op == "input" else res.overflows[i]})
    outputs = {name: {"format": str(qdag.output_format(name)), "sqnr_db": sqnr_db(float_out[name], fixed_out[name]),
                      "max_abs_error": float(np.max(np.abs(float_out[name] - fixed_out[name])))}
               for name in dag.outputs}
    return {"samples": int(len(next(iter(log.values())))), "signals": signals, "outputs": outputs,
            "overflows_total": int(sum(s["overflows"] for s in signals))}


def test_vectors(qdag: QuantisedDag, n: int, seed: int, log: Mapping[str, np.ndarray] | None = None
                 ) -> dict[str, np.ndarray]:
    """``n`` input samples (integers), in time order: the extremes of every input format first (all min, all max,
    zero, alternating), then, shuffled, uniform values over the full formats (overflow cases) and values inside
    the logged ranges, and last a contiguous stretch of the logged run itself (or a slow random walk without a
    log), so that laws with a delay (ė) also see smooth histories, where they do not saturate; the stretch's
    second half carries a jitter of every scale.
    """
    if n < 8:
        raise ValueError(f"need at least 8 test vectors, got {n}")
    rng = np.random.default_rng(seed)
    names = list(qdag.dag.inputs)
    fmts = [qdag.input_format(k) for k in names]
    n_full = n_walk = (n - 8) // 3
    n_typical = n - 8 - n_full - n_walk
    log_len = min((len(np.atleast_1d(log[k])) for k in names if k in log), default=0) if log else 0
    start = int(rng.integers(0, max(log_len - n_walk, 0) + 1))
    cols = []
    for k, f in enumerate(fmts):
        fixed = [f.min_int, f.max_int, 0, f.max_int if k % 2 else f.min_int, f.min_int if k % 2 else f.max_int,
                 -1, 1, f.min_int + 1]
        full = rng.integers(f.min_int, f.max_int, size=n_full, endpoint=True)
        if log is not None and names[k] in log:
            lo, hi = float(np.min(log[names[k]])), float(np.max(log[names[k]]))
            span = max(hi - lo, 4 * f.lsb)
            x = rng.uniform(lo - 0.25 * span, hi + 0.25 * span, size=n_typical)
            typical, _ = f.quantise(x)
            stretch = np.resize(np.asarray(log[names[k]], dtype=float)[start:start + n_walk], n_walk)
            # its second half with a jitter of log-uniform size (1 LSB to a tenth of the span): differences of
            # every scale between samples, so that a rate-dependent law meets each of its saturations
            jitter = rng.choice([-1.0, 1.0], n_walk) * np.exp(rng.uniform(np.log(f.lsb), np.log(span / 10), n_walk))
            walk, _ = f.quantise(stretch + np.where(np.arange(n_walk) >= n_walk // 2, jitter, 0.0))
        else:
            typical = rng.integers(f.min_int // 64, f.max_int // 64, size=n_typical, endpoint=True)
            steps = rng.integers(-max(f.max_int // 4096, 1), max(f.max_int // 4096, 1), size=n_walk, endpoint=True)
            walk = np.clip(np.cumsum(steps), f.min_int // 64, f.max_int // 64)
        cols.append(np.concatenate([np.array(fixed, dtype=np.int64), full, typical, walk]).astype(np.int64))
    # the same time order for every input; the random part shuffled so the delays see mixed histories
    order = np.concatenate([np.arange(8), 8 + rng.permutation(n_full + n_typical), np.arange(n - n_walk, n)])
    return {name: col[order] for name, col in zip(names, cols, strict=True)}


def simulate_bit_exact(qdag: QuantisedDag, design: VhdlDesign, vhdl_path: Path, build_dir: Path, n: int,
                       seed: int, log: Mapping[str, np.ndarray] | None = None) -> dict[str, Any]:
    """GHDL + cocotb: the entity against the golden model on ``n`` vectors (every output and the ``overflow`` flag
    of every sample, the counters); a summary with the pass flag."""
    from .sim.tb_vectors import simulate_vectors

    run = simulate_vectors(qdag, design, vhdl_path, build_dir, test_vectors(qdag, n, seed, log))
    sim = run.sim
    return {"passed": sim.passed, "vectors": n, "outputs_compared": n * len(run.expected),
            "outputs_differing": run.outputs_differing, "golden_overflows": run.saturations,
            "overflow_samples": int(np.sum(run.expected_overflow)), "overflow_differing": run.overflow_differing,
            "log_tail": sim.log[-3000:] if not sim.passed else ""}


def simulate_closed_loop(qdag: QuantisedDag, design: VhdlDesign, vhdl_path: Path, build_dir: Path,
                         cfg: ExportConfig, reference: Dag | None = None) -> dict[str, Any]:
    """GHDL controller vs float controller on ``cfg``'s plant (:func:`plant_of`): per-joint RMS tracking errors of
    both.

    :param reference: the float controller (default: the quantised design's own float graph)."""
    from .sim.plant import run_loop
    from .sim.runner import run_cocotb
    from .sim.tb_closed_loop import write_config

    loop_kwargs = dict(robot=cfg.robot, scenario=cfg.scenario, seconds=cfg.closed_loop_seconds, joints=cfg.joints,
                       seed=cfg.seed, **plant_of(cfg))
    build_dir = Path(build_dir).resolve()
    reference = reference or qdag.dag
    float_loop, _ = run_loop(FloatStepper(reference).step, qdag.dag.inputs, **loop_kwargs)
    rms_float = float_loop.rms_error()
    build_dir.mkdir(parents=True, exist_ok=True)
    conf = write_config(build_dir / "closed_loop.pkl", qdag, design.latency, loop_kwargs)
    result = build_dir / "closed_loop.json"
    sim = run_cocotb([vhdl_path], design.entity, "armbench.hdl.sim.tb_closed_loop", build_dir / "ghdl_cl",
                     extra_env={"ARMBENCH_TB_CLOSED_LOOP": str(conf), "ARMBENCH_TB_RESULT": str(result)},
                     testcase="closed_loop", build_root=build_dir / "ghdl-build")  # the bit-exact run's build
    out: dict[str, Any] = {"passed_golden": sim.passed, "seconds": cfg.closed_loop_seconds,
                           "reference": f"float graph {reference.name}"
                           + (" with the exact gains" if reference is not qdag.dag else ""),
                           "rms_float": rms_float.tolist(), "log_tail": sim.log[-3000:] if not sim.passed else ""}
    if result.exists():
        data = json.loads(result.read_text())
        rms_hdl = np.array(data["rms_error"])
        out.update(rms_hdl=rms_hdl.tolist(), samples=data["samples"], golden_mismatches=data["golden_mismatches"])
        total_f, total_h = float(np.sqrt(np.mean(rms_float**2))), float(np.sqrt(np.mean(rms_hdl**2)))
        out.update(rms_float_all=total_f, rms_hdl_all=total_h, relative_difference=abs(total_h - total_f) / total_f,
                   within_5_percent=bool(abs(total_h - total_f) <= 0.05 * total_f))
    return out


def export(cfg: ExportConfig, progress: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every step for ``cfg``; writes ``OUT/<entity>.vhd``, ``OUT/report.json`` and ``OUT/report.md``."""
    from .report import markdown_report

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = cfg.controller
    if spec.startswith("best:"):
        spec = resolve_best(Path(spec[5:]), cfg.robot)[0]
    if spec.startswith("policy:"):
        return export_policy(cfg, spec[len("policy:"):], progress)
    progress(f"[1/6] front end: {cfg.controller} for {cfg.robot}, {cfg.joints} joints")
    dag, overrides, params = build_controller(cfg)
    progress(f"      graph {dag.name}: {dict(dag.op_counts())}")
    progress(f"[2/6] ranges: float controller in scenario {cfg.scenario!r} for {cfg.range_seconds:g} s on the "
             f"{cfg.plant} plant")
    qdag, log, ranges = quantise(dag, cfg, overrides)
    progress("[3/6] golden model and quantisation report")
    qrep = quantisation_report(qdag, log, ranges)
    arch = architecture_of(cfg, qdag)
    clock = clock_of(cfg, arch)
    progress(f"[4/6] VHDL, {arch} architecture{' (auto)' if cfg.architecture == 'auto' else ''}, for {clock:g} MHz")
    params = {**params, "scenario": cfg.scenario, "plant": cfg.plant, "input_width": cfg.input_width,
              "width": width_of(cfg, dag), "output_width": cfg.output_width, "margin_bits": cfg.margin_bits,
              "rounding": qdag.rounding}
    resolved = dataclasses.replace(cfg, architecture=arch, clock_mhz=clock)  # auto decided once
    design = generate(qdag, resolved, params)
    if cfg.synth and design.dsp_estimate > ECP5_45F_MULT18:
        raise ValueError(f"{dag.name}: {design.multipliers} multipliers need about {design.dsp_estimate} MULT18X18D "
                         f"but the LFE5U-45F has {ECP5_45F_MULT18}, at reuse factor {cfg.reuse}; raise --reuse (shared "
                         "multipliers), use fewer joints, or --no-synth to generate and simulate only")
    vhdl_path = out / f"{design.entity}.vhd"
    write_text_atomically(vhdl_path, design.text)
    progress(f"      {vhdl_path}: latency {design.latency} cycles, {design.multipliers} multipliers")
    report: dict[str, Any] = {"config": dataclasses.asdict(cfg), "architecture": arch, "clock_mhz": clock,
                              "entity": design.entity, "vhdl": str(vhdl_path),
                              "latency_cycles": design.latency, "latency_us": design.latency / clock,
                              "multipliers": design.multipliers, "rounding": qdag.rounding, "quantisation": qrep}
    if cfg.simulate:
        progress(f"[5/6] GHDL: bit-exact on {cfg.vectors} vectors")
        report["bit_exact"] = simulate_bit_exact(qdag, design, vhdl_path, out / "sim", cfg.vectors, cfg.seed, log)
        progress(f"      passed: {report['bit_exact']['passed']}")
        progress(f"[5/6] GHDL: closed loop for {cfg.closed_loop_seconds:g} s on the {cfg.plant} plant against the "
                 "float controller")
        report["closed_loop"] = simulate_closed_loop(qdag, design, vhdl_path, out / "sim", cfg,
                                                     reference_dag(cfg, dag))
        cl = report["closed_loop"]
        if "rms_hdl_all" in cl:
            progress(f"      RMS error HDL {cl['rms_hdl_all']:.3e} rad, float {cl['rms_float_all']:.3e} rad "
                     f"({100 * cl['relative_difference']:.2f} %)")
    else:
        progress("[5/6] simulation skipped")
    if cfg.synth:
        progress("[6/6] synthesis: ghdl --synth → yosys synth_ecp5 → nextpnr-ecp5 (LFE5U-45F)")
        report["synthesis"] = _synthesis(vhdl_path, design.entity, design.latency, resolved,
                                         nodsp=nodsp_of(qdag, resolved))
    else:
        progress("[6/6] synthesis skipped")
    return _write_reports(out, report, markdown_report(report))


def export_policy(cfg: ExportConfig, path: str, progress: Callable[[str], None] = print) -> dict[str, Any]:
    """``policy:PATH``: the SB3 MLP through the layer-structured path of :mod:`armbench.hdl.mlp` (quantisation,
    VHDL with the reuse factor, GHDL bit-exact check), then synthesis. No closed loop: the policy's observation is
    the env's, not the plant signals of :class:`~armbench.hdl.sim.plant.PlantLoop`."""
    from . import mlp
    from .frontends.policy import load_policy
    from .report import policy_markdown_report

    out = Path(cfg.out)
    progress(f"[1/5] front end: SB3 policy {path}")
    spec = load_policy(path)
    progress(f"[2/5] quantisation (ranges from the VecNormalize statistics), rounding {rounding_of(cfg)!r}")
    qmlp = mlp.quantise_mlp(spec, None, rounding=rounding_of(cfg), seed=cfg.seed)
    progress(f"[3/5] VHDL, reuse factor {cfg.reuse}")
    emitted = mlp.emit_mlp_vhdl(qmlp, reuse=cfg.reuse, out_dir=out)
    report: dict[str, Any] = {"config": dataclasses.asdict(cfg), "entity": emitted.entity, "vhdl": str(emitted.path),
                              "latency_cycles": emitted.latency, "multipliers": emitted.multipliers,
                              "reuse": emitted.reuse}
    if cfg.simulate:
        progress(f"[4/5] GHDL: bit-exact on {cfg.vectors} random vectors plus the corner cases")
        vecs = mlp.bit_exact_vectors(qmlp, cfg.vectors, seed=cfg.seed)
        run = mlp.simulate_mlp_handshake(qmlp, emitted, vecs, out / "sim")
        report["bit_exact"] = {"passed": run.passed, "vectors": int(len(vecs)),
                               "outputs_compared": int(run.expected.size), "outputs_differing": run.outputs_differing,
                               "overflow_flags_differing": run.overflow_differing,
                               "golden_overflow_samples": int(np.count_nonzero(run.expected_overflow)),
                               "counters_differing": run.counts_differing}
        progress(f"      passed: {run.passed} (outputs, overflow flags and counters)")
    if cfg.synth:
        progress("[5/5] synthesis: ghdl --synth → yosys synth_ecp5 → nextpnr-ecp5 (LFE5U-45F)")
        report["synthesis"] = _synthesis(emitted.path, emitted.entity, emitted.latency,
                                         dataclasses.replace(cfg, clock_mhz=clock_of(cfg, "pipeline")))
    return _write_reports(out, report, policy_markdown_report(report, path))


def _synthesis(vhdl_path: Path, entity: str, latency: int, cfg: ExportConfig, nodsp: bool = False) -> dict[str, Any]:
    """Synthesis figures of ``entity`` (``OUT/synth``) at ``cfg``'s clock (:func:`clock_of`), with its latency in
    ns at Fmax when nextpnr reports one."""
    from .synth import synthesise

    syn = synthesise([vhdl_path], entity, Path(cfg.out) / "synth", target_mhz=clock_of(cfg), nodsp=nodsp,
                     placer=placer_of(cfg))
    figures = syn.as_dict()
    if syn.fmax_mhz:
        figures["latency_ns"] = latency * 1000.0 / syn.fmax_mhz
    return figures


def _write_reports(out: Path, report: dict[str, Any], markdown: str) -> dict[str, Any]:
    """Write ``OUT/report.json`` and ``OUT/report.md``; returns ``report`` with its ``markdown``."""
    write_text_atomically(out / "report.json", json.dumps(report, indent=1, default=_json_default))
    write_text_atomically(out / "report.md", markdown)
    report["markdown"] = markdown
    return report


def _json_default(obj: Any) -> Any:
    """JSON for what ``json`` cannot encode: numpy scalars and arrays as numbers and lists, anything else (a path)
    as its ``str``, so that a report is always written."""
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


__all__ = ["ARCHITECTURES", "CONTROLLERS", "DEFAULT_CLOCK_MHZ", "ExportConfig", "architecture_of",
           "build_controller", "clock_of", "export", "export_policy", "generate", "nodsp_of", "placer_of",
           "quantisation_report", "quantise", "resolve_best", "sequential_fits", "simulate_bit_exact",
           "simulate_closed_loop", "test_vectors"]
