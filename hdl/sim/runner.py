"""Compile VHDL with GHDL and run a cocotb test module against a top level (cocotb 2.x Python runner).

Data passes to the test module through environment variables (``extra_env``), typically the path of an ``.npz``
of stimuli and expected results that the test module reads and an output path it writes.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path


def ghdl_available() -> bool:
    """True when the ``ghdl`` executable is on PATH."""
    return shutil.which("ghdl") is not None


GHDL_MISSING = ("ghdl is not on PATH: install it with `sudo apt-get install ghdl` (Debian/Ubuntu); "
                "elsewhere see https://github.com/ghdl/ghdl/releases")


@dataclasses.dataclass
class SimResult:
    """Outcome of one simulation: ``passed`` when every cocotb test passed; ``log`` is the simulator output."""

    passed: bool
    n_tests: int
    n_failed: int
    log: str
    build_dir: Path
    results_xml: Path | None


def run_cocotb(vhdl_files: Sequence[str | Path], toplevel: str, test_module: str, build_dir: str | Path, *,
               extra_env: Mapping[str, str] | None = None, testcase: str | Sequence[str] | None = None
               ) -> SimResult:
    """Compile ``vhdl_files`` (VHDL-2008, in order) and run the cocotb ``test_module`` on ``toplevel``.

    :param test_module: an importable module name (e.g. ``armbench.hdl.sim.tb_vectors``).
    :param build_dir: where GHDL's work library, logs and ``results.xml`` go (created).
    :returns: a :class:`SimResult`; a compile error gives ``passed=False`` with the GHDL message in ``log``.
    :raises RuntimeError: when ghdl is not installed.
    """
    if not ghdl_available():
        raise RuntimeError(GHDL_MISSING)
    from cocotb_tools.check_results import get_results
    from cocotb_tools.runner import get_runner

    build_dir = Path(build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    build_log = build_dir / "build.log"
    test_log = build_dir / "test.log"
    runner = get_runner("ghdl")
    sources = [Path(f).resolve() for f in vhdl_files]
    try:
        runner.build(sources=sources, hdl_toplevel=toplevel, build_args=["--std=08"], build_dir=build_dir,
                     always=True, log_file=build_log)
    except (Exception, SystemExit) as exc:  # the runner raises on a non-zero GHDL exit; the reason is in the log
        log = build_log.read_text(errors="replace") if build_log.exists() else ""
        return SimResult(False, 0, 0, f"GHDL build failed: {exc}\n{log}", build_dir, None)
    results_xml = build_dir / "results.xml"
    results_xml.unlink(missing_ok=True)
    env = {"PYTHONHASHSEED": "0", **(extra_env or {})}
    try:
        runner.test(test_module=test_module, hdl_toplevel=toplevel, hdl_toplevel_lang="vhdl", testcase=testcase,
                    seed=0, build_dir=build_dir, test_dir=build_dir, results_xml=str(results_xml),
                    test_args=["--std=08"], extra_env=env, log_file=test_log)
    except (Exception, SystemExit) as exc:  # cocotb's runner exits with status 1 when a test fails
        if not results_xml.exists():
            log = test_log.read_text(errors="replace") if test_log.exists() else ""
            return SimResult(False, 0, 0, f"simulation failed: {exc!r}\n{log}", build_dir, None)
    log = test_log.read_text(errors="replace") if test_log.exists() else ""
    if not results_xml.exists():
        return SimResult(False, 0, 0, "no results.xml written\n" + log, build_dir, None)
    n_tests, n_failed = get_results(results_xml)
    return SimResult(n_tests > 0 and n_failed == 0, n_tests, n_failed, log, build_dir, results_xml)


def env_path(name: str) -> Path:
    """In a cocotb test module: the path in environment variable ``name`` (a clear error when it is missing)."""
    value = os.environ.get(name)
    if not value:
        raise RuntimeError(f"environment variable {name} is not set; run this test module through "
                           "armbench.hdl.sim.runner.run_cocotb(..., extra_env={...})")
    return Path(value)


__all__ = ["GHDL_MISSING", "SimResult", "env_path", "ghdl_available", "run_cocotb"]
