"""Shared error classes for the pure controller cores."""


class ControllerParameterError(ValueError):
    """A controller parameter has an invalid value.

    Raised by the pure algorithm cores in ``controllers/`` when a parameter
    is out of its admissible range; the message names the parameter and the
    offending value.
    """
