"""Recording: CSV streamed to disk while the run goes, and the run manifest.

The CSV has one header line ``time [s],comp.port [unit],...`` and one row per
recorded tick. Rows are buffered in memory and written every
``flush_every`` rows, and whatever is buffered is written when the run ends
for any reason, so a failed run keeps every row recorded before the failure.
Time is written from the integer nanoseconds, exactly (``0.00125``).
"""

from __future__ import annotations

import csv
import io
import json
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CSVSink", "MemorySink", "write_manifest", "read_csv", "package_versions"]


def _time_text(t_ns: int) -> str:
    s, ns = divmod(t_ns, 1_000_000_000)
    return f"{s}.{ns:09d}".rstrip("0").rstrip(".") if ns else f"{s}"


class CSVSink:
    """Writes recorded rows to a CSV file as the run goes."""

    def __init__(self, path: str | Path, flush_every: int = 2000):
        self.path = Path(path)
        self.flush_every = flush_every
        self._buf: list[list] = []
        self._fh: io.TextIOBase | None = None
        self.rows_written = 0

    def open(self, names: list[str], units: list[str]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="")
        self._writer = csv.writer(self._fh)
        self._writer.writerow(["time [s]"] + [f"{n} [{u}]" for n, u in zip(names, units)])
        self._fh.flush()

    def write(self, t_ns: int, values: list[float]) -> None:
        self._buf.append([_time_text(t_ns), *(repr(float(v)) if isinstance(v, float) else int(v) for v in values)])
        if len(self._buf) >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        if self._fh is not None and self._buf:
            self._writer.writerows(self._buf)
            self.rows_written += len(self._buf)
            self._buf.clear()
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self.flush()
            self._fh.close()
            self._fh = None


class MemorySink:
    """Keeps rows in memory (tests, sweeps)."""

    def __init__(self):
        self.names: list[str] = []
        self.units: list[str] = []
        self.times: list[int] = []
        self.rows: list[list[float]] = []

    def open(self, names, units):
        self.names, self.units = list(names), list(units)

    def write(self, t_ns, values):
        self.times.append(t_ns)
        self.rows.append(list(values))

    def close(self):
        pass


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A recorded CSV as ``{"time": ..., "comp.port": ...}`` arrays (units dropped from the names)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(x) for x in r] for r in reader]
    names = [h.rsplit(" [", 1)[0] for h in header]
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {n: data[:, i] for i, n in enumerate(names)}


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in ("rehab-cosim", "numpy", "scipy", "fmpy", "pythonfmu", "exudyn", "pin", "python-can", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def write_manifest(path: str | Path, manifest: dict[str, Any]) -> None:
    """Write the run manifest as JSON (atomically: a temp file then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2, default=str) + "\n")
    tmp.replace(path)
