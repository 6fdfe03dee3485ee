"""Export derives what an FMU carries: a user's package outside the repository exports and runs like ours.

Also: the FMU cache lives in the user's cache folder and is keyed by the
digest of exactly the packed sources.
"""

from __future__ import annotations

import sys
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.fmi.export import export_component, fmu_cache_dir, packed_packages, source_digest

COMPONENT = '''
"""A user's component: twice the input plus an offset."""

from cosim.component import Component
from cosim.ports import inp, out, par

from {helpers} import twice


class Doubler(Component):
    """y = 2 x + offset, with direct feedthrough.

    Ports
    -----
    x : input [m]
    y : output [m]
    offset : parameter [m]
    """

    PORTS = (
        inp("x", "m", 0.0, "input"),
        out("y", "m", 0.0, "twice the input plus the offset"),
        par("offset", "m", 0.0, "added to twice the input"),
    )
    PERIOD_NS = 10_000_000
    FEEDTHROUGH = {{"y": ("x",)}}

    def _initialize(self, start_ns: int) -> None:
        self._write()

    def _write(self) -> None:
        self.y[0] = twice(self.u[0]) + self.p["offset"]

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._write()
'''


@pytest.fixture
def user_package(tmp_path):
    """Two first-party packages of a user, in a folder outside the repository: (folder, package, helpers)."""
    tag = uuid.uuid4().hex[:8]
    pkg, helpers = f"labcomp_{tag}", f"labhelpers_{tag}"
    ext = tmp_path / "ext"
    (ext / pkg).mkdir(parents=True)
    (ext / pkg / "__init__.py").write_text("")
    (ext / pkg / "doubler.py").write_text(COMPONENT.format(helpers=helpers))
    (ext / helpers).mkdir()
    (ext / helpers / "__init__.py").write_text("def twice(v):\n    return 2.0 * v\n")
    (ext / "unrelated.py").write_text("X = 1\n")
    sys.path.insert(0, str(ext))
    try:
        yield ext, pkg, helpers
    finally:
        if str(ext) in sys.path:
            sys.path.remove(str(ext))
        for name in [m for m in sys.modules if m.startswith((pkg, helpers))]:
            del sys.modules[name]


def _doubler(pkg: str) -> type:
    from cosim.registry import resolve_class

    return resolve_class(f"{pkg}.doubler:Doubler")


def test_packed_packages_are_derived_from_the_imports(user_package):
    ext, pkg, helpers = user_package
    packed = dict(packed_packages(_doubler(pkg)))
    assert sorted(packed) == sorted(["cosim", pkg, helpers])
    assert packed[pkg] == (ext / pkg).resolve()


def test_a_product_component_packs_the_product_packages():
    from fmus.examples import Gain

    assert [name for name, _ in packed_packages(Gain)] == ["controllers", "cosim", "fmus", "human_models"]


def test_a_user_component_exports_and_runs_in_fmpy(user_package, tmp_path):
    """The FMU brings its packages: it runs after the user's folder has left sys.path."""
    from fmpy import simulate_fmu

    ext, pkg, helpers = user_package
    fmu = export_component(f"{pkg}.doubler:Doubler", tmp_path / "out")
    names = zipfile.ZipFile(fmu).namelist()
    tops = {n.split("/")[1] for n in names if n.startswith("resources/") and n.count("/") > 1}
    assert {pkg, helpers, "cosim"} <= tops
    assert not tops & {"fmus", "controllers", "human_models"}
    # the FMU must import the user's packages from its own resources
    sys.path.remove(str(ext))
    for name in [m for m in sys.modules if m.startswith((pkg, helpers))]:
        del sys.modules[name]
    signal = np.array([(0.0, 1.5), (1.0, 1.5)], dtype=[("time", np.float64), ("x", np.float64)])
    res = simulate_fmu(str(fmu), stop_time=0.05, step_size=0.01, input=signal, start_values={"offset": 0.25})
    assert np.array_equal(res["y"][1:], np.full(len(res) - 1, 3.25))


def test_digest_covers_the_packed_files_only(user_package):
    ext, pkg, helpers = user_package
    cls = _doubler(pkg)
    before = source_digest(cls)
    (ext / "unrelated.py").write_text("X = 2\n")
    assert source_digest(cls) == before
    (ext / helpers / "__init__.py").write_text("def twice(v):\n    return v + v\n")
    assert source_digest(cls) != before


def test_exported_fmu_is_cached_under_the_digest(user_package, tmp_path, monkeypatch):
    from cosim.scenario.runner import exported_fmu

    ext, pkg, helpers = user_package
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path / "cache"))
    cls = _doubler(pkg)
    path = exported_fmu(cls)
    assert path == tmp_path / "cache" / source_digest(cls) / "Doubler.fmu"
    built = path.stat().st_mtime_ns
    assert exported_fmu(cls) == path
    assert path.stat().st_mtime_ns == built


def test_cache_folder_follows_xdg_and_the_override(tmp_path, monkeypatch):
    monkeypatch.delenv("COSIM_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert fmu_cache_dir() == tmp_path / "home" / ".cache" / "rehab-cosim" / "fmus"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fmu_cache_dir() == tmp_path / "xdg" / "rehab-cosim" / "fmus"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # XDG: a relative path is invalid
    assert fmu_cache_dir() == tmp_path / "home" / ".cache" / "rehab-cosim" / "fmus"
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path / "mine"))
    assert fmu_cache_dir() == tmp_path / "mine"


def test_an_installed_product_packs_the_packages_of_its_distribution(monkeypatch):
    """From site-packages, location says nothing: fmus brings the other packages of rehab-cosim."""
    from cosim.fmi import export
    from fmus.examples import Gain

    root = Path(export.__file__).resolve().parents[2]
    real = export._installed_dirs()
    monkeypatch.setattr(export, "_installed_dirs", lambda: (root, *real))
    export._packed.cache_clear()
    try:
        assert [name for name, _ in packed_packages(Gain)] == ["controllers", "cosim", "fmus", "human_models"]
    finally:
        monkeypatch.undo()
        export._packed.cache_clear()


def test_an_installed_user_package_of_no_distribution_packs_itself_and_cosim(user_package, monkeypatch):
    from cosim.fmi import export

    ext, pkg, helpers = user_package
    real = export._installed_dirs()
    monkeypatch.setattr(export, "_installed_dirs", lambda: (ext.resolve(), *real))
    export._packed.cache_clear()
    try:
        # the helper package is installed too and of no distribution of the packed ones: not packed
        assert [name for name, _ in packed_packages(_doubler(pkg))] == sorted(["cosim", pkg])
    finally:
        monkeypatch.undo()
        export._packed.cache_clear()


def test_a_package_of_another_distribution_is_a_dependency_not_packed(user_package, monkeypatch):
    """Outside site-packages (e.g. on PYTHONPATH) but with its own metadata: installed where the FMU runs."""
    from cosim.fmi import export

    ext, pkg, helpers = user_package
    real = export._distributions_of()
    monkeypatch.setattr(export, "_distributions_of", lambda: {**real, helpers: frozenset({"labtools"})})
    export._packed.cache_clear()
    try:
        assert [name for name, _ in packed_packages(_doubler(pkg))] == sorted(["cosim", pkg])
    finally:
        monkeypatch.undo()
        export._packed.cache_clear()
