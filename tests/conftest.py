"""Shared fixtures: FMUs built once per test session, leak checks; hypothesis profiles."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from hypothesis import settings

# `make test` draws the same hypothesis examples every run, so a result is reproducible and a
# submission is not failed by an example nobody drew before; HYPOTHESIS_PROFILE=explore draws new
# ones each run (do that when changing a codec or a solver, and keep what it finds as a test).
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ROOT / "tests" / "fmu_sources"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def exported(fmu_dir):
    """Export one of our components (built-in name) once per session."""
    from cosim.fmi.export import export_component

    cache: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in cache:
            cache[name] = export_component(name, fmu_dir / "exported")
        return cache[name]

    return get


@pytest.fixture(scope="session")
def foreign(fmu_dir):
    """Build a foreign FMU from tests/fmu_sources (C with gcc, pythonfmu or pythonfmu3; not our exporter)."""
    cache: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in cache and name.startswith("c_"):
            import sys

            sys.path.insert(0, str(SOURCES))
            try:
                from build_c_fmu import build_c_fmu
            finally:
                sys.path.remove(str(SOURCES))
            cache[name] = build_c_fmu(name, fmu_dir / "foreign")
        if name not in cache:
            src = SOURCES / f"{name}.py"
            if name.endswith("3"):
                from pythonfmu3.builder import FmuBuilder
            else:
                from pythonfmu.builder import FmuBuilder
            cache[name] = Path(FmuBuilder.build_FMU(src, dest=fmu_dir / "foreign"))
        return cache[name]

    return get


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """A test that leaves a thread running fails."""
    before = set(threading.enumerate())
    yield
    leaked = [t for t in threading.enumerate() if t not in before and t.is_alive() and not t.daemon]
    for t in leaked:
        t.join(timeout=2.0)
    leaked = [t.name for t in leaked if t.is_alive()]
    assert leaked == [], f"threads leaked: {leaked}"
