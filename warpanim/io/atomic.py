"""Atomic output: write to a hidden temporary sibling, rename when complete.

The temporary name carries the writer's process id (``.NAME.tmp-PID.EXT``),
so a later writer to the same path can tell a dead run's leftovers (killed
by SIGKILL or a power cut, which no handler sees) from a live run's file and
remove them (:func:`remove_stale`). :func:`check_output` refuses an output
path that cannot be written before anything is simulated or opened, and
:func:`deferred_signals` keeps SIGINT/SIGTERM from cutting a save short.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import tempfile
import threading
from pathlib import Path

from ..errors import ValidationError

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def temp_sibling(path: Path) -> Path:
    """A hidden path in the same folder with the same suffix (formats key off it)."""
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def partial_path(path: Path) -> Path:
    """Where a failed run leaves what it wrote: ``name.partial.ext``."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def commit(tmp: Path, path: Path) -> None:
    """Move ``tmp`` over ``path`` in one rename (atomic on POSIX, same folder)."""
    os.replace(tmp, path)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # our own leftover from an earlier writer in this process
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


def remove_stale(path: Path) -> list[Path]:
    """Remove temporary siblings of ``path`` left by processes that no longer run; returns them.

    Two kinds: ours (``.NAME.tmp-PID.EXT``) and the one USD's own atomic save makes beside
    it while a crate layer is written (``.NAME.tmp-PID.XXXXXX``, six random characters:
    ``ArchMakeTmpFile``), which a process killed during a save leaves behind."""
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.stem)}\.tmp-(\d+)(?:{re.escape(path.suffix)}|\.[A-Za-z0-9_]{{6}})")
    removed = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for p in entries:
        m = pattern.fullmatch(p.name)
        if m and not _alive(int(m.group(1))) and p.is_file():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


def check_output(path, suffixes: tuple[str, ...], what: str = "--out") -> Path:
    """Refuse an output path that cannot be written, without creating anything.

    Checks the suffix, that the path is not a folder, that the nearest existing
    ancestor is a folder (not a file), and that a file can be made there (a
    probe that is deleted at once; it catches read-only file systems and
    ``/proc``, which permission bits alone do not).
    """
    text = str(path)
    if not text or text.endswith(os.sep):
        raise ValidationError(f"{what} {text!r}: expected a file path ending in {' or '.join(suffixes)}")
    p = Path(text)
    if p.suffix.lower() not in suffixes:
        raise ValidationError(f"{what} {p}: unknown extension {p.suffix or '(none)'!r}; use {' or '.join(suffixes)}")
    if p.is_dir():
        raise ValidationError(f"{what} {p}: is a directory")
    if p.exists() and not os.access(p, os.W_OK):
        raise ValidationError(f"{what} {p}: exists and is not writable")
    anc = p.parent if str(p.parent) else Path(".")
    while not anc.exists():
        if anc.is_symlink():
            raise ValidationError(f"{what} {p}: {anc} is a broken symbolic link")
        anc = anc.parent
    if not anc.is_dir():
        raise ValidationError(f"{what} {p}: {anc} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=anc, prefix=".warpanim-probe-"):
            pass
    except OSError as exc:
        raise ValidationError(f"{what} {p}: cannot write in {anc} ({exc.strerror or exc})") from None
    return p


@contextlib.contextmanager
def deferred_signals():
    """Hold SIGINT/SIGTERM until the block ends (a save that must not be cut short).

    Yields a list that receives the numbers of the signals that arrived. Only
    the main thread can change handlers; elsewhere this does nothing.
    """
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    old = {s: signal.getsignal(s) for s in _SIGNALS}
    for s in _SIGNALS:
        signal.signal(s, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _Pending:
    """The last SIGINT/SIGTERM that :func:`terminate_as_interrupt`'s handler saw, until the block ends."""

    signum: int | None = None


def raise_if_interrupted() -> None:
    """Raise :class:`~warpanim.errors.Interrupted` if a signal came and its exception was lost.

    A signal's exception is raised in whatever Python code runs at that moment;
    inside a ``__del__`` or a callback Python prints and drops it. Loops that
    must stop (a scene's frames) call this once per iteration.
    """
    from ..errors import Interrupted

    if _Pending.signum is not None:
        signum, _Pending.signum = _Pending.signum, None
        raise Interrupted(signum)


@contextlib.contextmanager
def terminate_as_interrupt():
    """Within the block, SIGTERM raises :class:`~warpanim.errors.Interrupted` as SIGINT raises
    ``KeyboardInterrupt`` (both remembered for :func:`raise_if_interrupted`), so ``with``
    blocks close their files. A handler someone else installed is left alone."""
    from ..errors import Interrupted

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        _Pending.signum = signum
        raise Interrupted(signum)

    old = {}
    for s, default in ((signal.SIGTERM, signal.SIG_DFL), (signal.SIGINT, signal.default_int_handler)):
        if signal.getsignal(s) in (default, None):
            old[s] = signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if old:
            _Pending.signum = None
