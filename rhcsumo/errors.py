"""The project's exception family: every user-facing failure is a subclass of RhcsumoError.

The CLI prints ``str(error)`` on one line and exits non-zero; ``--debug`` shows the traceback.
"""

from __future__ import annotations


class RhcsumoError(Exception):
    """Root of every error this package raises on purpose."""


class ConfigError(RhcsumoError):
    """A scenario file (or an override) is malformed, mistyped or out of range."""


class NetworkError(RhcsumoError):
    """A road network is missing, unreadable or unusable (for example no drivable edges)."""


class SimulationError(RhcsumoError):
    """SUMO failed while a run was in progress."""
