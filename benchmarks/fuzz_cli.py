"""Fuzz the ``armbench`` command line with bad invocations: each must end in exit code 2 and one line on stderr
(``armbench <command>: error: …``), with no traceback and before any work starts.

The invocations (several hundred) cover every numeric option of every subcommand with values out of range, not a
number, NaN and ±inf; every output option pointing at a file, under a file, at "" or where no folder can be made;
malformed, empty, binary and non-mapping files for ``train --gains``, ``reproduce --tuned-gains`` and an
``evaluate --model`` run folder's ``config.yaml``; truncated ``vecnormalize.pkl`` files; bad choices and unknown
options; and random garbage values (seeded). The CLI runs in-process (``armbench.cli.main``) in a scratch folder;
the entry points that do the work are replaced by a stub, so an accepted bad input shows up as "work started"
instead of running.

Each invocation is classed as

- ``ok``: exit code 2, one line on stderr starting ``armbench``, no traceback;
- ``traceback``: an exception escaped ``main`` or stderr holds a traceback;
- ``silent``: a silent acceptance (exit code 0, or the work started on a bad input);
- ``other``: any other exit code or more than one line on stderr.

    .venv/bin/python benchmarks/fuzz_cli.py                 # all cases, figures and the failures
    .venv/bin/python benchmarks/fuzz_cli.py --random 500 --seed 1 --show 10
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import pickle
import random
import sys
import tempfile
import time
import types
from collections import Counter
from pathlib import Path


class WorkStarted(BaseException):  # noqa: N818 - a signal: no handler of the CLI may catch it
    """Raised by the stubbed work entry points."""


#: the entry points that do a command's work (module, attribute)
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

TUNE = ["tune", "--robot", "puma560", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--out", "tuned"]
#: (command line without the option, option, kind of value)
NUMERIC = [
    (["study"], "--num-cpus", "int>=1"), (["study"], "--seeds", "int>=2"),
    (["reproduce", "ctc-matlab"], "--seeds", "int>=1"),
    (["evaluate", "--model", "m"], "--episodes", "int>=2"), (["evaluate", "--model", "m"], "--seed-start", "int>=0"),
    (["train", "--out", "r"], "--timesteps", "int>=1"), (["train", "--out", "r"], "--seed", "int>=0"),
    (["train", "--out", "r"], "--n-envs", "int>=1"), (["train", "--out", "r"], "--alpha", "(0,1]"),
    (["train", "--out", "r"], "--control-dt", ">0"),
    (TUNE, "--bound-factor", ">1"), (TUNE, "--iterations", "int>=1"), (TUNE, "--lr", ">0"), (TUNE, "--eps", ">0"),
    (TUNE, "--particles", "int>=2"), (TUNE, "--seeds", "int>=1"), (TUNE, "--held-out", "int>=1"),
    (TUNE, "--seed", "int>=0"),
    (["export-hdl"], "--joints", "int>=1"), (["export-hdl"], "--reuse", "int>=1"),
    (["export-hdl"], "--clock-mhz", ">0"), (["export-hdl"], "--input-width", "int>=2"),
    (["export-hdl"], "--width", "int>=2"), (["export-hdl"], "--output-width", "int>=2"),
    (["export-hdl"], "--max-width", "int>=2"), (["export-hdl"], "--gain-digits", "int>=0"),
    (["export-hdl"], "--vectors", "int>=8"), (["export-hdl"], "--seconds", ">0"), (["export-hdl"], "--seed", "int>=0"),
]
GARBAGE = ["", " ", "abc", "1,5", "0x10", "two", "1e", "--", "5 6", "½", "nan", "NaN", "-nan", "inf", "-inf",
           "Infinity", "1e999", "-1e999"]
#: commands that write files, before their output option
OUT = [(TUNE[:-2] + ["--quiet"], "--out"), (["evaluate", "--model", "m"], "--out"),
       (["reproduce", "ctc-matlab", "--tiny"], "--out"), (["reproduce", "all"], "--out"),
       (["train", "--robot", "prob"], "--out"), (["study", "--robots", "puma560", "--seeds", "2"], "--out"),
       (["export-hdl", "--joints", "1"], "--out"), (["models", "puma560"], "--out")]
MALFORMED_YAML = ["a: [1,\n", "a: b: c\n", "\tkp: 1\n", "kp: 'unterminated\n", "{kp: 1\n", "- a\nb: c\n",
                  "@kp: 1\n", "kp: *nowhere\n", "%YAML 9.9\n---\n"]
NOT_A_MAPPING = ["", "\n", "# only a comment\n", "null\n", "42\n", "3.5\n", "true\n", "just text\n", "- 1\n- 2\n",
                 "[kp, kv]\n", "'a string'\n", "{}\n"]
BINARY = [b"\xff\xfe\x00\x01", b"\x80abc", bytes(range(256))]


def bad_values(kind: str) -> list[str]:
    """Values option kind ``kind`` must refuse."""
    if kind.startswith("int>="):
        low = int(kind[5:])
        return [str(low - 1), str(low - 2), str(-10 ** 6), "1.5", f"{low}.0", "1e3", *GARBAGE]
    low = {">0": 0.0, ">1": 1.0, "(0,1]": 0.0}[kind]
    out = [repr(low), repr(low - 1e-9), repr(-abs(low) - 5.0), *GARBAGE]
    return out + (["1.0000001", "2", "1e9"] if kind == "(0,1]" else [])


def build_cases(root: Path, n_random: int, seed: int) -> list[tuple[str, list[str]]]:
    """(group, argv) of every bad invocation; files are written under ``root``."""
    cases: list[tuple[str, list[str]]] = []
    for argv, option, kind in NUMERIC:
        cases += [("numeric", [*argv, f"{option}={v}"]) for v in bad_values(kind)]

    a_file = root / "a-file"
    a_file.write_text("a file\n", encoding="utf-8")
    for argv, option in OUT:
        outs = [str(a_file / "sub"), str(a_file / "x" / "y" / "z"), "", "/proc/armbench-fuzz/out"]
        outs.append(str(root) if argv[0] == "models" else str(a_file))  # models --out names a file
        cases += [("out", [*argv, f"{option}={o}"]) for o in outs]

    contents = [t.encode() for t in MALFORMED_YAML + NOT_A_MAPPING] + BINARY
    for i, content in enumerate(contents):
        gains = root / f"gains-{i}.yaml"
        gains.write_bytes(content)
        if content.strip() != b"{}":  # an empty mapping is a valid --gains (no overrides)
            cases.append(("files", ["train", "--out", str(root / "run"), "--gains", str(gains)]))
        for name in ("fuzzy-gdo", "all"):
            cases.append(("files", ["reproduce", name, "--out", str(root / "rep"), "--tuned-gains", str(gains)]))
        run = _run_folder(root / f"run-config-{i}", content, _statistics())
        cases.append(("files", ["evaluate", "--model", str(run)]))
        cases += [("files", ["train", "--out", str(run), *resume]) for resume in ([], ["--resume"])]
    wrong = root / "wrong-controller.yaml"
    wrong.write_text("controller: ctc-pd\ngains: {kp: 30}\n", encoding="utf-8")
    cases += [("files", ["reproduce", "fuzzy-gdo", "--tuned-gains", str(p)])
              for p in (wrong, root / "missing.yaml", root)]
    cases.append(("files", ["reproduce", "ctc-matlab", "--tuned-gains", str(wrong)]))  # not read by ctc-matlab
    stats = _statistics()
    for cut in sorted({0, 1, 2, len(stats) // 3, len(stats) // 2, len(stats) - 2, len(stats) - 1}):
        run = _run_folder(root / f"run-pkl-{cut}", _good_config(), stats[:cut])
        cases.append(("files", ["evaluate", "--model", str(run)]))
    cases += [("files", ["evaluate", "--model", m]) for m in ("", str(root / "nowhere"), str(a_file),
                                                             str(root / "run-pkl-0" / "best_model.zip"))]
    cases += [("files", ["train", "--out", str(root / "r2"), "--gains", g]) for g in ("kp", "=3", "kp=[1,", ",")]

    cases += [("choices", argv) for argv in (
        [], ["fly"], ["study", "--robots", "ur5"], ["train", "--out", "r", "--algo", "dqn"],
        ["export-hdl", "--robot", "ur5"], ["reproduce", "seed003"], ["tune", "--robot", "puma560"],
        ["export-hdl", "--controller", "lqr"], ["export-hdl", "--scenario", "windy"], ["export-hdl", "--joints", "7"],
        ["export-hdl", "--controller", "policy:" + str(root / "nowhere")], ["study", "--controllers", "lqr"],
        ["study", "--profile", "huge"], ["evaluate", "--model", "m", "--scenario", "windy"],
        ["study", "--frobnicate"], ["models", "ur5"], [*TUNE[:-2], "--out", "o", "--method", "newton"],
        ["tune", "--robot", "prob", "--controller", "ctc-pd", "--task", "tiny-puma-step", "--out", "o"],
        ["tune", "--robot", "puma560", "--controller", "nope", "--task", "tiny-puma-step", "--out", "o"],
        ["train", "--out", "r", "--base", "nope"], ["train", "--out", "r", "--scenario", "windy"],
    )]

    rng = random.Random(seed)
    alphabet = "0123456789.-+eE nNaIif,_x"
    for _ in range(n_random):
        argv, option, kind = rng.choice(NUMERIC)
        value = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 6)))
        if _acceptable(value, kind):
            continue
        cases.append(("random", [*argv, f"{option}={value}"]))
    return cases


def _acceptable(text: str, kind: str) -> bool:
    """Whether ``text`` is a good value of option kind ``kind`` (the random part keeps only bad ones)."""
    import math

    try:
        if kind.startswith("int>="):
            return int(text.strip()) >= int(kind[5:])
        value = float(text.strip())
    except ValueError:
        return False
    if not math.isfinite(value):
        return False
    return value > 1.0 if kind == ">1" else (0.0 < value <= 1.0 if kind == "(0,1]" else value > 0.0)


def _statistics() -> bytes:
    import numpy as np

    return pickle.dumps(types.SimpleNamespace(obs_rms=types.SimpleNamespace(mean=np.zeros(40))))


def _good_config() -> bytes:
    import yaml
    from armbench.agents.config import TrainConfig

    return yaml.safe_dump({"config": TrainConfig().to_dict()}).encode()


def _run_folder(folder: Path, config: bytes, vecnormalize: bytes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.zip").write_bytes(b"PK")
    (folder / "config.yaml").write_bytes(config)
    (folder / "vecnormalize.pkl").write_bytes(vecnormalize)
    return folder


def run_case(argv: list[str]) -> tuple[str, int | str, str]:
    """(class, exit code or exception name, stderr) of one invocation (module docstring for the classes)."""
    from armbench.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code: int | str = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except WorkStarted as exc:
            return "silent", f"work started: {exc}", err.getvalue()
        except BaseException as exc:  # noqa: BLE001 - an escaped exception is what this script counts
            return "traceback", type(exc).__name__, f"{type(exc).__name__}: {exc}"
    text = err.getvalue()
    lines = text.strip().splitlines()
    if "Traceback" in text:
        return "traceback", code, text
    if code == 0:
        return "silent", code, text
    if code == 2 and len(lines) == 1 and lines[0].startswith("armbench"):
        return "ok", code, text
    return "other", code, text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--random", type=int, default=150, help="random garbage values on top (default 150)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random part (default 0)")
    parser.add_argument("--show", type=int, default=0, help="print this many sample error lines of each group")
    args = parser.parse_args()

    t0 = time.perf_counter()
    for module, attr in WORK:
        def stub(*a, _name=f"{module}.{attr}", **k):
            raise WorkStarted(_name)

        setattr(importlib.import_module(module), attr, stub)
    with tempfile.TemporaryDirectory(prefix="armbench-fuzz-") as tmp:
        root = Path(tmp)
        (root / "cwd").mkdir()
        os.chdir(root / "cwd")  # default output folders (runs/…, build/hdl) land in the scratch folder
        cases = build_cases(root, args.random, args.seed)
        results = [(group, argv, *run_case(argv)) for group, argv in cases]
        os.chdir(Path(__file__).resolve().parent)
    counts = Counter(r[2] for r in results)
    groups = Counter(r[0] for r in results)
    print(f"armbench CLI fuzz: {len(results)} bad invocations in {time.perf_counter() - t0:.1f} s "
          f"({', '.join(f'{g} {n}' for g, n in groups.items())})")
    print(f"  ok (exit 2, one line, no traceback): {counts['ok']}")
    print(f"  tracebacks:                          {counts['traceback']}")
    print(f"  silent acceptances (exit 0 / work):  {counts['silent']}")
    print(f"  other (exit code or several lines):  {counts['other']}")
    bad = [r for r in results if r[2] != "ok"]
    for _group, argv, cls, code, err in bad[:30]:
        print(f"\n[{cls}] armbench {' '.join(argv)}  -> {code}\n    " + err.strip().replace("\n", "\n    "))
    if args.show:
        for group in groups:
            print(f"\n{group}:")
            for _, argv, _, _, err in [r for r in results if r[0] == group][:args.show]:
                print(f"  armbench {' '.join(argv)}\n    {err.strip()}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
