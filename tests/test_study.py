"""The study (armbench.experiments.study): end to end through Ray, resume, report from a fixture CSV, statistics,
bad input, tuned and agent cells."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from armbench.experiments.study import build_plan, load_profile, run_study
from armbench.experiments.study import runner as study_runner
from armbench.experiments.study.report import read_results_csv, report_from_csv
from armbench.experiments.study.statistics import holm, mean_ci, paired_test, with_holm
from scipy import stats

FIXTURE = Path(__file__).parent / "fixtures" / "study_results.csv"


def _profile(**changes):
    """The quick profile without tuning, agents or reproductions (each test adds what it exercises)."""
    return dataclasses.replace(load_profile("quick"), **{"tuned": {}, "agents": (), "reproduce": "none", **changes})


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _direct_rms(robot: str, controller: str, scenario: str, seed: int, **gains) -> float:
    """The cell recomputed outside the study."""
    from armbench.baselines import attach_controller, make_controller
    from armbench.core.episodes import record_episode
    from armbench.core.metrics import summarize
    from armbench.envs.scenarios import make_scenario_env

    env = make_scenario_env(robot, scenario, backend="pybullet", control_dt=0.01)
    attach_controller(make_controller(controller, env.unwrapped.controller_model(), **gains), env)
    rec = record_episode(env, None, seed=seed)
    env.close()
    return float(summarize(rec.t, rec.e, rec.tau)["rms_overall"])


def test_two_cell_study_through_ray(tmp_path):
    out = tmp_path / "study"
    res = run_study(_profile(), out, robots=["prob"], controllers=["dob-ismc"], scenarios=["time-varying"], seeds=2,
                    executor="ray", num_cpus=1, progress=False)
    assert res.run.cells_run == 2 and not res.run.failures
    rows = _csv_rows(out / "results.csv")
    assert [(r["controller"], r["scenario"], int(r["seed"])) for r in rows] == [
        ("dob-ismc", "time-varying", 100000), ("dob-ismc", "time-varying", 100001)]
    # the csv holds the cells' numbers, and they are the episode's (recomputed outside Ray)
    rms = [float(r["rms_overall"]) for r in rows]
    cells = sorted((out / "cells").glob("*.json"))
    assert [json.loads(p.read_text())["row"]["rms_overall"] for p in cells] == rms
    assert rms[0] == pytest.approx(_direct_rms("prob", "dob-ismc", "time-varying", 100000), rel=1e-9)
    assert all(r["dob_rms"] != "" and float(r["dob_rms"]) > 0 for r in rows)  # torque-only scenario: DOB measured
    # the report shows the mean ± CI of those numbers, the summary the mean, best.json the controller
    mean, half = mean_ci(rms)
    report = (out / "report.md").read_text()
    assert f"{mean * 1e3:.3g} ± {half * 1e3:.2g}" in report
    assert "### prob — time-varying" in report and "Best controller per robot" in report
    assert f"{mean * 1e3:.3g}*" in res.summary_text()
    best = json.loads((out / "best.json").read_text())
    assert best["prob"]["controller"] == "dob-ismc" and best["prob"]["gains"]["c"] == 8.0
    for name in ("rms_prob.png", "scatter_prob.png", "tracking_prob.png", "dob_prob.png"):
        assert (out / name).stat().st_size > 5000, name
        assert f"]({name})" in report
    trace = np.load(out / "traces" / "prob__dob-ismc__time-varying__100000.npz")
    assert trace["d_hat"].shape == trace["tau"].shape == (3000, 6)


def test_resume_skips_finished_cells(tmp_path, monkeypatch):
    calls = []
    real = study_runner.run_cell_with_jobs

    def counting(cell, *args, **kwargs):
        calls.append(cell.key)
        return real(cell, *args, **kwargs)

    monkeypatch.setattr(study_runner, "run_cell_with_jobs", counting)
    kw = dict(robots=["puma560"], controllers=["pd"], scenarios=["sensor-noise"], seeds=2, executor="serial",
              progress=False, plots=False)
    out = tmp_path / "s"
    first = run_study(_profile(), out, **kw)
    assert len(calls) == 2 and first.run.cells_run == 2
    csv_before = (out / "results.csv").read_text()
    before = _csv_rows(out / "results.csv")
    again = run_study(_profile(), out, **kw)
    assert len(calls) == 2 and again.run.cells_run == 0 and again.run.cells_skipped == 2
    assert (out / "results.csv").read_text() == csv_before
    # an interrupted run: one cell missing -> only that one runs
    (out / "cells" / "puma560__pd__sensor-noise__100001.json").unlink()
    third = run_study(_profile(), out, **kw)
    assert calls[2:] == ["puma560__pd__sensor-noise__100001"] and third.run.cells_skipped == 1
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in _csv_rows(out / "results.csv")]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in before]  # same seed, same result


def test_report_from_fixture_csv(tmp_path):
    rows = read_results_csv(FIXTURE)
    paths = report_from_csv(FIXTURE, tmp_path)
    report = paths["report"].read_text()
    by = {}
    for r in rows:
        by.setdefault((r["scenario"], r["controller"]), []).append(r)
    # every table cell is the fixture's mean ± 95% t half-width; the lowest mean of the column is bold
    for sc in ("nominal", "noise40"):
        means = {c: np.mean([r["rms_overall"] for r in v]) for (s, c), v in by.items()
                 if s == sc and not any(r["diverged"] for r in v)}  # a diverged controller is never marked best
        for c, v in ((c, v) for (s, c), v in by.items() if s == sc):
            x = np.array([r["rms_overall"] for r in v]) * 1e3
            half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
            text = f"{x.mean():.3g} ± {half:.2g}"
            assert (f"**{text}**" if c == min(means, key=means.get) else f"| {text} |") in report, (sc, c)
    assert "sac (rl) — diverged 1/4" in report
    # paired comparison: the residual against its base on the same seeds, paired t-test p as scipy's
    a = [r["rms_overall"] for r in by[("noise40", "sac+ctc-pd")]]
    b = [r["rms_overall"] for r in by[("noise40", "ctc-pd")]]
    p = stats.ttest_rel(a, b).pvalue
    p_other = stats.ttest_rel([r["rms_overall"] for r in by[("nominal", "sac+ctc-pd")]],
                              [r["rms_overall"] for r in by[("nominal", "ctc-pd")]]).pvalue
    line = next(x for x in report.splitlines() if x.startswith("| puma560 | sac+ctc-pd | ctc-pd | noise40 |"))
    p_holm = min(1.0, 2 * p) if p <= p_other else min(1.0, max(p, 2 * p_other))  # Holm over the 2 scenarios
    assert f"| {p:.3g} |" in line and line.split("|")[-3].strip() == f"{p_holm:.3g}"
    # best: sac has the lowest error but diverged once, so the residual agent is the best
    best = json.loads(paths["best"].read_text())
    assert best["puma560"]["controller"] == "sac+ctc-pd" and best["puma560"]["kind"] == "residual"
    assert best["puma560"]["gains"]["kp"] == 30.0  # its base's default gains
    assert (tmp_path / "rms_puma560.png").is_file() and (tmp_path / "scatter_puma560.png").is_file()
    assert not (tmp_path / "tracking_puma560.png").exists()  # no traces in a CSV: that plot is skipped


def test_controller_labels_carry_the_model():
    """``NAME@paper`` hands the seed paper's model; plain names the plant's; the quick profile has both variants of
    ctc-pd and dob-ismc, and every entry says its model."""
    plan = build_plan("quick", robots=["prob"], scenarios=["nominal"], seeds=2)
    models = {e.label: e.model for e in plan.entries}
    assert models["ctc-pd"] == models["dob-ismc"] == "plant"
    assert models["ctc-pd@paper"] == models["dob-ismc@paper"] == "paper"
    assert models["sac"] == "none" and models["ppo-batched+ctc-pd"] == "plant"
    with pytest.raises(ValueError, match="unknown controller 'ctc-pd@exact'"):
        build_plan(_profile(controllers=("ctc-pd@exact",)))


def test_cells_record_the_model_and_use_it(tmp_path):
    res = run_study(_profile(), tmp_path, robots=["prob"], controllers=["ctc-pd", "ctc-pd@paper"],
                    scenarios=["nominal"], seeds=2, executor="serial", progress=False, plots=False)
    rows = {(r["controller"], r["seed"]): r for r in res.rows}
    assert {r["model"] for r in res.rows if r["controller"] == "ctc-pd"} == {"plant"}
    assert {r["model"] for r in res.rows if r["controller"] == "ctc-pd@paper"} == {"paper"}
    # the paper's model is 13-58% off the P-Rob plant: computed torque on it tracks far worse after the transient
    assert rows[("ctc-pd@paper", 100000)]["rms_tracking"] > 50 * rows[("ctc-pd", 100000)]["rms_tracking"]
    assert _csv_rows(tmp_path / "results.csv")[0]["model"] in ("plant", "paper")
    assert "`ctc-pd@paper`" in (tmp_path / "report.md").read_text()


def test_statistics():
    m, h = mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and h == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3))
    assert holm([0.01, 0.04, 0.03]).tolist() == pytest.approx([0.03, 0.06, 0.06])
    same = paired_test([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert same.p_t == 1.0 and same.p_wilcoxon == 1.0 and same.diff == 0.0
    r = paired_test([1.0, 2.1, 2.9, 4.2, 5.0], [2.0, 3.0, 4.1, 5.0, 6.2])
    assert r.p_t == pytest.approx(stats.ttest_rel([1.0, 2.1, 2.9, 4.2, 5.0], [2.0, 3.0, 4.1, 5.0, 6.2]).pvalue)
    assert r.p_wilcoxon == pytest.approx(0.0625)  # the exact test's floor with 5 seeds
    with pytest.raises(ValueError, match="at least 2"):
        mean_ci([1.0])
    # a scenario without random draws: every seed the same episode, nothing to test, outside the Holm family
    fixed = paired_test([1.0, 1.0, 1.0], [2.0, 2.0, 2.0])
    assert fixed.deterministic and fixed.diff == -1.0 and not fixed.significant()
    family = with_holm([fixed, r])
    assert np.isnan(family[0].p_holm) and family[1].p_holm == pytest.approx(r.p_t)


@pytest.mark.parametrize("kwargs, match", [
    (dict(robots=["ur5"]), "unknown robot 'ur5'"),
    (dict(controllers=["lqr"]), "unknown controller 'lqr'"),
    (dict(scenarios=["earthquake"]), "unknown scenario 'earthquake'"),
    (dict(seeds=1), "seeds must be an integer >= 2"),
    (dict(reproduce="/no/such/run"), "reproduce must be"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        build_plan("quick", **kwargs)
    with pytest.raises(ValueError, match="unknown profile"):
        build_plan("huge")


def test_agents_path_that_is_not_a_run(tmp_path):
    with pytest.raises(ValueError, match="is not a folder"):
        build_plan("quick", agents=[tmp_path / "missing"])
    with pytest.raises(ValueError, match="is not an agent run"):
        build_plan("quick", agents=[tmp_path])


def test_tuned_cells_use_the_tuned_gains(tmp_path, monkeypatch):
    """The tuning job's gains reach the tuned cells (the tuner itself is tested in test_tuning: a stand-in here)."""
    import armbench.baselines.tuning as tuning

    seen = {}

    class FakeResult:
        tuned_gains = {"kp": 60.0, "kv": 15.0}
        seed_gains = {"kp": 30.0, "kv": 4.0}
        eval_plant = "analytic"

        def __init__(self, task, tune_seeds, held_out_seeds):
            self.task, self.tune_seeds, self.held_out_seeds = task, tuple(tune_seeds), tuple(held_out_seeds)

        def cost(self, which, seeds):
            return 1.0 if which == "seed" else 0.5

    def fake_tune(controller, task, settings):
        seen.update(controller=controller, task=task, settings=settings)
        return FakeResult(task, settings.tune_seeds, settings.held_out_seeds)

    monkeypatch.setattr(tuning, "tune", fake_tune)
    prof = _profile(tuned={"controllers": ["ctc-pd"], "method": "gd", "iterations": 2, "tune_seeds": 2,
                           "held_out_seeds": 2})
    res = run_study(prof, tmp_path, robots=["puma560"], controllers=["ctc-pd", "ctc-pd:tuned"],
                    scenarios=["nominal"], seeds=2, executor="serial", progress=False, plots=False)
    assert not res.run.failures and res.run.jobs_run == 1
    assert seen["settings"].tune_seeds == (200000, 200001) and seen["task"].episode_seconds == 3.0
    assert seen["task"].reference == "quintic" and seen["task"].plant_uncertainty
    tuned = [r for r in res.rows if r["controller"] == "ctc-pd:tuned"]
    assert tuned[0]["rms_overall"] == pytest.approx(_direct_rms("puma560", "ctc-pd", "nominal", 100000,
                                                                kp=60.0, kv=15.0), rel=1e-9)
    report = (tmp_path / "report.md").read_text()
    assert "## Gain tuning" in report and "| puma560 | ctc-pd:tuned | ctc-pd | nominal | 2 |" in report
    # a damaged job result is not taken as finished: moved aside and the job runs again (its cells are kept)
    job = next((tmp_path / "jobs").glob("tune__puma560__ctc-pd*.json"))
    job.write_text(job.read_text()[:40])
    again = run_study(prof, tmp_path, robots=["puma560"], controllers=["ctc-pd", "ctc-pd:tuned"],
                      scenarios=["nominal"], seeds=2, executor="serial", progress=False, plots=False)
    assert again.run.jobs_run == 1 and again.run.cells_run == 0 and (tmp_path / "jobs" / f"{job.name}.bad").is_file()
    assert json.loads(job.read_text())["gains"] == {"kp": 60.0, "kv": 15.0}


def test_real_residual_agent_trained_by_the_study(tmp_path):
    """A tiny real SAC training (2000 steps) on the residual of ctc-pd, then its cells and the paired test."""
    pytest.importorskip("armbench.agents.training")
    prof = _profile(agents=({"algo": "sac", "base": "ctc-pd"},), train={"scenario": "realistic",
                                                                         "timesteps": 2000, "profile": "quick"})
    res = run_study(prof, tmp_path, robots=["prob"], controllers=["ctc-pd", "sac+ctc-pd"], scenarios=["noise40"],
                    seeds=2, executor="serial", progress=False, plots=False)
    assert not res.run.failures, res.run.failures
    job = json.loads((tmp_path / "jobs" / "train__prob__sac+ctc-pd.json").read_text())
    assert Path(job["run"], "model.zip").is_file() and job["timesteps"] == 2000
    residual = [r for r in res.rows if r["controller"] == "sac+ctc-pd"]
    assert len(residual) == 2 and all(r["kind"] == "residual" and np.isfinite(r["rms_overall"]) for r in residual)
    report = (tmp_path / "report.md").read_text()
    assert "| prob | sac+ctc-pd | ctc-pd | noise40 | 2 |" in report and "## Agents" in report
    # the run can be given back with --agents
    plan = build_plan(prof, robots=["prob"], scenarios=["noise40"], seeds=2, agents=[job["run"]])
    assert [e.label for e in plan.entries if e.kind == "residual"] == ["sac+ctc-pd"]
    assert not plan.train_jobs


def test_command_line_bad_input(tmp_path, capsys):
    from armbench.cli import main

    assert main(["study", "--controllers", "lqr", "--out", str(tmp_path / "s")]) == 2
    assert "unknown controller 'lqr'" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # nothing ran


def test_a_batched_agent_in_the_plan():
    """ppo-batched: PPO on the native batched env (its own mixture, arms, budget and reward), evaluated like any
    agent on the study's plant."""
    from armbench.experiments.study.cells import train_config

    prof = _profile(agents=({"algo": "ppo-batched", "base": "ctc-pd"}, {"algo": "sac", "base": "ctc-pd"}))
    plan = build_plan(prof, robots=["puma560"], scenarios=["nominal"], seeds=2)
    assert [e.label for e in plan.entries if e.kind == "residual"] == ["ppo-batched+ctc-pd", "sac+ctc-pd"]
    jobs = {j.key: j for j in plan.train_jobs}
    assert set(jobs) == {"train__puma560__ppo-batched+ctc-pd", "train__puma560__sac+ctc-pd"}
    batched = train_config(jobs["train__puma560__ppo-batched+ctc-pd"])
    assert (batched.algo, batched.backend, batched.n_envs, batched.reward) == ("ppo", "batched", 384, "log-relative")
    assert batched.scenario == "nominal|constant|uncertainty"
    single = train_config(jobs["train__puma560__sac+ctc-pd"])
    assert (single.backend, single.scenario) == ("pybullet", prof.train.scenario)
    assert {c.backend for c in plan.cells} == {"pybullet"}
    with pytest.raises(ValueError, match="batched env, whose bases are"):
        build_plan(_profile(agents=({"algo": "ppo-batched", "base": "smc"},)))
    with pytest.raises(ValueError, match="agent algo 'sac-batched' unknown"):
        build_plan(_profile(agents=({"algo": "sac-batched", "base": "ctc-pd"},)))
