"""SSP 1.0 (System Structure and Parameterization) exchange.

* :func:`export_ssp` writes a scenario's system, with our exported FMUs, as
  an ``.ssp`` archive;
* :func:`load_ssp` / :func:`read_ssp` import an ``.ssp`` archive or a
  ``SystemStructure.ssd`` with its FMUs as a runnable :class:`System`;
* both validate what they write or read against the SSP 1.0 XML schemas
  (a subset written for this project, in ``cosim/ssp/schemas``) with lxml.
"""

from .errors import SSPError
from .exporter import ANNOTATION_TYPE, export_ssp
from .importer import SSPSystem, load_ssp, read_ssp

__all__ = ["SSPError", "export_ssp", "load_ssp", "read_ssp", "SSPSystem", "ANNOTATION_TYPE"]
