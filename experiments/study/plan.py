"""What a study runs: its profile, its controllers, its jobs and its cells.

A *cell* is one episode: robot × controller × scenario × evaluation seed. A *job* is work some cells need first:
tuning a controller's gains on a robot (:class:`TuneJob`), training an agent (:class:`TrainJob`), running the
paper reproductions (:class:`ReproduceJob`). Every cell and job has a file-system-safe ``key``; the runner writes
one JSON per key into the run folder and skips keys whose JSON exists.

Controllers (:class:`Entry`), by their label in results.csv:

| label | kind | what |
|---|---|---|
| ``ctc-pd`` | baseline | the seeds' controller with the default gains of ``baselines/gains.yaml`` |
| ``ctc-pd:tuned`` | tuned | the same law with gains tuned by the study (:mod:`armbench.baselines.tuning`) |
| ``sac+ctc-pd`` | residual | an SB3 agent whose action adds to the base controller's torque |
| ``sac`` | rl | a pure SB3 agent (base ``none``) |

Seeds (disjoint ranges, so no controller is evaluated on a seed it was tuned or trained on):
the seed plan of :mod:`armbench.core.seeds`: evaluation 100000 + i — the same seeds for every controller of a
scenario, so the comparisons are paired; tuning 200000 + i; the tuner's own held-out report 300000 + i; agent
training [0, 80000) and its best-model selection 90000–90009.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from armbench.agents.config import ALGOS, BATCHED_ALGOS, DEFAULT_TRAIN_SCENARIO
from armbench.core.robots import ROBOTS, robot_spec
from armbench.core.seeds import (
    AGENT_EVAL_SEEDS,
    STUDY_EVAL_SEED0,
    STUDY_TUNE_HELD_OUT0,
    STUDY_TUNE_SEED0,
    TRAIN_SEED_END,
)

#: the profiles file
PROFILES_FILE = Path(__file__).with_name("profiles.yaml")
#: disturbance names the tuning scenario takes from the study's scenarios (time-only: the torch rollout can draw
#: them in advance); on the PUMA the plant's constants are also drawn within tolerance (plant_uncertainty)
TUNING_SCENARIOS = ("constant", "noise40")
KINDS = ("baseline", "tuned", "residual", "rl")
#: an agent's algorithm named ``<algo>-batched`` (profiles.yaml: ``ppo-batched``) trains on the native batched env
BATCHED_SUFFIX = "-batched"
#: the arms of a study's batched training (128 per part of the batched default mixture)
BATCHED_ARMS = 384
#: the agents' algorithm names a profile accepts
AGENT_ALGOS = (*ALGOS, *(f"{a}{BATCHED_SUFFIX}" for a in BATCHED_ALGOS))


@dataclasses.dataclass(frozen=True)
class Entry:
    """One controller of the study (module docstring): ``label`` in the results, ``kind``, the baseline ``name``
    (``None`` for pure RL), the RL ``algo`` (``None`` for classical), an agent run to load (``--agents``), and the
    ``model`` the controller (or the agent's base) is handed: ``"plant"`` or ``"paper"``
    (:data:`armbench.envs.dynamics.CONTROLLER_MODELS`; ``"none"`` for pure RL)."""

    label: str
    kind: str
    name: str | None = None
    algo: str | None = None
    run: str | None = None
    model: str = "plant"

    @property
    def base(self) -> str:
        """The base controller of an agent (``"none"`` for pure RL)."""
        return self.name or "none"


@dataclasses.dataclass(frozen=True)
class Cell:
    """One episode: ``robot`` × ``entry`` × ``scenario`` × evaluation ``seed`` (``index``: its rank 0..N−1), on the
    plant ``backend`` with the agents' action period ``control_dt`` (s); ``trace`` keeps its time series."""

    robot: str
    entry: Entry
    scenario: str
    seed: int
    index: int
    trace: bool = False
    backend: str = "pybullet"
    control_dt: float = 0.01

    @property
    def key(self) -> str:
        return cell_key(self.robot, self.entry.label, self.scenario, self.seed)


@dataclasses.dataclass(frozen=True)
class TuningSettings:
    """The profile's ``tuned`` block: which controllers the study tunes, and how (profiles.yaml)."""

    controllers: tuple[str, ...] = ()
    method: str = "gd"
    iterations: int = 10
    tune_seeds: int = 4
    held_out_seeds: int = 2


@dataclasses.dataclass(frozen=True)
class TrainingSettings:
    """The profile's ``train`` block: how the study trains its agents (profiles.yaml; ``timesteps`` ``None``: the
    agents' profile's budget)."""

    scenario: str = DEFAULT_TRAIN_SCENARIO
    timesteps: int | None = None
    n_envs: int = 1
    profile: str = "quick"
    seed: int = 0


def _settings(cls: type, raw: Any, what: str) -> Any:
    """``raw`` (a mapping from profiles.yaml, or an instance) as a ``cls``; ``ValueError`` naming an unknown key."""
    if isinstance(raw, cls):
        return raw
    if raw is None:
        return cls()
    if not isinstance(raw, Mapping):
        raise ValueError(f"profile key {what!r} must be a mapping, got {type(raw).__name__}")
    fields = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise ValueError(f"profile key {what!r}: unknown key(s) {unknown}; accepted: {fields}")
    values = dict(raw)
    if "controllers" in values:
        values["controllers"] = tuple(values["controllers"] or ())
    return cls(**values)


@dataclasses.dataclass(frozen=True)
class TuneJob:
    """Tune ``controller``'s gains on ``robot`` (the study's tuning task) with ``method`` for ``iterations``, on
    the tuning and held-out seeds given, for the plant ``backend`` (the tuner's ``plant`` and ``eval_plant``),
    the controller on ``model`` (``"plant"`` or ``"paper"``)."""

    robot: str
    controller: str
    method: str = "gd"
    iterations: int = 10
    tune_seeds: tuple[int, ...] = ()
    held_out_seeds: tuple[int, ...] = ()
    backend: str = "pybullet"
    model: str = "plant"

    @property
    def key(self) -> str:
        """The job's file name; it names the controller's model, so that gains tuned on another model are never
        taken for these."""
        return safe_key(f"tune__{self.robot}__{self.controller}__{self.model}")


@dataclasses.dataclass(frozen=True)
class TrainJob:
    """Train ``algo`` on ``base`` (``"none"``: pure RL) for ``robot`` as ``train`` says, on the plant ``backend``."""

    robot: str
    base: str
    algo: str
    train: TrainingSettings = TrainingSettings()
    backend: str = "pybullet"

    @property
    def key(self) -> str:
        return safe_key(f"train__{self.robot}__{self.algo}+{self.base}")


@dataclasses.dataclass(frozen=True)
class ReproduceJob:
    """The paper reproductions (``armbench reproduce all``) at ``budget`` (``"tiny"`` or ``"full"``)."""

    budget: str

    @property
    def key(self) -> str:
        return f"reproduce__{self.budget}"


@dataclasses.dataclass(frozen=True)
class Profile:
    """A study's settings (``profiles.yaml`` documents every field)."""

    name: str
    robots: tuple[str, ...]
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    seeds: int
    backend: str = "pybullet"
    control_dt: float = 0.01
    tuned: TuningSettings = TuningSettings()
    agents: tuple[Mapping[str, Any], ...] = ()
    train: TrainingSettings = TrainingSettings()
    trace_scenarios: tuple[str, ...] = ()
    reproduce: str = "none"

    def __post_init__(self) -> None:  # the blocks of profiles.yaml arrive as mappings
        object.__setattr__(self, "tuned", _settings(TuningSettings, self.tuned, "tuned"))
        object.__setattr__(self, "train", _settings(TrainingSettings, self.train, "train"))

    @property
    def eval_seeds(self) -> tuple[int, ...]:
        return tuple(STUDY_EVAL_SEED0 + i for i in range(self.seeds))

    @property
    def tune_seeds(self) -> tuple[int, ...]:
        return tuple(STUDY_TUNE_SEED0 + i for i in range(self.tuned.tune_seeds))

    @property
    def tune_held_out(self) -> tuple[int, ...]:
        return tuple(STUDY_TUNE_HELD_OUT0 + i for i in range(self.tuned.held_out_seeds))

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["agents"] = [dict(a) for a in self.agents]
        return out


@dataclasses.dataclass(frozen=True)
class Plan:
    """Everything a study runs: the profile (after overrides), its controllers, jobs and cells."""

    profile: Profile
    entries: tuple[Entry, ...]
    tune_jobs: tuple[TuneJob, ...]
    train_jobs: tuple[TrainJob, ...]
    reproduce_job: ReproduceJob | None
    cells: tuple[Cell, ...]
    reproduce_link: str | None = None

    def entries_of(self, kind: str) -> list[Entry]:
        return [e for e in self.entries if e.kind == kind]


def cell_key(robot: str, label: str, scenario: str, seed: int) -> str:
    """The key of the cell of ``robot`` × entry ``label`` × ``scenario`` × evaluation ``seed``."""
    return safe_key(f"{robot}__{label}__{scenario}__{seed}")


def safe_key(text: str) -> str:
    """``text`` with every character outside [A-Za-z0-9._+=-] replaced by ``-`` (a file name)."""
    return re.sub(r"[^A-Za-z0-9._+=-]", "-", text)


@functools.lru_cache(maxsize=1)
def _profiles() -> dict[str, dict[str, Any]]:
    import yaml

    data = yaml.safe_load(PROFILES_FILE.read_text(encoding="utf-8")) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{PROFILES_FILE}: expected a mapping profile name -> settings")
    return data


def profile_names() -> list[str]:
    return list(_profiles())


def load_profile(name: str) -> Profile:
    """Profile ``name`` of ``profiles.yaml`` (``ValueError`` listing the names if unknown)."""
    table = _profiles()
    if name not in table:
        raise ValueError(f"unknown profile {name!r}; accepted: {list(table)}")
    raw = dict(table[name])
    fields = {f.name for f in dataclasses.fields(Profile)} - {"name"}
    unknown = sorted(set(raw) - fields)
    if unknown:
        raise ValueError(f"{PROFILES_FILE}: profile {name!r}: unknown key(s) {unknown}; accepted: {sorted(fields)}")
    for k in ("robots", "scenarios", "controllers", "trace_scenarios"):
        raw[k] = tuple(raw.get(k) or ())
    raw["agents"] = tuple(dict(a) for a in raw.get("agents") or ())
    return Profile(name=name, **raw)


def _check_subset(what: str, given: Sequence[str], accepted: Sequence[str]) -> tuple[str, ...]:
    given = tuple(given)
    if not given:
        raise ValueError(f"{what}: give at least one; accepted: {list(accepted)}")
    bad = [g for g in given if g not in accepted]
    if bad:
        raise ValueError(f"unknown {what} {bad[0]!r}; accepted: {list(accepted)}")
    return tuple(dict.fromkeys(given))


def default_entries(profile: Profile) -> list[Entry]:
    """The profile's controllers: baselines, tuned versions, then its agents (residual and pure RL)."""
    from armbench.baselines import CONTROLLERS

    out = [_baseline_entry(label) for label in _check_subset("controller", profile.controllers,
                                                              [*CONTROLLERS, *(f"{n}@paper" for n in CONTROLLERS)])]
    tuned = _check_subset("tuned controller", profile.tuned.controllers, list(CONTROLLERS)) \
        if profile.tuned.controllers else ()
    out += [Entry(f"{n}:tuned", "tuned", n) for n in tuned]
    for spec in profile.agents:
        algo, b = str(spec.get("algo", "sac")), str(spec.get("base", "none"))
        if algo not in AGENT_ALGOS:
            raise ValueError(f"agent algo {algo!r} unknown; accepted: {list(AGENT_ALGOS)}")
        if algo.endswith(BATCHED_SUFFIX):
            from armbench.agents.vec_residual import BATCHED_BASES

            if b not in BATCHED_BASES:
                raise ValueError(f"agent {algo} trains on the batched env, whose bases are {list(BATCHED_BASES)}; "
                                 f"got base {b!r}")
        if b != "none" and b not in CONTROLLERS:
            raise ValueError(f"agent base {b!r} unknown; accepted: {list(CONTROLLERS)} or 'none'")
        out.append(Entry(algo, "rl", None, algo, model="none") if b == "none"
                   else Entry(f"{algo}+{b}", "residual", b, algo))
    return out


def _baseline_entry(label: str) -> Entry:
    """``NAME`` (the plant's model) or ``NAME@paper`` (the seed paper's model) as a baseline entry."""
    name, _, model = label.partition("@")
    return Entry(label, "baseline", name, model=model or "plant")


def agent_entries(runs: Sequence[str | Path]) -> list[tuple[str, Entry]]:
    """``(robot, entry)`` of each given agent run (``--agents``); ``ValueError`` for a path that is not a run."""
    from armbench.experiments.study.cells import describe_run

    out = []
    for run in runs:
        info = describe_run(run)
        algo, b = info["algo"], info["base"]
        entry = Entry(algo, "rl", None, algo, str(run), model="none") if b == "none" else \
            Entry(f"{algo}+{b}", "residual", b, algo, str(run), model=info["model"])
        out.append((info["robot"], entry))
    return out


def build_plan(
    profile: Profile | str,
    robots: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    seeds: int | None = None,
    agents: Sequence[str | Path] | None = None,
    reproduce: str | None = None,
) -> Plan:
    """The plan of ``profile`` narrowed by the command's options.

    :param robots: subset of the profile's robots. :param scenarios: any scenario names (``"a+b"`` joins).
    :param controllers: labels to keep (module docstring), among the profile's (and the ``agents`` runs').
    :param seeds: number of evaluation seeds (≥ 2: a confidence interval needs two).
    :param agents: agent run folders to evaluate instead of training the profile's agents.
    :param reproduce: ``"tiny"``, ``"full"``, ``"none"``, or the path of an existing ``armbench reproduce`` run.
    """
    from armbench.core.scenarios import scenario_names

    prof = load_profile(profile) if isinstance(profile, str) else profile
    if seeds is not None:
        if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 2:
            raise ValueError(f"seeds must be an integer >= 2 (a 95% confidence interval needs two), got {seeds!r}")
        prof = dataclasses.replace(prof, seeds=seeds)
    if prof.seeds < 2:
        raise ValueError(f"profile {prof.name!r}: seeds must be >= 2, got {prof.seeds}")
    prof = dataclasses.replace(prof, robots=_check_subset("robot", robots or prof.robots, list(ROBOTS)))
    for s in scenarios or prof.scenarios:
        scenario_names(s)  # ValueError naming the unknown part
    prof = dataclasses.replace(prof, scenarios=tuple(dict.fromkeys(scenarios or prof.scenarios)))
    if prof.backend not in ("pybullet", "analytic"):
        raise ValueError(f"backend must be 'pybullet' or 'analytic', got {prof.backend!r}")

    entries = default_entries(prof)
    per_robot: dict[str, list[Entry]] = {r: list(entries) for r in prof.robots}
    if agents:  # given runs replace the trained agents
        given = agent_entries(agents)
        for r in prof.robots:
            per_robot[r] = [e for e in per_robot[r] if e.kind not in ("residual", "rl")]
            per_robot[r] += [e for robot, e in given if robot == r]
        stray = sorted({robot for robot, _ in given} - set(prof.robots))
        if stray:
            raise ValueError(f"--agents: run(s) on robot(s) {stray}, not in the study's robots {list(prof.robots)}")
    if controllers:
        labels = list(dict.fromkeys(e.label for es in per_robot.values() for e in es))
        keep = _check_subset("controller", controllers, labels)
        per_robot = {r: [e for e in es if e.label in keep] for r, es in per_robot.items()}

    tune_jobs, train_jobs, cells = [], [], []
    for r in prof.robots:
        for e in per_robot[r]:
            if e.kind == "tuned":
                tune_jobs.append(tune_job(prof, r, e.name or "", e.model))
            elif e.kind in ("residual", "rl") and e.run is None:
                train_jobs.append(TrainJob(r, e.base, e.algo or "sac", prof.train, prof.backend))
            for sc in prof.scenarios:
                for i, s in enumerate(prof.eval_seeds):
                    cells.append(Cell(r, e, sc, s, i, trace=(i == 0 and sc in prof.trace_scenarios),
                                      backend=prof.backend, control_dt=prof.control_dt))
    all_entries = tuple(dict.fromkeys(e for es in per_robot.values() for e in es))
    _check_agent_seeds(prof, bool(train_jobs or any(e.kind in ("residual", "rl") for e in all_entries)))

    choice = prof.reproduce if reproduce is None else reproduce
    link = None
    job = None
    if choice in ("tiny", "full"):
        job = ReproduceJob(choice)
    elif choice not in ("none", "", None):
        path = Path(choice)
        if not path.is_dir() or not any((path / n / "report.md").is_file() for n in _reproduce_names()):
            raise ValueError(f"reproduce must be 'tiny', 'full', 'none' or a folder written by `armbench reproduce` "
                             f"(with <name>/report.md), got {choice!r}")
        link = str(path)
    return Plan(prof, all_entries, tuple(dict.fromkeys(tune_jobs)), tuple(dict.fromkeys(train_jobs)), job,
                tuple(cells), link)


def tune_job(prof: Profile, robot: str, controller: str, model: str = "plant") -> TuneJob:
    """The study's tuning job of ``controller`` on ``robot`` with the controller on ``model``: the profile's
    method (spsa on the plant for a controller without a torch law), iterations and seeds."""
    from armbench.baselines.tuning import TORCH_LAWS

    method = prof.tuned.method if controller in TORCH_LAWS else "spsa"
    return TuneJob(robot, controller, method, prof.tuned.iterations, prof.tune_seeds, prof.tune_held_out,
                   prof.backend, model)


def _reproduce_names() -> tuple[str, ...]:
    from armbench.experiments.reproduce import NAMES

    return NAMES


def _check_agent_seeds(prof: Profile, has_agents: bool) -> None:
    """The evaluation seeds must not be seeds the agents package evaluates (or trains) on."""
    if not has_agents:
        return
    clash = sorted(set(prof.eval_seeds) & set(AGENT_EVAL_SEEDS))
    if clash:
        raise ValueError(f"study evaluation seeds {clash} are also the agents' AGENT_EVAL_SEEDS; move "
                         "STUDY_EVAL_SEED0")
    if min(prof.eval_seeds) < TRAIN_SEED_END:
        raise ValueError(f"study evaluation seeds start at {min(prof.eval_seeds)}, inside the agents' training "
                         f"seeds [0, {TRAIN_SEED_END}); move STUDY_EVAL_SEED0")


def tuning_scenario(robot: str) -> Any:
    """The :class:`~armbench.baselines.tuning.TuningTask` of the study on ``robot``: the robot's default task
    (3 s at 1 ms), the time-only disturbances of the study's ``constant`` and ``noise40`` scenarios, and (PUMA,
    whose constants have published tolerances) the plant's constants drawn within tolerance per seed."""
    from armbench.baselines.tuning import TuningTask
    from armbench.core.scenarios import EPISODE_SECONDS, PHYSICS_DT
    from armbench.envs.scenarios import scenario_disturbances

    dists = [d for s in TUNING_SCENARIOS for d in scenario_disturbances(robot, s)]
    return TuningTask(f"study-{robot}", robot, episode_seconds=EPISODE_SECONDS, dt=PHYSICS_DT,
                      disturbances=tuple(dists), plant_uncertainty=(robot == "puma560"),
                      description=f"the study's {robot} task with {' + '.join(TUNING_SCENARIOS)}"
                                  + (" + plant constants within tolerance" if robot == "puma560" else ""),
                      **_standard_task(robot))


def _standard_task(robot: str) -> dict[str, Any]:
    """The robot's standard task (:mod:`armbench.core.robots`) in the tuning task's terms."""
    spec = robot_spec(robot)
    return dict(reference=spec.reference, q_start=spec.q_home, q_final=spec.q_final,
                move_seconds=spec.move_seconds)


__all__ = ["KINDS", "PROFILES_FILE", "TUNING_SCENARIOS", "Cell", "Entry", "Plan", "Profile", "ReproduceJob",
           "TrainJob", "TrainingSettings", "TuneJob", "TuningSettings", "agent_entries", "build_plan", "cell_key",
           "default_entries", "load_profile", "profile_names", "safe_key", "tune_job", "tuning_scenario"]
