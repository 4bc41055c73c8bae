"""``armbench reproduce``: every paper reproduction runs end to end on a tiny budget, writes a "paper vs ours" table
with finite numbers, quotes the transcribed paper numbers unchanged, and is deterministic."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from armbench.core.metrics import last_exit_time
from armbench.experiments.reproduce import (
    NAMES,
    TINY,
    Options,
    ctc_matlab,
    expand,
    fpga_smc,
    fuzzy_gdo,
    module,
    prob_dob_ismc,
    run_reproductions,
)
from armbench.experiments.reproduce.common import Budget
from armbench.experiments.reproduce.report import Table, fmt_paper, fmt_paper_joints

#: the tiny budget on one plant, for the extra runs of single tests
ANALYTIC_TINY = dataclasses.replace(TINY, backends=("analytic",))


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every reproduction on the tiny budget, both plants, once for the module."""
    out = tmp_path_factory.mktemp("reproduce")
    run_reproductions("all", out, TINY, Options(progress=False), progress=False, echo=None)
    return out


def _numbers(value: Any) -> list[float]:
    """Every number inside a (nested) JSON value."""
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, str):
        try:
            return [float(value)]  # "inf"/"nan" written as strings
        except ValueError:
            return []
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in _numbers(v)]
    return []


def _table_header_lines(text: str) -> list[str]:
    lines = text.splitlines()
    return [lines[i - 1] for i, line in enumerate(lines) if line.startswith("|---")]


@pytest.mark.parametrize("name", NAMES)
def test_each_reproduction_writes_a_paper_vs_ours_table(tiny_runs: Path, name: str) -> None:
    folder = tiny_runs / name
    report = (folder / "report.md").read_text(encoding="utf-8")
    assert report.startswith(f"## {name}")
    assert f"armbench reproduce {name}" in report
    headers = _table_header_lines(report)
    assert any("paper" in h and "ours" in h for h in headers), headers
    pngs = list(folder.rglob("*.png"))
    assert pngs and all(p.stat().st_size > 1000 for p in pngs)
    assert not list(folder.rglob("*.tmp")), "a temporary file was left behind"
    doc = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    assert doc["name"] == name and doc["budget"] == "tiny"
    assert doc["paper"] == module(name).PAPER and f'Paper: "{doc["paper"]}" (docs/references.md)' in report
    assert doc["comparisons"]
    ours = [x for c in doc["comparisons"] for x in _numbers(c["ours"])]
    assert ours and all(math.isfinite(x) for x in ours), "our numbers must be finite"


def test_ctc_paper_numbers_are_the_transcribed_ones(tiny_runs: Path) -> None:
    doc = json.loads((tiny_runs / "ctc-matlab" / "results.json").read_text(encoding="utf-8"))
    text = (tiny_runs / "ctc-matlab" / "report.md").read_text(encoding="utf-8")
    by_item = {(c["table"], c["item"], c["quantity"]): c for c in doc["comparisons"]}
    for table in ctc_matlab.TABLES:
        for row in TINY.rows(table.rows):
            rms = by_item[(f"Table {table.number}", f"row {row.row}", "RMS error (rad)")]
            ss = by_item[(f"Table {table.number}", f"row {row.row}", "SS error joints 1-3 (rad)")]
            assert rms["paper"] == row.rms
            assert ss["paper"] == list(row.ss)
            assert f"| {fmt_paper(row.rms)} |" in text
            assert fmt_paper_joints(row.ss) in text
    for case in ("noise-free", "noise"):
        for controller in ctc_matlab.OPTIMAL:
            quoted = ctc_matlab.QUOTES[case][controller]
            got = {c["quantity"]: c["paper"] for c in doc["comparisons"]
                   if c["table"] == "quotes" and c["item"] == f"{case} {controller}"}
            assert got == {"overshoot (%)": quoted["overshoot"], "rise time 10–90% (s)": quoted["rise_time"],
                           "SS error (rad)": quoted["steady_state"], "RMS error (rad)": quoted["rms"]}
    # the transcription itself (Tables 3–6 of the CTC paper, Section 4)
    assert [len(t.rows) for t in ctc_matlab.TABLES] == [4, 4, 5, 5]
    assert ctc_matlab.TABLES[0].rows[2] == ctc_matlab.PaperRow(3, 70, 15, 75, 0.0, (0.0, 0.0, 0.0))
    assert ctc_matlab.TABLES[2].rows[1].ss == (-3.6e-5, -2.54e-5, -1.6e-5)
    assert ctc_matlab.QUOTES["noise-free"]["ctc-pd"]["overshoot"] == 6.44
    assert ctc_matlab.QUOTES["noise"]["ctc-pid"]["rms"] == 0.0025


def test_prob_paper_numbers_are_the_transcribed_ones(tiny_runs: Path) -> None:
    doc = json.loads((tiny_runs / "prob-dob-ismc" / "results.json").read_text(encoding="utf-8"))
    text = (tiny_runs / "prob-dob-ismc" / "report.md").read_text(encoding="utf-8")
    assert prob_dob_ismc.TABLE1 == {"d1": {"e": 0.0484, "t": 1.21}, "d2": {"e": 0.0625, "t": 1.96},
                              "d3": {"e": 0.0750, "t": 3.13}}
    for c in doc["comparisons"]:
        key = "e" if c["quantity"].startswith("mean") else "t"
        assert c["paper"] == prob_dob_ismc.TABLE1[c["item"]][key]
        assert f"| {fmt_paper(c['paper'])} |" in text
    assert len(doc["comparisons"]) == 6


def test_claims_of_the_fpga_smc_and_fuzzy_hybrid_papers_are_quoted(tiny_runs: Path) -> None:
    text0 = (tiny_runs / "fpga-smc" / "report.md").read_text(encoding="utf-8")
    for case in ("nominal", "uncertain"):
        for who in ("SMC", "proposed SMC"):
            assert fpga_smc.CLAIMS[case][who] in text0
    text3 = (tiny_runs / "fuzzy-gdo" / "report.md").read_text(encoding="utf-8")
    assert fuzzy_gdo.CLAIMS["steady_state"] in text3
    # the tuner ran (tiny: one SPSA iteration) and its gains file was written next to the report
    assert (tiny_runs / "fuzzy-gdo" / "tuning" / "gains.yaml").exists()
    assert "GDO-tuned" in text3 and "not run" not in text3


def test_same_seed_same_tables(tiny_runs: Path, tmp_path: Path) -> None:
    """ctc-matlab (seeded band-limited noise) and fpga-smc (seeded parameter draws) give identical files again."""
    run_reproductions(["ctc-matlab", "fpga-smc"], tmp_path, TINY, Options(progress=False), progress=False, echo=None)
    for name in ("ctc-matlab", "fpga-smc"):
        for file in ("report.md", "results.json"):
            assert (tmp_path / name / file).read_bytes() == (tiny_runs / name / file).read_bytes(), (name, file)


def test_fuzzy_gdo_without_tuned_gains_marks_the_rows_not_run(tmp_path: Path) -> None:
    paths = run_reproductions(["fuzzy-gdo"], tmp_path, ANALYTIC_TINY,
                              Options(tuned_gains=str(tmp_path / "missing.yaml"), progress=False),
                              progress=False, echo=None)
    text = paths["fuzzy-gdo"]["report"].read_text(encoding="utf-8")
    assert "**Not run**" in text and "missing.yaml" in text
    row = next(line for line in text.splitlines() if line.startswith("| fuzzy-hybrid GDO-tuned"))
    assert row.count("not run") == 7  # no invented numbers
    assert "| fuzzy-hybrid manual |" in text


def test_fuzzy_gdo_reads_a_gains_file_of_the_tuner(tiny_runs: Path, tmp_path: Path) -> None:
    gains_file = tiny_runs / "fuzzy-gdo" / "tuning" / "gains.yaml"
    loaded = fuzzy_gdo.load_gains_file(gains_file)
    assert loaded["controller"] == "fuzzy-hybrid" and "lam" in loaded["gains"]
    paths = run_reproductions(["fuzzy-gdo"], tmp_path, ANALYTIC_TINY,
                              Options(tuned_gains=str(gains_file), progress=False), progress=False, echo=None)
    text = paths["fuzzy-gdo"]["report"].read_text(encoding="utf-8")
    assert f"gains file {gains_file}" in text and "not run" not in text


def test_cli_reproduce(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from armbench.cli import main

    argv = ["reproduce", "prob-dob-ismc", "--tiny", "--quiet", "--backends", "analytic", "--out", str(tmp_path)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "e paper" in printed
    text = (tmp_path / "prob-dob-ismc" / "report.md").read_text(encoding="utf-8")
    assert "armbench reproduce prob-dob-ismc --backends analytic --tiny --out" in text


def test_names_and_budget_checks() -> None:
    assert expand("all") == list(NAMES)
    assert expand(["prob-dob-ismc", "prob-dob-ismc"]) == ["prob-dob-ismc"]
    with pytest.raises(ValueError, match="unknown reproduction"):
        expand("seed000")  # the papers are named by what they are (docs/references.md)
    with pytest.raises(ValueError, match="backends"):
        Budget(backends=("mujoco",))
    assert TINY.rows([1, 2, 3]) == [1]
    assert Budget().seconds(5.0) == pytest.approx(5.0)


def test_last_exit_time() -> None:
    t = np.linspace(0.0, 1.0, 11)
    assert last_exit_time(t, np.zeros(11), 0.1) == 0.0
    assert last_exit_time(t, np.ones(11), 0.1) == pytest.approx(1.0)
    x = np.where(t < 0.45, 1.0, 0.0)  # leaves the band between t = 0.4 and 0.5
    assert last_exit_time(t, x, 0.5) == pytest.approx(0.45)


def test_linear_theory_of_pd_ctc_matches_the_closed_form() -> None:
    """The "theory" column: a PD loop's step overshoot is 100·exp(−ζπ/√(1 − ζ²))."""
    from armbench.core import metrics

    kp, kv = 30.0, 4.0
    zeta = kv / (2 * math.sqrt(kp))
    t = np.arange(5000) * 1e-3
    _, q = ctc_matlab.linear_response("ctc-pd", (kp, kv, None), "step", t)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert metrics.overshoot(q, np.array([1.0]))[0] == pytest.approx(expected, rel=1e-3)


def test_table_rows_must_match_the_columns() -> None:
    table = Table("t", ["a", "b"])
    table.add([1, 2])
    with pytest.raises(ValueError, match="1 cells, expected 2"):
        table.add([1])
    assert "| 1 | 2 |" in table.to_markdown()


def test_every_reproduction_is_cited_in_docs_references() -> None:
    """docs/references.md lists each reproduction's name and its paper's title."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "references.md").read_text(encoding="utf-8")
    for name in NAMES:
        assert f"`{name}`" in text and module(name).PAPER in text, name


def test_prob_reproduction_runs_the_plant_model_beside_the_paper_model(tiny_runs: Path) -> None:
    """PyBullet gets two columns (the paper's model and the plant's own URDF model); the linear prediction of the
    exact-model closed loop is the analytic run's e to within the tiny budget's discretisation."""
    doc = json.loads((tiny_runs / "prob-dob-ismc" / "results.json").read_text(encoding="utf-8"))
    text = (tiny_runs / "prob-dob-ismc" / "report.md").read_text(encoding="utf-8")
    assert "e ours PyBullet (URDF), plant model" in text and "e linear prediction" in text
    for c in doc["comparisons"]:
        assert set(c["ours"]) == {"analytic", "pybullet", "pybullet-plant"}
    e = {c["item"]: c["ours"] for c in doc["comparisons"] if c["quantity"].startswith("mean")}
    seconds = TINY.seconds(prob_dob_ismc.EPISODE_SECONDS)
    assert e["d1"]["analytic"] == pytest.approx(prob_dob_ismc.linear_prediction(seconds), rel=0.05)
    # on the plant's own model PyBullet tracks as the exact-model analytic plant does; on the paper's it does not
    for d in e:
        assert e[d]["pybullet-plant"] == pytest.approx(e[d]["analytic"], rel=0.1)


def test_linear_prediction_of_the_prob_closed_loop() -> None:
    """Mean |e| of ë + c ė + k e = 0 from e(0) = −0.5, ė(0) = π: the closed form against a fine Euler integration."""
    c, k = prob_dob_ismc.GAINS["c"], prob_dob_ismc.GAINS["k"]
    dt, e, ed, acc = 1e-5, -0.5, math.pi, []
    for _ in range(int(2.0 / dt) + 1):
        acc.append(abs(e))
        ed += dt * (-c * ed - k * e)
        e += dt * ed
    assert prob_dob_ismc.linear_prediction(2.0, dt=1e-3) == pytest.approx(float(np.mean(acc)), rel=2e-3)
