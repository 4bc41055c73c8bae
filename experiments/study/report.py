"""The study's outputs from its rows: results.csv, report.md, best.json and the summary the command prints.

Everything here reads rows (one per cell: robot × controller × scenario × seed; :data:`~.cells.COLUMNS`), so a
report can be rebuilt from a results.csv alone (:func:`report_from_csv`); the run folder's ``jobs/`` and
``plan.json`` add the tuning costs, the agents' runs and the set-up when they exist.

Tables: one per robot × scenario, controllers × metrics, each cell ``mean ± h`` with h the half-width of the 95%
t interval over the seeds (:func:`~.statistics.mean_ci`); the lowest mean of each column among the controllers
that did not diverge in that scenario is **bold** (lower is better for every metric shown). Angles in mrad in
the tables (rad in results.csv).

Best controller per robot (:func:`best_per_robot`): among the controllers that ran every scenario of the study and
never diverged, the lowest mean over scenarios of the scenario's mean rms_overall (each scenario weighs the
same). Ties: the first in label order.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.agents.config import DEFAULT_BATCHED_TRAIN_SCENARIO
from armbench.core.files import read_json, write_json_atomically
from armbench.experiments.study.cells import COLUMNS, ID_COLUMNS
from armbench.experiments.study.plan import BATCHED_ARMS, BATCHED_SUFFIX
from armbench.experiments.study.statistics import ALPHA, PairedResult, mean_ci, paired_test, with_holm

#: the metrics of the report's tables: (column, header, factor to the displayed unit)
TABLE_METRICS: tuple[tuple[str, str, float], ...] = (
    ("rms_overall", "RMS e (mrad)", 1e3),
    ("rms_tracking", "RMS e, t ≥ 1 s (mrad)", 1e3),
    ("max_abs", "max \\|e\\| (mrad)", 1e3),
    ("steady_state_abs", "\\|e_ss\\| (mrad)", 1e3),
    ("itae", "ITAE (rad·s²)", 1.0),
    ("effort", "effort (N²m²s)", 1.0),
    ("chattering_rate", "chattering (N·m/s)", 1.0),
    ("peak_torque_ratio", "peak τ/τmax", 1.0),
    ("dob_rms", "DOB RMS (N·m)", 1.0),
)
_INT_COLUMNS = ("seed", "seed_index", "steps")
_STR_COLUMNS = ("robot", "controller", "kind", "base", "model", "algo", "scenario")


# ------------------------------------------------------------------------------------------------- rows, csv
#: metric columns every cell row has (besides the identifiers): a row without one of them is not a finished cell
REQUIRED_METRICS = ("rms_overall", "max_abs", "steady_state_abs", "itae", "effort", "chattering_rate",
                    "chattering_hf_fraction", "peak_torque_ratio", "diverged", "steps", "wall_s")


def _warn(text: str) -> None:
    import sys

    print(f"warning: {text}", file=sys.stderr, flush=True)


def _read_json_or_none(path: Path, what: str) -> Any:
    """The JSON value of ``path``, or ``None`` (with a one-line warning) if it cannot be read or parsed."""
    try:
        return read_json(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        _warn(f"{path}: {what} unreadable ({type(exc).__name__}), ignored")
        return None


def read_cell(path: str | Path, key: str | None = None) -> dict[str, Any]:
    """The row of the cell file ``path`` once validated; ``ValueError`` saying what is wrong otherwise.

    Valid: JSON whose ``row`` holds the identifiers (strings; ``seed``, ``seed_index`` integers), the
    :data:`REQUIRED_METRICS`, ``diverged`` a bool, every other value a finite number (not a bool); with ``key``,
    the row's own key (robot, controller, scenario, seed) must be ``key`` (a file holding another cell's row
    would duplicate it).
    """
    from armbench.experiments.study.plan import safe_key

    path = Path(path)
    try:
        data = read_json(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        why = str(exc).splitlines()[0][:80] if str(exc) else ""
        raise ValueError(f"not readable JSON ({type(exc).__name__}: {why})") from None
    row = data.get("row") if isinstance(data, dict) else None
    if not isinstance(row, dict):
        raise ValueError("no 'row' object")
    missing = [c for c in (*ID_COLUMNS, *REQUIRED_METRICS) if c not in row]
    if missing:
        raise ValueError(f"missing {missing}")
    for k, v in row.items():
        if k in _STR_COLUMNS:
            ok = isinstance(v, str) and (bool(v) or k == "algo")
        elif k == "diverged":
            ok = isinstance(v, bool)
        elif k in _INT_COLUMNS:
            ok = isinstance(v, int) and not isinstance(v, bool) and v >= 0
        else:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok:
            raise ValueError(f"{k} = {v!r} is not a valid value")
    if key is not None and safe_key(f"{row['robot']}__{row['controller']}__{row['scenario']}__{row['seed']}") != key:
        raise ValueError(f"it holds the row of another cell ({row['robot']}, {row['controller']}, {row['scenario']}, "
                         f"{row['seed']})")
    return row


def load_rows(out: str | Path, keys: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The rows of the finished cells in ``out/cells`` (only ``keys`` if given, in that order; else sorted by
    identifiers). A cell file that does not validate (:func:`read_cell`) is left out with a one-line warning (a
    rerun of the study recomputes it)."""
    folder = Path(out) / "cells"
    paths = [folder / f"{k}.json" for k in dict.fromkeys(keys)] if keys is not None else \
        sorted(folder.glob("*.json"))
    rows = []
    for p in paths:
        if not p.is_file():
            continue
        try:
            rows.append(read_cell(p, p.stem))
        except ValueError as exc:
            _warn(f"{p}: not a valid cell file ({exc}); left out (a rerun recomputes it)")
    if keys is not None:  # the plan's order: robots, controllers, scenarios, seeds as the profile lists them
        return rows
    return sorted(rows, key=lambda r: (r["robot"], r["scenario"], r["controller"], r["seed"]))


def columns_of(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The csv header: identifiers, then the metric columns in :data:`COLUMNS` order (per-joint ones expanded)."""
    present = set().union(*(r.keys() for r in rows)) if rows else set()
    out = list(ID_COLUMNS)
    for name in COLUMNS:
        if name.endswith("_jK"):
            stem = name[:-1]
            out += sorted((c for c in present if c.startswith(stem) and c[len(stem):].isdigit()),
                          key=lambda c: int(c[len(stem):]))
        elif name in present:
            out.append(name)
    return out


def write_results_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """results.csv (atomically): one row per cell, every metric; an empty field = not measured for that cell."""
    from armbench.core.files import write_text_atomically

    cols = columns_of(rows)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="raise", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: _csv_value(r.get(c)) for c in cols})
    write_text_atomically(Path(path), buf.getvalue())
    return Path(path)


def _csv_value(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return v


def _models_line(rows: Sequence[Mapping[str, Any]]) -> str:
    """Which model the rows' controllers were handed, in one sentence."""
    paper = sorted({r["controller"] for r in rows if r.get("model") == "paper"})
    plant = sorted({r["controller"] for r in rows if r.get("model") == "plant"})
    text = ("every model-based controller and agent base is handed the plant's own nominal model (the URDF model "
            "on PyBullet: `plant`)" if plant else "")
    if paper:
        text += ("; " if text else "") + "these are handed the seed paper's closed-form model instead (`paper`, a " \
            "deliberate model mismatch): " + ", ".join(f"`{c}`" for c in paper)
    return (text or "none (no model-based controller)") + "."


def read_results_csv(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a results.csv, typed (ints, floats, ``diverged`` as bool; empty fields dropped). A results.csv
    written before the controller model was recorded has no ``model`` column: its model-based rows used the
    seed paper's model (``"paper"``)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no results file at {str(path)!r}")
    rows = []
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ID_COLUMNS + ("rms_overall", "diverged")
                   if c not in (reader.fieldnames or []) and c != "model"]
        if missing:
            raise ValueError(f"{path}: not a study results.csv, missing column(s) {missing}")
        for raw in reader:
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if v == "" or v is None:
                    continue
                if k in _STR_COLUMNS:
                    row[k] = v
                elif k in _INT_COLUMNS:
                    row[k] = int(v)
                elif k == "diverged":
                    if v not in ("True", "False"):
                        raise ValueError(f"{path}: diverged must be True or False, got {v!r}")
                    row[k] = v == "True"
                else:
                    row[k] = float(v)
            row.setdefault("model", "none" if row.get("kind") == "rl" else "paper")
            rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no rows")
    return rows


# ------------------------------------------------------------------------------------------------ aggregation
def group(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str, str], list[Mapping[str, Any]]]:
    """Rows by (robot, scenario, controller), each list sorted by seed."""
    out: dict[tuple[str, str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        out[(r["robot"], r["scenario"], r["controller"])].append(r)
    return {k: sorted(v, key=lambda r: r["seed"]) for k, v in out.items()}


def stat(rows: Sequence[Mapping[str, Any]], metric: str) -> tuple[float, float] | None:
    """(mean, CI half-width) of ``metric`` over ``rows`` (None if not measured; a single seed: half-width nan)."""
    vals = [r[metric] for r in rows if metric in r]
    if not vals:
        return None
    if len(vals) == 1:
        return float(vals[0]), math.nan
    return mean_ci(vals)


def order_of(rows: Sequence[Mapping[str, Any]], key: str) -> list[str]:
    """Values of ``key`` in first-appearance order of the study's conventional ordering (kinds, then labels)."""
    if key == "controller":
        kinds = {"baseline": 0, "tuned": 1, "residual": 2, "rl": 3}
        first: dict[str, tuple[int, int]] = {}
        for i, r in enumerate(rows):
            first.setdefault(r["controller"], (kinds.get(r.get("kind", ""), 9), i))
        return sorted(first, key=lambda c: first[c])
    return list(dict.fromkeys(r[key] for r in rows))


def best_per_robot(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The best controller of each robot by the module's rule: ``{robot: {"controller", "kind", "base", "algo",
    "score"}}`` (score: mean over scenarios of the mean rms_overall, rad)."""
    g = group(rows)
    out: dict[str, dict[str, Any]] = {}
    for robot in order_of(rows, "robot"):
        rrows = [r for r in rows if r["robot"] == robot]
        scenarios = order_of(rrows, "scenario")
        best: tuple[float, str] | None = None
        for c in order_of(rrows, "controller"):
            cells = [g.get((robot, s, c), []) for s in scenarios]
            if any(not x for x in cells) or any(r["diverged"] for x in cells for r in x):
                continue
            score = float(np.mean([np.mean([r["rms_overall"] for r in x]) for x in cells]))
            if best is None or score < best[0]:
                best = (score, c)
        if best is not None:
            one = next(r for r in rrows if r["controller"] == best[1])
            out[robot] = {"controller": best[1], "kind": one.get("kind", "baseline"), "base": one.get("base", "none"),
                          "algo": one.get("algo", ""), "model": one.get("model", "paper"), "score": best[0]}
    return out


def paired_comparisons(rows: Sequence[Mapping[str, Any]], metric: str = "rms_overall",
                       ) -> list[tuple[str, str, str, str, PairedResult]]:
    """``(robot, a, b, scenario, result)`` for every residual agent against its base and every tuned controller
    against its default gains, on the seeds both ran; Holm over the scenarios of each (robot, a, b)."""
    g = group(rows)
    out = []
    for robot in order_of(rows, "robot"):
        rrows = [r for r in rows if r["robot"] == robot]
        labels = set(order_of(rrows, "controller"))
        pairs = []
        for c in order_of(rrows, "controller"):
            one = next(r for r in rrows if r["controller"] == c)
            if one.get("kind") in ("residual", "tuned") and one.get("base") in labels:
                pairs.append((c, one["base"]))
        for a, b in pairs:
            family = []
            for s in order_of(rrows, "scenario"):
                ra = {r["seed"]: r[metric] for r in g.get((robot, s, a), []) if metric in r}
                rb = {r["seed"]: r[metric] for r in g.get((robot, s, b), []) if metric in r}
                seeds = sorted(set(ra) & set(rb))
                if len(seeds) >= 2:
                    family.append((s, paired_test([ra[k] for k in seeds], [rb[k] for k in seeds])))
            adjusted = with_holm([res for _, res in family])
            out += [(robot, a, b, s, res) for (s, _), res in zip(family, adjusted, strict=True)]
    return out


# ----------------------------------------------------------------------------------------------- formatting
def fmt(x: float, digits: int = 3) -> str:
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def fmt_ci(mean: float, half: float) -> str:
    return fmt(mean) if not math.isfinite(half) else f"{fmt(mean)} ± {fmt(half, 2)}"


def _md_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def scenario_table(rows: Sequence[Mapping[str, Any]], robot: str, scenario: str) -> str:
    """The markdown table of one robot × scenario (module docstring)."""
    g = group(rows)
    rrows = [r for r in rows if r["robot"] == robot and r["scenario"] == scenario]
    ctrls = order_of(rrows, "controller")
    metrics = [m for m in TABLE_METRICS if any(m[0] in r for r in rrows)]
    stats = {(c, m[0]): stat(g[(robot, scenario, c)], m[0]) for c in ctrls for m in metrics}
    stable = [c for c in ctrls if not any(r["diverged"] for r in g[(robot, scenario, c)])]
    best = {}
    for m, _, _ in metrics:  # a diverged episode is short: its sums (ITAE, effort) are small, so it can't be best
        means = [(stats[(c, m)][0], c) for c in stable if stats[(c, m)] is not None]
        best[m] = min(means)[1] if means else None
    body = []
    for c in ctrls:
        cells = g[(robot, scenario, c)]
        n_div = sum(r["diverged"] for r in cells)
        kind = cells[0].get("kind", "")
        name = f"{c} ({kind})" + (f" — diverged {n_div}/{len(cells)}" if n_div else "")
        row = [name, str(len(cells))]
        for m, _, factor in metrics:
            s = stats[(c, m)]
            text = "—" if s is None else fmt_ci(s[0] * factor, s[1] * factor)
            row.append(f"**{text}**" if best[m] == c else text)
        body.append(row)
    return _md_table(["controller", "seeds", *(h for _, h, _ in metrics)], body)


def summary_table(rows: Sequence[Mapping[str, Any]], robot: str, markdown: bool = True) -> str:
    """Controllers × scenarios of the mean rms_overall (mrad) of ``robot``; the best of each scenario marked
    (bold in markdown, ``*`` in plain text); diverged cells marked ``!``."""
    g = group(rows)
    rrows = [r for r in rows if r["robot"] == robot]
    scen, ctrls = order_of(rrows, "scenario"), order_of(rrows, "controller")
    means = {(c, s): float(np.mean([r["rms_overall"] for r in g[(robot, s, c)]])) * 1e3
             for c in ctrls for s in scen if (robot, s, c) in g}
    stable = {(c, s) for (c, s) in means if not any(r["diverged"] for r in g[(robot, s, c)])}
    best = {s: min(((means[k], k[0]) for k in stable if k[1] == s), default=(0.0, None))[1] for s in scen}
    body = []
    for c in ctrls:
        row = [c]
        for s in scen:
            if (c, s) not in means:
                row.append("—")
                continue
            text = fmt(means[(c, s)])
            if any(r["diverged"] for r in g[(robot, s, c)]):
                text += "!"
            if best[s] == c:
                text = f"**{text}**" if markdown else f"{text}*"
            row.append(text)
        body.append(row)
    if markdown:
        return _md_table([f"{robot}: RMS e (mrad)", *scen], body)
    header = [f"{robot} RMS e (mrad)", *scen]
    widths = [max(len(x) for x in col) for col in zip(header, *body, strict=True)]
    lines = ["  ".join(x.ljust(w) for x, w in zip(header, widths, strict=True))]
    lines += ["  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)) for row in body]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------ best.json
def best_json(rows: Sequence[Mapping[str, Any]], out: str | Path) -> dict[str, dict[str, Any]]:
    """``{robot: {"controller", "label", "kind", "gains", "run", "base", "model", "score_rms_rad"}}`` for the HDL
    exporter (``controller``: the law's name; ``model``: the model it was handed, plant or paper): a baseline's
    default gains, a tuned controller's full gains (defaults + tuned, from ``out/jobs``), an agent's
    run folder (and its base's default gains)."""
    from armbench.baselines import default_gains
    from armbench.experiments.study.plan import TuneJob

    out = Path(out)
    result: dict[str, dict[str, Any]] = {}
    for robot, b in best_per_robot(rows).items():
        kind, label, base = b["kind"], b["controller"], b.get("base", "none")
        gains: dict[str, Any] = {}
        run = None
        if kind == "baseline":
            gains = default_gains(robot, base)
        elif kind == "tuned":
            job = out / "jobs" / f"{TuneJob(robot, base, model=b['model']).key}.json"
            data = _read_json_or_none(job, "tuning result") if job.is_file() else None
            tuned = data.get("gains") if isinstance(data, dict) else None
            if not isinstance(tuned, dict):
                raise ValueError(f"best controller of {robot} is {label!r} but its tuning result {job} is missing")
            gains = {**default_gains(robot, base), **tuned}
        else:
            gains = default_gains(robot, base) if base != "none" else {}
            run = _agent_run(out, robot, label, rows)
        result[robot] = {"controller": base if kind in ("tuned", "baseline") else label, "label": label,
                         "kind": kind, "base": base, "model": b["model"], "gains": gains, "run": run,
                         "score_rms_rad": b["score"]}
    return result


def _agent_run(out: Path, robot: str, label: str, rows: Sequence[Mapping[str, Any]]) -> str | None:
    """The run folder of an agent: from a cell of it (``cells/*.json`` keep their run)."""
    from armbench.experiments.study.plan import cell_key

    for r in rows:
        if r["robot"] == robot and r["controller"] == label:
            key = cell_key(robot, label, r["scenario"], r["seed"])
            p = out / "cells" / f"{key}.json"
            data = _read_json_or_none(p, "cell file") if p.is_file() else None
            if isinstance(data, dict) and isinstance(data.get("run"), str):
                return data["run"]
    return None


# ---------------------------------------------------------------------------------------------------- report
def _jobs(out: Path, prefix: str) -> list[dict[str, Any]]:
    """The results of the finished jobs whose key starts with ``prefix`` (an unreadable file: skipped, warned)."""
    if not (out / "jobs").is_dir():
        return []
    found = [_read_json_or_none(p, "job result") for p in sorted((out / "jobs").glob(f"{prefix}__*.json"))]
    return [d for d in found if isinstance(d, dict)]


def build_report(rows: Sequence[Mapping[str, Any]], out: str | Path, plots: Mapping[str, str] | None = None,
                 command: str | None = None, seconds: float | None = None) -> str:
    """report.md's markdown (module docstring)."""
    out = Path(out)
    plan = _read_json_or_none(out / "plan.json", "plan") if (out / "plan.json").is_file() else None
    plan = plan if isinstance(plan, dict) else None
    robots, scenarios = order_of(rows, "robot"), order_of(rows, "scenario")
    seeds = sorted({r["seed"] for r in rows})
    parts = ["# armbench study: classical versus learned control", ""]
    if command:
        parts += [f"Command: `{command}`", ""]
    log = _read_json_or_none(out / "invocations.json", "invocation log") \
        if (out / "invocations.json").is_file() else []
    log = [x for x in log if isinstance(x, dict)] if isinstance(log, list) else []
    worked = [x for x in log if x.get("cells_run") or x.get("jobs_run")]
    if worked:
        parts += [f"Wall time: {sum(x['seconds'] for x in worked) / 60:.1f} min over {len(worked)} invocation(s) that "
                  "ran cells or jobs (" + "; ".join(f"{x['seconds'] / 60:.1f} min for {x['cells_run']} cells and "
                                                     f"{x['jobs_run']} jobs, ended {x['finished_utc']}"
                                                     for x in worked) + ").", ""]
    elif seconds:
        parts += [f"Wall time: {seconds / 60:.1f} min.", ""]
    prof = (plan or {}).get("profile", {})
    parts += [
        "## Set-up", "",
        f"- Robots: {', '.join(robots)}; scenarios ({len(scenarios)}): {', '.join(scenarios)} "
        "(`armbench.core.scenarios` documents each); plant: " + str(prof.get("backend", "see results.csv")) +
        ", 3 s episodes sampled at 1 ms.",
        f"- Evaluation seeds: {seeds[0]}…{seeds[-1]} ({len(set(r['seed_index'] for r in rows))} per cell), the same "
        "for every controller of a scenario (paired comparisons); disjoint from the tuning seeds (200000…), the "
        "tuner's held-out seeds (300000…) and the agents' training and AGENT_EVAL_SEEDS.",
        "- Baselines run as the env's sub-step controller at every 1 ms physics step with the default gains of "
        "`baselines/gains.yaml`; `NAME:tuned` = the same law with gains tuned by the study (below); `ALGO+BASE` = a "
        "residual agent whose action adds a torque to BASE's (docs/agents.md: its residual modes); `ALGO` alone = "
        "pure RL.",
        "- Controller models (the `model` column of results.csv): " + _models_line(rows),
    ]
    train = prof.get("train") or {}
    if any(r.get("kind") in ("residual", "rl") for r in rows):
        scenario = str(train.get("scenario", "realistic"))
        what = (f"the scenario mixture `{scenario}` (each training episode one part, drawn from its seed)"
                if "|" in scenario else f"the scenario `{scenario}` only")
        batched = sorted({str(r.get("algo")) for r in rows if str(r.get("algo", "")).endswith(BATCHED_SUFFIX)})
        if batched:
            what += (f" (`{'`, `'.join(batched)}`: PPO on {BATCHED_ARMS} arms of the native batched env, the analytic "
                     f"URDF plant, on `{DEFAULT_BATCHED_TRAIN_SCENARIO}` with the log-relative reward; evaluated "
                     f"here on the study's plant, a sim-to-sim transfer)")
        parts.append(f"- Agents are trained on {what} and evaluated on every scenario: the others are a "
                     "generalisation test for them (the classical controllers are not trained at all). Each is "
                     "evaluated as its training selected it (`best_model.zip`: the best paired score against its "
                     "base on the selection seeds 90000–90009 among the models not worse than the base on nominal; "
                     "the untrained model, exactly the base, when none was better).")
    parts += ["- Table cells: mean ± half-width of the 95% t interval over the seeds; **bold**: lowest mean of the "
              "column among the controllers that never diverged in the scenario (lower is better everywhere). "
              "Metric definitions and units: `armbench.core.metrics` "
              "and docs/study.md. DOB RMS: dob-ismc's observer estimate against the true disturbance "
              "τ_applied − τ, only in scenarios whose disturbances are all joint torques.", ""]

    best = best_per_robot(rows)
    parts += ["## Best controller per robot", "",
              "Rule: among the controllers that ran every scenario and never diverged, the lowest mean over the "
              "scenarios of the mean RMS error (each scenario weighs the same). `best.json` records it for "
              "`armbench export-hdl --controller best:STUDY_DIR`.", ""]
    for robot in robots:
        b = best.get(robot)
        parts.append(f"- **{robot}**: " + (f"`{b['controller']}` ({b['kind']}), mean RMS {b['score'] * 1e3:.3g} mrad"
                                            if b else "none qualifies (every controller diverged somewhere)"))
    parts += ["", "## Summary: mean RMS tracking error (mrad)", "",
              "Bold: best of the scenario; `!`: at least one seed diverged.", ""]
    for robot in robots:
        parts += [summary_table(rows, robot), ""]

    for robot in robots:
        parts += [f"## {robot}", ""]
        for key in ("rms", "scatter", "tracking", "dob"):
            name = (plots or {}).get(f"{key}_{robot}")
            if name:
                parts.append(f"![{key} {robot}]({name})")
        parts.append("")
        for s in scenarios:
            if any(r["robot"] == robot and r["scenario"] == s for r in rows):
                parts += [f"### {robot} — {s}", "", scenario_table(rows, robot, s), ""]

    comps = paired_comparisons(rows)
    parts += ["## Paired comparisons (RMS error, same seeds)", "",
              "Each tuned controller against its default gains and each residual agent against its base, per "
              "scenario, on the seeds both ran. Δ = mean of (A − B) over the seeds ± its 95% CI (mrad); relative "
              "Δ against B's mean. p(t): paired t-test (the primary test), p(W): Wilcoxon signed-rank (exact; with "
              "n seeds its smallest two-sided p is 2/2ⁿ, 0.0625 for n = 5, so it cannot reject with few seeds); "
              f"p(Holm): the t-test's p after Holm's correction over the scenarios of each pair. Significant: "
              f"p(Holm) < {ALPHA}. A scenario without random draws gives the same episode on every seed: its "
              "difference is exact, there is nothing to test (\"deterministic\", outside the Holm family).", ""]
    if comps:
        body = []
        for robot, a, b, s, res in comps:
            if res.deterministic:
                verdict = ("A lower" if res.diff < 0 else "A higher" if res.diff > 0 else "equal") + \
                    " (deterministic: no test)"
            elif res.significant():
                verdict = "A better" if res.diff < 0 else "A worse"
            else:
                verdict = "no significant difference"

            def p(x: float) -> str:
                return "—" if math.isnan(x) else f"{x:.3g}"

            body.append([robot, a, b, s, str(res.n), fmt(res.mean_a * 1e3), fmt(res.mean_b * 1e3),
                         fmt_ci(res.diff * 1e3, res.diff_ci * 1e3), f"{100 * res.relative:+.1f}%", p(res.p_t),
                         p(res.p_wilcoxon), p(res.p_holm), verdict])
        parts += [_md_table(["robot", "A", "B", "scenario", "n", "A (mrad)", "B (mrad)", "Δ (mrad)", "rel.", "p(t)",
                             "p(W)", "p(Holm)", "verdict"], body), ""]
    else:
        parts += ["No tuned or residual controller with its base in this study.", ""]

    tunes = _jobs(out, "tune")
    if tunes:
        parts += ["## Gain tuning", "",
                  "Each tuned controller was tuned by `armbench.baselines.tuning.tune` on the study's tuning scenario "
                  "(the robot's task with the time-only disturbances of `constant` and `noise40`, PUMA also with "
                  "its plant constants drawn within tolerance) on tuning seeds disjoint from the evaluation seeds. "
                  "Costs J (the tuner's ITAE + RMS + effort + chattering) of the exact controller on the "
                  f"{tunes[0].get('eval_plant', 'analytic')} plant:", ""]
        body = [[t["robot"], t["controller"], t["method"], str(t["iterations"]), str(len(t["tune_seeds"])),
                 _fmt_gains(t["seed_gains"]), _fmt_gains(t["gains"]), fmt(t["cost"]["seed/tune"]),
                 fmt(t["cost"]["tuned/tune"]), fmt(t["cost"]["seed/held_out"]), fmt(t["cost"]["tuned/held_out"]),
                 f"{t['wall_s']:.0f}"] for t in tunes]
        parts += [_md_table(["robot", "controller", "method", "iter.", "seeds", "default gains", "tuned gains",
                             "J default (tune)", "J tuned (tune)", "J default (held-out)", "J tuned (held-out)",
                             "wall s"], body), ""]
    trains = _jobs(out, "train")
    if trains:
        parts += ["## Agents", ""]
        body = [[t["robot"], f"{t['algo']}+{t['base']}" if t["base"] != "none" else t["algo"], t["scenario"],
                 str(t["timesteps"]), f"`{t['run']}`", f"{t['wall_s']:.0f}"] for t in trains]
        parts += [_md_table(["robot", "agent", "trained on", "timesteps", "run", "wall s"], body), ""]
    given = [e for e in (plan or {}).get("entries", []) if e.get("run")]
    if given:
        parts += ["## Agents given with --agents", ""]
        parts += [f"- `{e['label']}`: `{e['run']}`" for e in given] + [""]
    parts += _reproductions(out, plan)
    return "\n".join(parts).rstrip() + "\n"


def _fmt_gains(g: Mapping[str, Any]) -> str:
    def one(v: Any) -> str:
        return fmt(v, 4) if isinstance(v, (int, float)) else "[" + ", ".join(fmt(x, 3) for x in v) + "]"

    return ", ".join(f"{k} {one(v)}" for k, v in g.items())


def _reproductions(out: Path, plan: Mapping[str, Any] | None) -> list[str]:
    """The paper reproductions' reports, their headings shifted under one section."""
    job = next(iter(_jobs(out, "reproduce")), None)
    link = (plan or {}).get("reproduce_link")
    root = Path(job["root"]) if job else (Path(link) if link else None)
    if root is None:
        return []
    from armbench.experiments.reproduce import NAMES

    parts = ["## Paper reproductions", "",
             f"From `{root}`" + (f" ({job['budget']} budget, run by this study)" if job else " (linked run)") + ".", ""]
    for name in NAMES:
        path = root / name / "report.md"
        if not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        rel = path.parent.resolve()
        for line in text.splitlines():
            if line.startswith("#"):  # one level down, under "## Paper reproductions"
                line = "#" + line
            line = line.replace("](", f"]({rel}/") if "](" in line and "](http" not in line else line
            parts.append(line)
        parts.append("")
    return parts


def write_outputs(rows: Sequence[Mapping[str, Any]], out: str | Path, command: str | None = None,
                  seconds: float | None = None, plots: bool = True) -> dict[str, Path]:
    """Write results.csv, the plots, report.md and best.json into ``out``; returns their paths by name."""
    out = Path(out)
    if not rows:
        raise ValueError(f"no finished cells in {out}: nothing to report")
    paths = {"results": write_results_csv(rows, out / "results.csv")}
    drawn: dict[str, str] = {}
    if plots:
        from armbench.experiments.study.plots import draw_all

        drawn = draw_all(rows, out)
        paths.update({k: out / v for k, v in drawn.items()})
    from armbench.core.files import write_text_atomically

    report = build_report(rows, out, drawn, command, seconds)
    write_text_atomically(out / "report.md", report)
    paths["report"] = out / "report.md"
    paths["best"] = write_json_atomically(out / "best.json", best_json(rows, out))
    return paths


def report_from_csv(csv_path: str | Path, out: str | Path, plots: bool = True) -> dict[str, Path]:
    """Rebuild report.md, best.json and the plots in ``out`` from a results.csv (e.g. a fixture)."""
    rows = read_results_csv(csv_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = write_outputs(rows, out, plots=plots)
    return paths


__all__ = ["REQUIRED_METRICS", "TABLE_METRICS", "best_json", "best_per_robot", "build_report", "columns_of", "group",
           "load_rows", "paired_comparisons", "read_cell", "read_results_csv", "report_from_csv", "scenario_table",
           "stat", "summary_table", "write_outputs", "write_results_csv"]
