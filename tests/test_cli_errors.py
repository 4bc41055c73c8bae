"""The command line's error boundary: every bad input ends in exit code 2 and one line on stderr naming the option
or file, before any work starts; Ctrl-C ends in 130; a genuine bug keeps its traceback.

The CLI runs in-process (``armbench.cli.main``); the entry points that do the work (the tuner, the reproductions,
the study, training, evaluation, the HDL export, the model report) are replaced by a stub that raises
:class:`WorkStarted`, so a bad input that slipped through shows up as that exception instead of minutes of work.
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import string
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from armbench.core.errors import (
    UsageError,
    finite_float,
    float_above,
    int_at_least,
    non_negative_int,
    one_line,
    positive_float,
    positive_int,
    unit_fraction,
)
from armbench.core.files import check_output_dir, check_output_file
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armbench.cli import main

HYPOTHESIS = settings(max_examples=30, deadline=None, database=None,
                      suppress_health_check=[HealthCheck.function_scoped_fixture])


class WorkStarted(BaseException):  # noqa: N818 - a signal, not an error; BaseException: no handler may catch it
    """Raised by the stubbed work entry points."""


#: module attribute -> the work it does
WORK = [
    ("armbench.baselines.tuning.tuner", "tune"),
    ("armbench.experiments.reproduce", "run_reproductions"),
    ("armbench.experiments.study", "run_study"),
    ("armbench.agents.training", "train"),
    ("armbench.agents.training", "make_env"),
    ("armbench.agents.loading", "load_agent"),
    ("armbench.agents.evaluation", "evaluate"),
    ("armbench.hdl.export", "export"),
    ("armbench.envs.dynamics.report", "model_report"),
]


def _stub(name: str):
    def stub(*args, **kwargs):
        raise WorkStarted(name)

    return stub


@pytest.fixture(scope="module", autouse=True)
def no_work(tmp_path_factory):
    """Every work entry point raises WorkStarted for the whole module, which runs in a scratch folder (default
    output folders such as runs/study-quick are created there)."""
    import importlib

    with pytest.MonkeyPatch.context() as mp:
        for module, attr in WORK:
            mp.setattr(importlib.import_module(module), attr, _stub(f"{module}.{attr}"))
        mp.chdir(tmp_path_factory.mktemp("cwd"))
        yield


@pytest.fixture(scope="module")
def place(tmp_path_factory) -> Path:
    """A folder with a plain file ``a-file`` in it."""
    root = tmp_path_factory.mktemp("cli")
    (root / "a-file").write_text("not a folder\n", encoding="utf-8")
    return root


def run(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in-process: (exit code, stdout, stderr); SystemExit (argparse) gives its code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(argv: list[str], *needles: str) -> str:
    """Run ``argv``: exit code 2, one line ``armbench <command>: error: …`` on stderr holding ``needles``, nothing
    on stdout; returns the line."""
    code, out, err = run(argv)
    lines = err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert "Traceback" not in err and len(lines) == 1, (argv, err)
    command = next(a for a in argv if not a.startswith("-"))
    assert lines[0].startswith(f"armbench {command}: error: "), (argv, err)
    for needle in needles:
        assert needle in lines[0], (argv, needle, err)
    assert out == "", (argv, out)
    return lines[0]


# ---------------------------------------------------------------------------------------------- option values
#: (command line without the option, option, kind of value)
NUMERIC_OPTIONS = [
    (["study"], "--num-cpus", "positive_int"),
    (["study"], "--seeds", "int>=2"),
    (["reproduce", "ctc-matlab"], "--seeds", "positive_int"),
    (["evaluate", "--model", "m"], "--episodes", "int>=2"),
    (["evaluate", "--model", "m"], "--seed-start", "non_negative_int"),
    (["train", "--out", "r"], "--timesteps", "positive_int"),
    (["train", "--out", "r"], "--seed", "non_negative_int"),
    (["train", "--out", "r"], "--n-envs", "positive_int"),
    (["train", "--out", "r"], "--alpha", "unit_fraction"),
    (["train", "--out", "r"], "--control-dt", "positive_float"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--bound-factor", "float>1"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--iterations",
     "positive_int"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--lr", "positive_float"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--eps", "positive_float"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--particles", "int>=2"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--seeds", "positive_int"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--held-out",
     "positive_int"),
    (["tune", "--robot", "puma560", "--controller", "pd", "--task", "t", "--out", "o"], "--seed",
     "non_negative_int"),
    (["export-hdl"], "--joints", "positive_int"),
    (["export-hdl"], "--reuse", "positive_int"),
    (["export-hdl"], "--clock-mhz", "positive_float"),
    (["export-hdl"], "--input-width", "int>=2"),
    (["export-hdl"], "--width", "int>=2"),
    (["export-hdl"], "--output-width", "int>=2"),
    (["export-hdl"], "--max-width", "int>=2"),
    (["export-hdl"], "--gain-digits", "non_negative_int"),
    (["export-hdl"], "--vectors", "int>=8"),
    (["export-hdl"], "--seconds", "positive_float"),
    (["export-hdl"], "--seed", "non_negative_int"),
]
INT_MIN = {"positive_int": 1, "non_negative_int": 0, "int>=2": 2, "int>=8": 8}
FLOAT_MIN = {"positive_float": 0.0, "float>1": 1.0, "unit_fraction": 0.0}
NOT_A_NUMBER = st.sampled_from(["", " ", "abc", "1,5", "0x10", "two", "1e", "--", "5 6", "½"])
NON_FINITE = st.sampled_from(["nan", "NaN", "-nan", "inf", "-inf", "+inf", "Infinity", "1e999", "-1e999"])


def bad_value(kind: str) -> st.SearchStrategy[str]:
    """Texts that ``kind`` must refuse."""
    if kind in INT_MIN:
        low = INT_MIN[kind]
        return st.one_of(st.integers(max_value=low - 1).map(str), NOT_A_NUMBER, NON_FINITE,
                         st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: x != int(x)).map(repr),
                         st.sampled_from(["1.0", "2.5", "1e3"]))
    low = FLOAT_MIN[kind]
    too_small = st.floats(max_value=low, allow_nan=False, allow_infinity=False).map(repr)
    if kind == "unit_fraction":
        too_small = st.one_of(too_small, st.floats(min_value=1.0, exclude_min=True, allow_infinity=False).map(repr))
    return st.one_of(too_small, NOT_A_NUMBER, NON_FINITE)


@pytest.mark.parametrize(("argv", "option", "kind"), NUMERIC_OPTIONS,
                         ids=[f"{a[0]}{o}" for a, o, _ in NUMERIC_OPTIONS])
@settings(HYPOTHESIS, max_examples=8)
@given(data=st.data())
def test_bad_numbers_are_refused_while_parsing(argv, option, kind, data):
    value = data.draw(bad_value(kind), label="value")
    line = assert_one_line_error([*argv, f"{option}={value}"], f"argument {option}:")
    assert "must be" in line or line.endswith("expected one value, got '--' (see armbench " + argv[0] + " --help)")
    assert repr(value) in line


@pytest.mark.parametrize(("argv", "message"), [
    (["study", "--num-cpus", "0"], "armbench study: error: argument --num-cpus: must be a positive integer, got '0'"),
    (["reproduce", "all", "--seeds", "0"], "argument --seeds: must be a positive integer, got '0'"),
    (["evaluate", "--model", "m", "--seed-start", "-5"],
     "argument --seed-start: must be a non-negative integer, got '-5'"),
    (["evaluate", "--model", "m", "--episodes", "1"],
     "argument --episodes: must be an integer >= 2 (a 95% confidence interval needs two), got '1'"),
    (["export-hdl", "--output-width", "0"], "argument --output-width: must be a number of bits >= 2, got '0'"),
    (["export-hdl", "--clock-mhz", "nan"], "argument --clock-mhz: must be a finite number > 0, got 'nan'"),
    (["export-hdl", "--clock-mhz", "0"], "argument --clock-mhz: must be a finite number > 0, got '0'"),
    (["train", "--out", "r", "--alpha", "inf"], "argument --alpha: must be a number in (0, 1], got 'inf'"),
    (["export-hdl", "--joints", "7"], "--joints must be an integer from 1 to 6 for puma560, got 7"),
    (["export-hdl", "--controller", "lqr"], "--controller: unknown controller 'lqr'"),
    (["export-hdl", "--scenario", "windy"], "--scenario: unknown scenario 'windy'"),
    (["evaluate", "--model", "m", "--scenario", "windy"], "--scenario: unknown scenario 'windy'"),
    (["tune", "--robot", "prob", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--out", "o"],
     "--task 'tiny-puma-step' is on robot 'puma560', not --robot 'prob'"),
    (["reproduce", "ctc-matlab", "--tuned-gains", "gains.yaml"],
     "--tuned-gains is read by fuzzy-gdo (or all) only, not by ctc-matlab"),
    (["train", "--out", "r", "--gains", "gains.yml"], "--gains gains.yml: no such file (expected a YAML file"),
    (["train", "--out", "r", "--gains", "kp=1,kv"], "--gains 'kp=1,kv': expected a YAML file or name=value pairs"),
])
def test_representative_messages(argv, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(argv, message)
    assert not (tmp_path / "o").exists()  # tune checks its task before it creates --out


def test_option_types_accept_good_values():
    assert positive_int("3") == 3 and non_negative_int(" 0 ") == 0 and int_at_least(2)("2") == 2
    assert finite_float("-1.5") == -1.5 and positive_float("1e-3") == 1e-3 and float_above(1.0)("1.01") == 1.01
    assert unit_fraction("1") == 1.0
    assert one_line("bad settings:\na: x\nb: y\n") == "bad settings: a: x; b: y"


# ---------------------------------------------------------------------------------------------- output folders
#: (command line before --out, the option) of every command that writes files; --out is checked before any work
OUT_COMMANDS = [
    (["tune", "--robot", "puma560", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--quiet"], "--out"),
    (["evaluate", "--model", "runs/none"], "--out"),
    (["reproduce", "ctc-matlab", "--tiny"], "--out"),
    (["reproduce", "all"], "--out"),
    (["train", "--robot", "prob"], "--out"),
    (["study", "--robots", "puma560", "--seeds", "2"], "--out"),
    (["export-hdl", "--joints", "1"], "--out"),
    (["models", "puma560"], "--out"),
]


@pytest.mark.parametrize("kind", ["file", "under-file", "empty"])
@pytest.mark.parametrize(("argv", "option"), OUT_COMMANDS, ids=lambda v: "-".join(v[:2]) if isinstance(v, list) else v)
@settings(HYPOTHESIS, max_examples=4)
@given(below=st.lists(st.text(string.ascii_letters + string.digits + "._-", min_size=1, max_size=8)
                      .filter(lambda s: s not in (".", "..")), max_size=3))
def test_unusable_out_is_refused_before_work(argv, option, kind, below, place):
    if kind == "file" and argv[0] == "models":  # its --out is a file: a folder is the wrong kind there
        out, needle = str(place), "expected a file path, but it is a folder"
    elif kind == "file":
        out, needle = str(place / "a-file"), "is a file"
    elif kind == "under-file":
        out, needle = str(Path(place / "a-file", *below, "x")), "a-file is a file"
    else:
        out, needle = "", "expected a f"
    assert_one_line_error([*argv, f"{option}={out}"], option, needle)


def test_out_in_a_folder_that_takes_no_files(tmp_path, monkeypatch):
    """A folder that refuses files (read-only, a full disk): the probe file of check_output_dir fails."""
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    line = assert_one_line_error(["reproduce", "ctc-matlab", "--out", str(tmp_path / "ro")], "--out",
                                 "is not writable (Permission denied)")
    assert str(tmp_path / "ro") in line


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_one_line_error(["study", "--out", str(ro / "s")], "--out", "cannot create the folder")
        assert_one_line_error(["tune", "--robot", "puma560", "--controller", "ctc-pd", "--task", "tiny-puma-step",
                               "--out", str(ro)], "--out", "is not writable")
    finally:
        ro.chmod(0o755)


def test_output_checks(tmp_path):
    assert check_output_dir(tmp_path / "a" / "b").is_dir()  # created
    assert check_output_file(tmp_path / "c" / "report.md") == tmp_path / "c" / "report.md"
    assert (tmp_path / "c").is_dir() and not (tmp_path / "c" / "report.md").exists()
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]  # the write probe is gone
    with pytest.raises(UsageError, match="expected a file path, but it is a folder"):
        check_output_file(tmp_path / "c")
    with pytest.raises(ValueError, match="--where: expected a folder path"):  # a UsageError is a ValueError
        check_output_dir("  ", "--where")


# ---------------------------------------------------------------------------------------------- files given
MALFORMED_YAML = ["a: [1,\n", "a: b: c\n", "\tkp: 1\n", "kp: 'unterminated\n", "{kp: 1\n", "- a\nb: c\n",
                  "kp: 1\n  kv: 2\n- x\n", "@kp: 1\n", "kp: *nowhere\n", "%YAML 9.9\n---\n"]
NOT_A_MAPPING = st.one_of(st.none(), st.integers(), st.floats(allow_nan=False), st.booleans(),
                          st.lists(st.integers(), max_size=4),
                          st.text(string.ascii_letters + string.digits + " ", max_size=20))


def file_content() -> st.SearchStrategy[bytes]:
    """Contents of a YAML file that holds no usable mapping: malformed, empty, not a mapping, binary."""
    return st.one_of(st.sampled_from(MALFORMED_YAML).map(str.encode),
                     NOT_A_MAPPING.map(lambda v: yaml.safe_dump(v).encode()),
                     st.just(b""),
                     st.binary(max_size=32).map(lambda b: b"\xff\xfe" + b))


@HYPOTHESIS
@given(content=file_content())
def test_bad_gains_file(content, place):
    path = place / "gains-file.yaml"
    path.write_bytes(content)
    assert_one_line_error(["train", "--out", str(place / "run"), "--gains", str(path)], f"--gains file {path}:")


@HYPOTHESIS
@given(content=st.one_of(file_content(), st.fixed_dictionaries({"gains": st.just({"lam": 1.0})}).map(
    lambda d: yaml.safe_dump(d).encode()), st.just(b"controller: ctc-pd\ngains: {kp: 30}\n")),
    name=st.sampled_from(["fuzzy-gdo", "all"]))
def test_bad_tuned_gains_file(content, name, place):
    path = place / "tuned-gains.yaml"
    path.write_bytes(content)
    assert_one_line_error(["reproduce", name, "--tiny", "--out", str(place / "rep"), "--tuned-gains", str(path)],
                          f"--tuned-gains {path}")


@pytest.mark.parametrize("name", ["fuzzy-gdo", "all"])
def test_missing_tuned_gains_file(name, tmp_path):
    assert_one_line_error(["reproduce", name, "--out", str(tmp_path), "--tuned-gains", str(tmp_path / "no.yaml")],
                          f"--tuned-gains {tmp_path / 'no.yaml'}: no such file")
    assert_one_line_error(["reproduce", name, "--out", str(tmp_path), "--tuned-gains", str(tmp_path)],
                          "but it is a folder")


def _run_folder(root: Path, config: bytes, vecnormalize: bytes) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "model.zip").write_bytes(b"PK")
    (root / "config.yaml").write_bytes(config)
    (root / "vecnormalize.pkl").write_bytes(vecnormalize)
    return root


def _good_config() -> bytes:
    from armbench.agents.config import TrainConfig

    return yaml.safe_dump({"config": TrainConfig().to_dict()}).encode()


STATISTICS = pickle.dumps(types.SimpleNamespace(obs_rms=types.SimpleNamespace(mean=np.zeros(40))))


@HYPOTHESIS
@given(content=st.one_of(file_content(), st.just(b"config: [1, 2]\n"), st.just(b"status: {finished: true}\n"),
                         st.just(b"config: {robot: puma560, colour: red}\n")))
def test_bad_run_config(content, place):
    run_dir = _run_folder(place / "run-config", content, STATISTICS)
    assert_one_line_error(["evaluate", "--model", str(run_dir)], "--model:", str(run_dir / "config.yaml"))
    for resume in ([], ["--resume"]):  # train --out into a folder with a damaged run in it
        assert_one_line_error(["train", "--out", str(run_dir), *resume], "--out:", str(run_dir / "config.yaml"))


@HYPOTHESIS
@given(cut=st.integers(min_value=0, max_value=len(STATISTICS) - 1))
def test_truncated_vecnormalize(cut, place):
    run_dir = _run_folder(place / "run-pkl", _good_config(), STATISTICS[:cut])
    assert_one_line_error(["evaluate", "--model", str(run_dir)], "--model:", "vecnormalize.pkl",
                          "truncated or not a VecNormalize pickle")


def test_good_inputs_reach_the_work(place, tmp_path):
    """The stubs are reached by inputs that pass every check (so the tests above prove the checks, not the stubs)."""
    run_dir = _run_folder(place / "run-good", _good_config(), STATISTICS)
    with pytest.raises(WorkStarted, match="load_agent"):
        main(["evaluate", "--model", str(run_dir), "--episodes", "2"])
    gains = tmp_path / "gains.yaml"
    gains.write_text("controller: fuzzy-hybrid\ngains: {lam: 2.0}\n", encoding="utf-8")
    with pytest.raises(WorkStarted, match="run_reproductions"):
        main(["reproduce", "fuzzy-gdo", "--tiny", "--out", str(tmp_path / "rep"), "--tuned-gains", str(gains)])
    with pytest.raises(WorkStarted, match="tune"):
        main(["tune", "--robot", "puma560", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--out",
              str(tmp_path / "t")])
    tuned = tmp_path / "tuned.yaml"  # the gains.yaml of armbench tune is a --gains file
    tuned.write_text("robot: puma560\ncontroller: ctc-pd\ngains: {kp: 20.0, kv: 3.0}\n", encoding="utf-8")
    with pytest.raises(WorkStarted, match="train"):
        main(["train", "--out", str(tmp_path / "run"), "--gains", str(tuned)])
    assert_one_line_error(["train", "--out", str(tmp_path / "run"), "--gains", str(tuned), "--base", "pd"],
                          f"--gains file {tuned}: tuned for controller 'ctc-pd', but --base is 'pd'")
    with pytest.raises(WorkStarted, match="export"):
        main(["export-hdl", "--joints", "1", "--no-sim", "--no-synth", "--out", str(tmp_path / "hdl")])


# ---------------------------------------------------------------------------------------------- interrupts, bugs
def test_ctrl_c_is_one_line_and_130(tmp_path, monkeypatch):
    import armbench.experiments.reproduce as reproduce

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "run_reproductions", interrupted)
    code, out, err = run(["reproduce", "ctc-matlab", "--out", str(tmp_path)])
    assert code == 130 and err.strip() == "armbench reproduce: interrupted"


def test_a_bug_keeps_its_traceback(tmp_path, monkeypatch):
    import armbench.experiments.reproduce as reproduce

    def bug(*args, **kwargs):
        raise TypeError("unsupported operand type(s) for +: 'int' and 'str'")

    monkeypatch.setattr(reproduce, "run_reproductions", bug)
    with pytest.raises(TypeError, match="unsupported operand"):
        main(["reproduce", "ctc-matlab", "--out", str(tmp_path)])


def test_traceback_option_shows_expected_errors_too(place):
    with pytest.raises(UsageError, match="is a file"):
        main(["--traceback", "study", "--out", str(place / "a-file")])


@pytest.mark.parametrize("argv", [
    ["study", "--num-cpus", "0"],
    ["reproduce", "fuzzy-gdo", "--tuned-gains", "missing-gains.yaml"],
])
def test_as_a_process(argv, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "armbench.cli", *argv], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert proc.stdout == "" and not list(tmp_path.iterdir())


def _exit_path_job(tmp_path, source: str) -> subprocess.CompletedProcess:
    """Run the job script ``source``, which prints "exit path survived" once its exit path has taken a signal; the
    job must print that line alone and no traceback."""
    script = tmp_path / "job.py"
    script.write_text(source)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.stdout.splitlines() == ["exit path survived"], (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def test_a_signal_on_the_exit_path_is_ignored_once(tmp_path):
    """A job stops on SIGINT and unwinds; a second SIGINT on its way out (after the job's guard ended) is ignored with
    one line, not a traceback; a third ends the process by SIGINT's default action."""
    proc = _exit_path_job(tmp_path, (
        "import os, signal\n"
        "from armbench.core.files import ProcessSignals, StopSignals\n"
        "with ProcessSignals('armbench job'):\n"
        "    try:\n"
        "        with StopSignals('job', unit='step') as stop:\n"
        "            os.kill(os.getpid(), signal.SIGINT)\n"
        "            assert stop.requested\n"
        "            raise KeyboardInterrupt('job stopped')\n"
        "    except KeyboardInterrupt:\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        print('exit path survived', flush=True)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    print('not reached', flush=True)\n"))
    assert "armbench job: SIGINT: already stopping" in proc.stderr, proc.stderr
    assert proc.returncode == -2, proc.stderr


def test_a_signal_after_the_guard_ended_is_ignored(tmp_path):
    """A command stopped by a signal returns from its guard, and the second signal lands on the rest of its way out
    (here before ``sys.exit``; also in the interpreter's own exit, which restores default actions): ignored, the
    exit code stays the command's."""
    proc = _exit_path_job(tmp_path, (
        "import os, signal, sys\n"
        "from armbench.core.files import ProcessSignals\n"
        "def main():\n"
        "    with ProcessSignals('armbench job'):\n"
        "        try:\n"
        "            os.kill(os.getpid(), signal.SIGINT)\n"
        "        except KeyboardInterrupt:\n"
        "            return 130\n"
        "code = main()\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"
        "print('exit path survived', flush=True)\n"
        "sys.exit(code)\n"))
    assert proc.returncode == 130, proc.stderr
