"""The warpanim exception family.

Every error warpanim raises on purpose derives from :class:`WarpanimError`, so
a caller can catch the whole family in one ``except``. Each message names the
file and line, or the array and index, that is at fault.
"""

from __future__ import annotations


class WarpanimError(Exception):
    """Root of every error warpanim raises on purpose."""


class ValidationError(WarpanimError, ValueError):
    """An input array or parameter is malformed (shape, dtype, range, NaN)."""


class SimulationError(WarpanimError, RuntimeError):
    """A simulation went non-finite; names the step and the first bad element.

    Attributes:
        step: 0-based index of the first substep whose result was non-finite.
        index: index of the first non-finite particle (or element) at that step.
    """

    def __init__(self, message: str, step: int, index: int):
        super().__init__(message)
        self.step = step
        self.index = index


class GradientError(WarpanimError, RuntimeError):
    """A gradient was asked of a path that has no correct adjoint (an in-place step on a
    tape, a component without a differentiable form); raised instead of a wrong gradient."""


class ParseError(WarpanimError, ValueError):
    """A text file is malformed; the message starts with ``file:line:``."""

    def __init__(self, path, line: int, problem: str):
        super().__init__(f"{path}:{line}: {problem}")
        self.path = str(path)
        self.line = line
        self.problem = problem


class ConfigError(WarpanimError, ValueError):
    """A scene or command-line setting is unknown or has a bad value."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; raised where Python got the signal so that files are closed
    (the run's frames kept as ``NAME.partial.EXT``). ``signum`` is the signal's number.

    A ``KeyboardInterrupt``, not a :class:`WarpanimError`: ``except Exception`` must not swallow it.
    """

    def __init__(self, signum: int):
        import signal

        super().__init__(signal.Signals(signum).name)
        self.signum = signum
