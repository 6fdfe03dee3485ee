"""Every registered component documents itself: a docstring with a Ports
section naming every port, and a unit and a description on every port."""

from __future__ import annotations

import pytest

from cosim.registry import known_components, resolve_class

NAMES = sorted(known_components())


@pytest.mark.parametrize("name", NAMES)
def test_component_documents_its_ports(name):
    cls = resolve_class(name)
    doc = cls.__doc__ or ""
    assert "Ports" in doc, f"{name}: class docstring has no Ports section"
    comp = cls(name=name)
    undocumented = [p.name for p in comp.ports.values() if not p.description.strip()]
    assert undocumented == [], f"{name}: ports without description"
    no_unit = [p.name for p in comp.ports.values() if not p.unit]
    assert no_unit == []
    missing_in_doc = [p.name for p in comp.ports.values() if p.name not in doc and not _covered_by_pattern(p.name, doc)]
    assert missing_in_doc == [], f"{name}: ports not named in the docstring"


def _covered_by_pattern(port: str, doc: str) -> bool:
    """A docstring may document a family of ports with a placeholder, e.g. ``q_*`` or ``a_<muscle>``."""
    for sep in ("_", ""):
        head = port.rsplit("_", 1)[0] if "_" in port else port
        for placeholder in ("*", "<"):
            if f"{head}{sep}{placeholder}" in doc or f"{head}_{placeholder}" in doc:
                return True
    if port.endswith(("_l", "_r")) and "_l" in doc and "_r" in doc:
        # bilateral families: the one-leg name documented once, "_l/_r" said once
        return port[:-2] in doc or _covered_by_pattern(port[:-2], doc)
    stem = port.split("_")[0]
    return f"{stem}_*" in doc or f"{stem}_<" in doc
