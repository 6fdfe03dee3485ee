"""Errors of the human-leg models.

Every error derives from :class:`HumanModelError`, itself a ``ValueError``;
messages name the parameter, the rule broken and the value.
"""

from __future__ import annotations

__all__ = [
    "HumanModelError",
    "AnthropometryError",
    "UnknownMuscleError",
    "UnknownSubjectError",
    "ImpairmentError",
    "IntentionError",
    "UnreachableAnkleError",
    "NeuralParameterError",
]


class HumanModelError(ValueError):
    """Root of the errors raised by :mod:`human_models`."""


class AnthropometryError(HumanModelError):
    """Height or mass outside the human range, or a bad segment quantity."""


class UnknownMuscleError(HumanModelError, KeyError):
    """A muscle name that is not in the parameter set (the message lists the known ones)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class UnknownSubjectError(HumanModelError, KeyError):
    """A subject preset name or index that does not exist (the message lists the known ones)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ImpairmentError(HumanModelError):
    """An impairment value outside its allowed range."""


class IntentionError(HumanModelError):
    """An intention parameter is invalid."""


class UnreachableAnkleError(IntentionError):
    """An intended ankle position the two-link leg cannot reach."""


class NeuralParameterError(HumanModelError):
    """A neural-control parameter (gain, delay) is invalid."""
