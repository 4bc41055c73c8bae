"""Suite-wide settings: the GHDL backend in the header, one GHDL build cache per session."""

from __future__ import annotations

import os

import pytest


def pytest_report_header(config):
    from armbench.hdl.sim.runner import ghdl_available, ghdl_backend

    if not ghdl_available():
        return "ghdl: not installed, the GHDL tests are skipped"
    backend = ghdl_backend()
    hint = "" if backend.compiles else "; ghdl-llvm or ghdl-gcc would simulate several times faster"
    return f"ghdl: {backend.executable} ({backend.name} backend{hint})"


@pytest.fixture(scope="session", autouse=True)
def ghdl_build_cache(tmp_path_factory):
    """Every design is analysed and elaborated once per session, also across pytest-xdist workers (the runner
    keys builds by the hash of their VHDL and locks each one)."""
    from armbench.hdl.sim.runner import CACHE_ENV

    if os.environ.get(CACHE_ENV):  # the caller's own cache
        yield
        return
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's directory, shared by the workers
    os.environ[CACHE_ENV] = str(root / "ghdl-builds")
    try:
        yield
    finally:
        del os.environ[CACHE_ENV]
