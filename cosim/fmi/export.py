"""Export one of our components as an FMI 2.0 co-simulation FMU (pythonfmu).

pythonfmu writes neither units nor ModelStructure dependencies nor
InitialUnknowns, so ``fmpy validate`` rejects its raw output. After the
build, :func:`complete_model_description` rewrites modelDescription.xml
with:

* ``UnitDefinitions`` and a ``unit`` on every Real variable;
* ``min``/``max`` from the ports;
* ``ModelStructure/Outputs`` with each output's direct-feedthrough
  dependencies (indices of the inputs in the expanded ``FEEDTHROUGH``, empty for none);
* ``ModelStructure/InitialUnknowns`` listing the outputs;
* a ``DefaultExperiment`` whose step size is the component's period.

The FMU carries our packages (cosim, controllers, human_models, fmus) in its
resources, so it needs only the third-party packages (numpy, scipy, exudyn,
pinocchio) of the Python that runs it.
"""

from __future__ import annotations

import re
import shutil
import tempfile
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

from ..component import Component
from ..errors import FMUError
from ..ports import Causality
from ..registry import known_components, resolve_class
from .slave_names import PERIOD_PARAMETER

__all__ = ["export_component", "complete_model_description", "validate_fmu"]

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("cosim", "controllers", "human_models", "fmus")


# pythonfmu 0.7's loader (findClass in PySlaveInstance.cpp) releases one
# reference to the slave module's globals dict that it never took, on every
# instantiation; a module without functions then loses its globals after the
# first instance and the second instantiation in the same process crashes.
# Holding extra references keeps the module alive for that many instances.
KEEPALIVE = "_PYTHONFMU_GLOBALS_KEEPALIVE = [globals()] * 100_000  # see cosim.fmi.export.KEEPALIVE"


def _model_name(spec: str | type) -> tuple[str, type[Component]]:
    if isinstance(spec, type):
        cls = spec
        name = next((k for k, v in known_components().items() if v == f"{cls.__module__}:{cls.__qualname__}"), None)
        return name or cls.__name__, cls
    cls = resolve_class(spec, what=f"export {spec}")
    name = spec if ":" not in spec else cls.__name__
    return name, cls


def export_component(spec: str | type, out_dir: str | Path, stop_time: float = 1.0) -> Path:
    """Build ``<out_dir>/<name>.fmu`` for a built-in name, ``module:Class`` or class.

    Returns
    -------
    Path
        The FMU file, already completed and checked with ``fmpy validate``.
    """
    from pythonfmu.builder import FmuBuilder

    name, cls = _model_name(spec)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise FMUError(f"export {spec}: model name {name!r} is not a valid FMI modelIdentifier")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim_export_") as tmp:
        tmpd = Path(tmp)
        script = tmpd / f"{name}.py"
        script.write_text(
            "from cosim.fmi.slave import ComponentSlave\n"
            f"{KEEPALIVE}\n"
            f"from {cls.__module__} import {cls.__qualname__} as _Component\n\n\n"
            f"class {name}(ComponentSlave):\n"
            "    component_class = _Component\n"
            f"    fmu_model_name = {name!r}\n"
        )
        project = []
        for pkg in PACKAGES:
            src = ROOT / pkg
            if src.is_dir():
                dst = tmpd / "pkgs" / pkg
                shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.fmu"))
                project.append(dst)
        fmu = Path(
            FmuBuilder.build_FMU(
                script,
                dest=out_dir,
                project_files=project,
                canHandleVariableCommunicationStepSize=True,
                needsExecutionTool=True,
            )
        )
    complete_model_description(fmu, cls, stop_time=stop_time)
    problems = validate_fmu(fmu)
    if problems:
        raise FMUError(f"export {spec}: {fmu} does not validate: {'; '.join(problems)}")
    return fmu


def _fmt(v: float) -> str:
    return repr(float(v))


def complete_model_description(fmu: Path, cls: type[Component], stop_time: float = 1.0) -> None:
    """Add units, min/max, ModelStructure and DefaultExperiment to an FMU built by pythonfmu."""
    comp = cls(name="describe")
    with zipfile.ZipFile(fmu) as zf:
        entries = {i.filename: zf.read(i.filename) for i in zf.infolist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    mvars = root.find("ModelVariables")
    index: dict[str, int] = {}
    units: list[str] = []
    for i, sv in enumerate(mvars.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = i
        typ = sv.find("Real")
        if name == PERIOD_PARAMETER:
            typ.set("unit", "s")
            typ.set("min", "1e-09")
            typ.set("start", _fmt(comp.period_ns / 1e9))
            sv.set("initial", "exact")
            if "s" not in units:
                units.append("s")
            continue
        port = comp.ports[name]
        if typ is not None:
            typ.set("unit", port.unit)
            if typ.get("start") is not None:
                # pythonfmu writes 16 significant digits, which does not round-trip every double
                typ.set("start", _fmt(comp.p[name] if port.causality is Causality.PARAMETER else port.start))
            if port.unit not in units:
                units.append(port.unit)
            if port.min is not None:
                typ.set("min", _fmt(port.min))
            if port.max is not None:
                typ.set("max", _fmt(port.max))
        if port.causality is Causality.PARAMETER:
            sv.set("initial", "exact")
        elif port.causality is Causality.OUTPUT:
            # the port's start value, as the native component has before it is
            # initialized: a component initialized earlier in the order reads it
            sv.set("initial", "approx")
            elem = next(iter(sv))
            if port.type.value == "Boolean":
                elem.set("start", "true" if port.start else "false")
            elif port.type.value == "Integer":
                elem.set("start", str(int(port.start)))
            else:
                elem.set("start", _fmt(port.start))
    # UnitDefinitions must precede ModelVariables (schema order)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    udefs = ET.Element("UnitDefinitions")
    for u in units:
        ET.SubElement(udefs, "Unit", name=u)
    children = list(root)
    pos = next(i for i, c in enumerate(children) if c.tag in ("LogCategories", "DefaultExperiment", "ModelVariables"))
    root.insert(pos, udefs)
    # DefaultExperiment precedes ModelVariables
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    dexp = ET.Element(
        "DefaultExperiment", startTime="0", stopTime=_fmt(stop_time), stepSize=_fmt(comp.period_ns / 1e9)
    )
    root.insert(list(root).index(mvars), dexp)
    for old in root.findall("ModelStructure"):
        root.remove(old)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for p in comp.output_ports:
        deps = comp.feedthrough.get(p.name, ())
        ET.SubElement(
            outs,
            "Unknown",
            index=str(index[p.name]),
            dependencies=" ".join(str(index[d]) for d in deps),
            dependenciesKind=" ".join("dependent" for _ in deps),
        )
    inits = ET.SubElement(ms, "InitialUnknowns")
    for p in comp.output_ports:
        ET.SubElement(inits, "Unknown", index=str(index[p.name]))
    ET.indent(root)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    tmp.replace(fmu)


def validate_fmu(fmu: str | Path) -> list[str]:
    """Problems reported by ``fmpy validate`` (empty when the FMU is valid)."""
    from fmpy.validation import validate_fmu as _validate

    return list(_validate(str(fmu)))
