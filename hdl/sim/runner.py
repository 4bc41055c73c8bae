"""Compile VHDL with GHDL and run a cocotb test module against a top level (cocotb 2.x Python runner).

Data passes to the test module through environment variables (``extra_env``), typically the path of an ``.npz``
of stimuli and expected results that the test module reads and an output path it writes.

The GHDL backend is the fastest one installed (:func:`ghdl_backend`): Debian's ``ghdl-llvm`` or ``ghdl-gcc``
compile the design to native code once and simulate several times faster than ``mcode``; the results are the
same. A design is analysed (and, on a compiling backend, elaborated) once per VHDL text: builds are kept in a
directory keyed by a hash of the sources and the GHDL command, under ``$ARMBENCH_GHDL_CACHE`` when it is set (the
test suite shares one per session), otherwise in the caller's build directory.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import os
import shutil
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path


def ghdl_available() -> bool:
    """True when the ``ghdl`` executable is on PATH."""
    return shutil.which("ghdl") is not None


GHDL_MISSING = ("ghdl is not on PATH: install it with `sudo apt-get install ghdl` (Debian/Ubuntu); "
                "elsewhere see https://github.com/ghdl/ghdl/releases")
#: environment variable: the directory where GHDL builds are kept and shared (by the hash of their sources)
CACHE_ENV = "ARMBENCH_GHDL_CACHE"
#: environment variable: force a GHDL backend ("mcode", "llvm" or "gcc"); default: the fastest installed
BACKEND_ENV = "ARMBENCH_GHDL_BACKEND"
# analysis options; -O2 only matters to the compiling backends (a long simulation gains more than it costs)
GHDL_FLAGS = ("--std=08",)
GHDL_OPT_FLAGS = ("-O2",)


@dataclasses.dataclass(frozen=True)
class GhdlBackend:
    """A GHDL executable and its code generator (``mcode`` interprets at ``-r``; the others build a program)."""

    executable: str
    name: str
    version: str

    @property
    def compiles(self) -> bool:
        return self.name != "mcode"


@functools.cache
def _backend(executable: str) -> GhdlBackend:
    version = subprocess.run([executable, "--version"], check=True, text=True, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT).stdout
    generator = next((line.strip().lower() for line in version.splitlines() if "code generator" in line), "")
    name = "mcode" if "mcode" in generator or not generator else generator.split()[0]
    return GhdlBackend(executable, name, version.splitlines()[0] if version else "")


def ghdl_backend() -> GhdlBackend:
    """The backend simulations use: ``$ARMBENCH_GHDL_BACKEND`` if set, else ``ghdl-llvm`` or ``ghdl-gcc`` when
    installed beside ``ghdl`` (Debian's packages), else ``ghdl`` itself.

    :raises RuntimeError: ghdl is not installed, or the requested backend is not."""
    if not ghdl_available():
        raise RuntimeError(GHDL_MISSING)
    wanted = os.environ.get(BACKEND_ENV)
    if wanted:
        exe = shutil.which(f"ghdl-{wanted}")
        if exe is None:
            raise RuntimeError(f"{BACKEND_ENV}={wanted}: ghdl-{wanted} is not installed "
                               f"(Debian: sudo apt-get install ghdl-{wanted})")
        return _backend(exe)
    for name in ("llvm", "gcc"):
        if exe := shutil.which(f"ghdl-{name}"):
            return _backend(exe)
    return _backend(shutil.which("ghdl"))


@dataclasses.dataclass
class SimResult:
    """Outcome of one simulation: ``passed`` when every cocotb test passed; ``log`` is the simulator output."""

    passed: bool
    n_tests: int
    n_failed: int
    log: str
    build_dir: Path
    results_xml: Path | None


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` (pytest-xdist workers may build the same design at the same time)."""
    with path.open("a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run(cmd: Sequence[str], cwd: Path) -> tuple[bool, str]:
    proc = subprocess.run(list(cmd), cwd=cwd, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    return proc.returncode == 0, f"$ {' '.join(cmd)}\n{proc.stdout}"


def build(vhdl_files: Sequence[str | Path], toplevel: str, build_root: str | Path) -> tuple[Path | None, str]:
    """Analyse (and elaborate, on a compiling backend) ``vhdl_files`` once: (build directory, GHDL log).

    The build directory ``build_root/<toplevel>-<hash>`` is reused by every later call with the same sources
    and backend; the directory is None when GHDL failed (the reason is in the log)."""
    backend = ghdl_backend()
    sources = [Path(f).resolve() for f in vhdl_files]
    texts = [p.read_bytes() for p in sources]
    flags = [*GHDL_FLAGS, *(GHDL_OPT_FLAGS if backend.compiles else ())]
    key = hashlib.sha256(repr((backend.executable, backend.version, flags, toplevel,
                               [p.name for p in sources])).encode())
    for text in texts:
        key.update(hashlib.sha256(text).digest())
    root = Path(build_root).resolve()
    root.mkdir(parents=True, exist_ok=True)
    out = root / f"{toplevel}-{key.hexdigest()[:20]}"
    with _locked(root / f"{out.name}.lock"):
        done = out / "built.log"
        if done.exists():
            return out, done.read_text(errors="replace")
        shutil.rmtree(out, ignore_errors=True)
        (out / "src").mkdir(parents=True)
        copies = []  # mcode reads the sources again when it elaborates: keep them beside the library
        for k, (path, text) in enumerate(zip(sources, texts, strict=True)):
            copy = out / "src" / f"{k}_{path.name}"
            copy.write_bytes(text)
            copies.append(str(copy))
        cmds = [[backend.executable, "-a", *flags, f"--workdir={out}", *copies]]
        if backend.compiles:
            cmds.append([backend.executable, "-e", *flags, f"--workdir={out}", "-o", str(out / "sim"), toplevel])
        log = ""
        for cmd in cmds:
            ok, text = _run(cmd, out)
            log += text
            if not ok:
                return None, log
        done.write_text(log)
        return out, log


def _sim_command(backend: GhdlBackend, built: Path, toplevel: str) -> list[str]:
    """The simulator command of a build (cocotb's VPI library appended by the runner)."""
    if backend.compiles:
        return [str(built / "sim")]
    return [backend.executable, "-r", *GHDL_FLAGS, f"--workdir={built}", toplevel]


def _cocotb_runner(command: list[str]):
    """cocotb's GHDL runner (its environment for the embedded Python) running ``command`` for the test."""
    import cocotb_tools.config
    from cocotb_tools.runner import Ghdl

    class PrebuiltGhdl(Ghdl):
        def _test_command(self):
            return [[*command, "--vpi=" + cocotb_tools.config.lib_entry("vpi", "ghdl"), *self.test_args]]

    return PrebuiltGhdl()


def run_cocotb(vhdl_files: Sequence[str | Path], toplevel: str, test_module: str, build_dir: str | Path, *,
               extra_env: Mapping[str, str] | None = None, testcase: str | Sequence[str] | None = None,
               build_root: str | Path | None = None) -> SimResult:
    """Compile ``vhdl_files`` (VHDL-2008, in order) and run the cocotb ``test_module`` on ``toplevel``.

    :param test_module: an importable module name (e.g. ``armbench.hdl.sim.tb_vectors``).
    :param build_dir: where the logs and ``results.xml`` go (created).
    :param build_root: where the GHDL build is kept (see :func:`build`; several runs of one design can share
        it): ``$ARMBENCH_GHDL_CACHE`` when set, else this, else ``build_dir/build``.
    :returns: a :class:`SimResult`; a compile error gives ``passed=False`` with the GHDL message in ``log``.
    :raises RuntimeError: when ghdl is not installed.
    """
    backend = ghdl_backend()
    from cocotb_tools.check_results import get_results

    build_dir = Path(build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    build_log = build_dir / "build.log"
    test_log = build_dir / "test.log"
    built, log = build(vhdl_files, toplevel, os.environ.get(CACHE_ENV) or build_root or build_dir / "build")
    build_log.write_text(log)
    if built is None:
        return SimResult(False, 0, 0, f"GHDL build failed\n{log}", build_dir, None)
    results_xml = build_dir / "results.xml"
    results_xml.unlink(missing_ok=True)
    # cocotb rewrites the asserts of every module imported in the simulator by default (numpy, the envs, ...),
    # which costs seconds per run, and more without .pyc files: rewrite the test module's only
    env = {"PYTHONHASHSEED": "0", "COCOTB_REWRITE_ASSERTION_FILES": test_module.rsplit(".", 1)[-1] + ".py",
           **(extra_env or {})}
    runner = _cocotb_runner(_sim_command(backend, built, toplevel))
    try:
        runner.test(test_module=test_module, hdl_toplevel=toplevel, hdl_toplevel_lang="vhdl", testcase=testcase,
                    seed=0, build_dir=built, test_dir=build_dir, results_xml=str(results_xml),
                    extra_env=env, log_file=test_log)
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


__all__ = ["BACKEND_ENV", "CACHE_ENV", "GHDL_MISSING", "GhdlBackend", "SimResult", "build", "env_path",
           "ghdl_available", "ghdl_backend", "run_cocotb"]
