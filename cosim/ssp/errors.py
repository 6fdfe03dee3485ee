"""The SSP layer's error."""

from __future__ import annotations

from ..errors import ScenarioError

__all__ = ["SSPError"]


class SSPError(ScenarioError):
    """An SSP archive or SSD/SSV file is malformed, schema-invalid or names a missing resource."""
