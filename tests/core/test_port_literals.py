"""Shells read ports by name: no ``self.u[3]`` / ``y[0]`` / ``self.y[:]`` in fmus/ (tests/core/port_literals.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path


_HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("port_literals", _HERE / "port_literals.py")
port_literals = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(port_literals)

FMUS = port_literals.ROOT / "fmus"
def test_the_finder_sees_literals_and_aliases(tmp_path):
    src = tmp_path / "shell.py"
    src.write_text(
        "class C:\n"
        "    def _do_step(self, t, dt):\n"
        "        u, y = self.u, self.y\n"
        "        w = u\n"
        "        y[0] = w[1] + self.u[-1] + u[i] + u[U.q] + y[j + 1]\n"
        "        self.y[:] = [1.0]\n"
        "        x = self.other[0] + self.u.q_hip\n"
    )
    texts = [t for _, t in port_literals.literal_subscripts(src)]
    assert texts == ["y[0]", "w[1]", "self.u[-1]", "y[j + 1]", "self.y[:]"]


def test_no_shell_indexes_ports_by_position():
    found = port_literals.scan([FMUS])
    listing = "; ".join(f"{p.relative_to(FMUS)}: {len(h)}" for p, h in found.items())
    assert not found, f"positional port subscripts: {listing}"
