"""The project's exception family: every user-facing failure is a subclass of RhcsumoError.

The CLI prints ``str(error)`` on one line and exits non-zero; ``--debug`` shows the traceback.
"""

from __future__ import annotations

from typing import Any

# How much of a user's input a message may quote: a value from a file (or an alias that
# expands to a huge one) is clipped so that the error stays one readable line.
MAX_QUOTED = 100


def clip(value: Any, limit: int = MAX_QUOTED, quote: bool = True) -> str:
    """``repr(value)`` (``str`` without ``quote``), cut to about ``limit`` characters with the
    length of what was cut."""
    try:
        text = repr(value) if quote else str(value)
    except ValueError:  # an int of more digits than Python prints
        text = f"<a {type(value).__name__} too long to print>"
    if len(text) <= limit:
        return text
    return f"{text[: limit - 1]}… ({len(text):,} characters)"


class RhcsumoError(Exception):
    """Root of every error this package raises on purpose."""


class ConfigError(RhcsumoError):
    """A scenario file (or an override) is malformed, mistyped or out of range."""


class NetworkError(RhcsumoError):
    """A road network is missing, unreadable or unusable (for example no drivable edges)."""


class RegionsError(RhcsumoError):
    """A partition into regions is malformed: a bad GeoJSON file, ring, k-means input or dict."""


class SimulationError(RhcsumoError):
    """SUMO failed while a run was in progress."""


class InstanceError(RhcsumoError):
    """An optimizer instance (arrays or an instance file) is malformed."""


class SolveError(RhcsumoError):
    """The dispatch LP could not be solved; the message names the step, the sizes and the cause.

    The controller catches this to fall back (for example, to keep the previous orders).
    """


class InfeasibleError(SolveError):
    """The dispatch LP has no feasible point (usually alpha too small to reach any station)."""


class SolverLimitError(SolveError):
    """The solver stopped at a limit (time or iterations) before reaching an optimum."""


class TraceError(RhcsumoError):
    """Taxi GPS traces are missing or unusable (no folder, no file, a file with no valid line)."""


class ModelError(RhcsumoError):
    """A learned demand model file is missing, malformed or of another version."""


class DemandSourceError(RhcsumoError):
    """A demand source (trip records, a zone-hour table, an OD matrix, a SUMO route file) is
    missing, unreadable or holds nothing usable; the message names the file and the fix."""


class TraceWindowError(TraceError):
    """The traces are there but hold nothing for the run's window (no trip, or the window lies
    outside them); trace demand falls back to the learned model like missing traces do."""


class TracesMissingError(TraceError):
    """The traces a step needs are not there (no ``history.traces`` folder, or no trace file in
    it); the message names the folder and how to get the traces. A run catches it to skip only
    what needs the traces."""


class DispatcherError(RhcsumoError):
    """A dispatcher's own code raised (an exception or ``SystemExit``) in a call of the loop's;
    the message names the dispatcher, its file and line, and the call."""
