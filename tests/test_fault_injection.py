"""Fault injection: ``train`` and ``study`` killed by SIGINT (twice, 50 ms apart), SIGTERM and SIGKILL at random
points from a seeded generator, then resumed with no file deleted by hand: the same total steps and the same rows
as an uninterrupted run, nothing lost or duplicated. Also: damaged cell files, folders holding only leftovers and
checkpoint folders written before manifests.

The harness (child processes, kill points, checks) is benchmarks/bench_faults.py's, which runs 30 + 30 kills.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml
from armbench.agents import load_agent
from armbench.agents.training import TrainingInterrupted, _scan, checkpoints, latest_checkpoint, train
from armbench.experiments.study.report import load_rows, read_cell

_spec = importlib.util.spec_from_file_location("bench_faults", Path(__file__).parents[1] / "benchmarks" /
                                               "bench_faults.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

STEPS = 120  #: the training's budget here: checkpoints every 30 steps, updates from step 30
STUDY = "small"  #: pd on the PUMA, nominal scenario, 2 seeds


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A training killed three times in child processes (SIGINT twice 50 ms apart, SIGTERM, SIGKILL), each at a
    seeded random step later than the last, then resumed to the end here: (run folder, the kills, the resume's
    output lines, the children's log)."""
    import contextlib
    import io

    root = tmp_path_factory.mktemp("train")
    run, log = root / "run", root / "children.log"
    rng = np.random.default_rng(2024)
    kills = []
    for what, between in (("SIGINT+SIGINT", (5, 35)), ("SIGTERM", (45, 70)), ("SIGKILL", (75, 100))):
        kills.append((what, bench.kill_at_random("train", run, rng, what, log, str(STEPS), between, delay=0.1)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        train(bench.train_config(STEPS), run, resume=True, progress=False)
    return run, kills, out.getvalue().splitlines(), log


def test_killed_training_resumes_to_the_same_total(killed_run):
    run, kills, last, log = killed_run
    for what, k in kills:  # SIGINT and SIGTERM: a checkpoint, then 130; SIGKILL: killed
        assert k["rc"] == (-signal.SIGKILL if what == "SIGKILL" else 130), (what, k["rc"], log.read_text()[-2000:])
        if what != "SIGKILL":
            name = what.split("+")[0]
            assert any(x.startswith(f"interrupted training interrupted by {name} at ") for x in k["lines"]), k["lines"]
    # every resume continued from a complete checkpoint: the steps go on, never back to 0
    assert all(any("resuming from" in x for x in lines) for lines in [*(k["lines"] for _, k in kills[1:]), last])
    resumes = sum(bench.mid_run_resumes(k["lines"], STEPS) for _, k in kills[1:]) + bench.mid_run_resumes(last, STEPS)
    ok, why = bench.check_train(run, resumes, total=STEPS)
    assert ok, why
    assert not list(run.rglob("*.tmp")) and not _scan(run).leftovers


@pytest.fixture(scope="module")
def reference_study(tmp_path_factory):
    """The uninterrupted small study and its rows."""
    out = tmp_path_factory.mktemp("reference") / "study"
    bench.run_study_here(out, STUDY)
    return out, bench.result_rows(out)


def test_killed_study_gives_the_same_rows(reference_study, tmp_path):
    ref_dir, reference = reference_study
    out, log = tmp_path / "study", tmp_path / "children.log"
    rng = np.random.default_rng(7)
    term = bench.kill_at_random("study", out, rng, "SIGTERM", log, STUDY, (0, 0), delay=0.5)
    assert term["rc"] == 130, log.read_text()[-2000:]  # during the first cell: it finished, then 130
    assert any("interrupted study interrupted by SIGTERM" in x for x in term["lines"])
    assert len(list((out / "cells").glob("*.json"))) == 1
    kill = bench.kill_at_random("study", out, rng, "SIGKILL", log, STUDY, (0, 0), delay=1.0)
    assert kill["rc"] == -signal.SIGKILL
    bench.run_study_here(out, STUDY)  # the rerun: only the missing cells
    ok, why = bench.check_study(out, reference)
    assert ok, why


def test_bad_cell_files_are_recomputed(reference_study, tmp_path, capfd):
    ref_dir, reference = reference_study
    out = tmp_path / "study"
    shutil.copytree(ref_dir, out)
    cells = sorted((out / "cells").glob("*.json"))
    text = cells[0].read_text()
    cells[0].write_text(text[: len(text) // 2])  # truncated
    cells[1].write_text("")  # empty
    rows = load_rows(out, [p.stem for p in cells])  # the report's loader: the bad files left out, no crash
    assert rows == [] and capfd.readouterr().err.count("not a valid cell file") == 2
    res = bench.run_study_here(out, STUDY)
    assert res.run.cells_run == 2 and res.run.cells_skipped == 0
    err = capfd.readouterr().err
    assert err.count("not a valid cell file") == 2 and "the cell runs again" in err
    assert bench.result_rows(out) == reference
    assert sorted(p.name for p in (out / "cells").glob("*.bad")) == sorted(p.name + ".bad" for p in cells)
    again = bench.run_study_here(out, STUDY)  # now all valid: nothing runs, nothing is warned
    assert again.run.cells_run == 0 and "warning" not in capfd.readouterr().err


def test_malformed_cell_rows_do_not_validate(reference_study, tmp_path):
    ref_dir, _ = reference_study
    good_path = sorted((ref_dir / "cells").glob("*.json"))[0]
    good = json.loads(good_path.read_text())
    read_cell(good_path, good_path.stem)
    other = sorted((ref_dir / "cells").glob("*.json"))[1].stem
    bad = {
        "not an object": [1, 2],
        "no row": {"rows": good["row"]},
        "missing": {"row": {k: v for k, v in good["row"].items() if k != "rms_overall"}},
        "nan": {"row": {**good["row"], "itae": float("nan")}},
        "inf": {"row": {**good["row"], "effort": float("inf")}},
        "string metric": {"row": {**good["row"], "rms_overall": "0.1"}},
        "bool metric": {"row": {**good["row"], "max_abs": True}},
        "float seed": {"row": {**good["row"], "seed": 100000.0}},
        "diverged not bool": {"row": {**good["row"], "diverged": 0}},
    }
    for what, data in bad.items():
        p = tmp_path / f"{good_path.stem}.json"
        p.write_text(json.dumps(data))
        with pytest.raises(ValueError):
            read_cell(p, good_path.stem)
            pytest.fail(what)
    with pytest.raises(ValueError, match="another cell"):  # a copy of a cell under another cell's name
        read_cell(good_path, other)
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "x.json").write_text("{")
    assert load_rows(tmp_path) == []  # no crash


def _unfinished_copy(run: Path, dst: Path, steps: int) -> Path:
    shutil.copytree(run, dst)
    for name in ("model.zip", "vecnormalize.pkl"):
        (dst / name).unlink()
    cfg = yaml.safe_load((dst / "config.yaml").read_text())
    cfg["status"] = {"finished": False, "num_timesteps": steps}
    (dst / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    return dst


def test_folder_written_before_manifests_resumes(killed_run, tmp_path, capfd):
    """Compatibility: in a run whose config.yaml predates manifests, a model zip with its VecNormalize file (and
    replay buffer) is a checkpoint; an interrupted legacy save (a zip without its VecNormalize, an orphaned .tmp)
    is a leftover. In a run written with manifests, the same files without a manifest are leftovers."""
    run = _unfinished_copy(killed_run[0], tmp_path / "legacy", STEPS)
    config = yaml.safe_load((run / "config.yaml").read_text())
    del config["checkpoint_format"]
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    ck = run / "checkpoints"
    for p in [*ck.glob("*.manifest.json"), *ck.glob("rl_model_best_*")]:
        p.unlink()
    shutil.copy(ck / f"rl_model_{STEPS}_steps.zip", ck / f"rl_model_{STEPS + 30}_steps.zip")
    (ck / f".rl_model_replay_buffer_{STEPS + 30}_steps.pkl.x1y2.tmp").write_bytes(b"partial")
    assert latest_checkpoint(run)[0] == STEPS
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "checkpoint_format": "x"}, sort_keys=False))
    assert latest_checkpoint(run) is None  # a run with manifests: these files are leftovers
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    cfg = bench.train_config(STEPS)
    with pytest.raises(ValueError, match="already holds a run"):
        train(cfg, run, progress=False)
    train(cfg, run, resume=True, progress=False)  # at the total already: writes the final files
    err = capfd.readouterr().err
    assert "warning:" in err and "removed 2 file(s)" in err
    assert yaml.safe_load((run / "config.yaml").read_text())["status"] == {"finished": True, "num_timesteps": STEPS}
    assert not _scan(run).leftovers and (run / "model.zip").is_file()
    manifests = sorted(ck.glob("*.manifest.json"))
    assert manifests and all(json.loads(p.read_text())["adopted"] for p in manifests)
    assert [c.steps for c in checkpoints(run)] == [c.steps for c in checkpoints(killed_run[0])]


def test_folder_with_only_leftovers_starts_afresh(killed_run, tmp_path, capfd):
    """An interrupted save left a model zip, an orphaned .tmp and a manifest whose replay buffer is cut short: no
    complete checkpoint, so a fresh start is not refused and cleans up (one warning line)."""
    run = _unfinished_copy(killed_run[0], tmp_path / "leftovers", 40)
    ck = run / "checkpoints"
    for p in ck.iterdir():
        if not p.name.startswith(f"rl_model_{STEPS}_steps") and "replay" not in p.name:
            p.unlink()
    replay = next(ck.glob("rl_model_replay_buffer_*"))
    replay.write_bytes(replay.read_bytes()[:100])  # killed while writing: the manifest no longer matches
    (ck / ".rl_model_vecnormalize_150_steps.pkl.ab12.tmp").write_bytes(b"")
    assert checkpoints(run) == [] and latest_checkpoint(run) is None
    with pytest.raises(ValueError, match="not a complete checkpoint"):
        load_agent(ck / f"rl_model_{STEPS}_steps.zip")
    tiny = bench.train_config(20)  # below learning_starts: no update, a few seconds
    train(tiny, run, progress=False)
    err = capfd.readouterr().err
    assert len([x for x in err.splitlines() if x.startswith("warning:")]) == 1 and "interrupted run" in err
    assert latest_checkpoint(run)[0] == 20 and not _scan(run).leftovers
    assert yaml.safe_load((run / "config.yaml").read_text())["status"] == {"finished": True, "num_timesteps": 20}


def test_signal_during_the_final_checkpoint_keeps_it(tmp_path, monkeypatch):
    """SIGINT, then SIGTERM while the checkpoint is being written: the checkpoint completes (manifest last)."""
    import os

    import armbench.agents.training as training
    from stable_baselines3.common.callbacks import BaseCallback

    real = training.save_checkpoint
    before = signal.getsignal(signal.SIGTERM)

    def save_and_signal(run, model, evaluation=None):
        if model.num_timesteps == 13:
            os.kill(os.getpid(), signal.SIGTERM)  # lands inside the block that defers signals
        return real(run, model, evaluation)

    class SigintAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 12:
                os.kill(os.getpid(), signal.SIGINT)
            return True

    cfg = bench.train_config(40)  # checkpoints every 10 steps
    monkeypatch.setattr(training, "save_checkpoint", save_and_signal)
    with pytest.raises(TrainingInterrupted, match="by SIGINT at 13 of 40") as info:
        train(cfg, tmp_path / "run", progress=False, callbacks=[SigintAt()])
    assert info.value.signum == signal.SIGINT and info.value.steps == 13
    assert latest_checkpoint(tmp_path / "run")[0] == 13 and not _scan(tmp_path / "run").leftovers
    assert signal.getsignal(signal.SIGTERM) is before  # the handlers are restored
