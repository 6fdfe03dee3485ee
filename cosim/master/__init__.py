"""System graph, validation, schedule and the multi-rate master."""

from .master import GAUSS_SEIDEL, JACOBI, Master, RunInfo
from .system import Connection, System

__all__ = ["System", "Connection", "Master", "RunInfo", "GAUSS_SEIDEL", "JACOBI"]
