"""A tokenizer for the course's brace-structured text formats, with line numbers.

Tokens are separated by any whitespace (spaces, tabs, CR, LF, CRLF); ``{``
and ``}`` are tokens even when glued to a word; a UTF-8 byte-order mark is
skipped. Every error is a :class:`~warpanim.errors.ParseError` whose message
starts ``file:line:`` (line 0 when the file itself cannot be read).

Numbers are refused unless finite and within float32 range (the device
precision), and counts and indices unless they are integers in
``[-2**31, 2**31)``, so nothing non-finite or overflowing gets past the
reader into a skeleton, skin or clip.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..errors import ParseError

_TOKEN = re.compile(r"[{}]|[^\s{}]+")
FLOAT32_MAX = 3.4028234663852886e38
INT_LIMIT = 2**31  # counts and indices become int32 on the device


class Tokens:
    """A cursor over a file's tokens."""

    def __init__(self, path):
        self.path = Path(path)
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            raise ParseError(self.path, 0, "no such file") from None
        except IsADirectoryError:
            raise ParseError(self.path, 0, "is a directory, not a file") from None
        except OSError as exc:
            raise ParseError(self.path, 0, f"cannot read it ({exc.strerror or exc})") from None
        text = raw.decode("utf-8-sig", errors="replace")
        self.toks: list[str] = []
        self.lines: list[int] = []
        for n, line in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
            for m in _TOKEN.finditer(line):
                self.toks.append(m.group(0))
                self.lines.append(n)
        self.i = 0
        self.last_line = max(1, text.count("\n") + (0 if text.endswith("\n") else 1))

    # -- cursor ----------------------------------------------------------------
    @property
    def line(self) -> int:
        """Line of the next token (or of the file's end)."""
        return self.lines[self.i] if self.i < len(self.toks) else self.last_line

    def at_end(self) -> bool:
        return self.i >= len(self.toks)

    def peek(self) -> str | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def error(self, problem: str, line: int | None = None) -> ParseError:
        return ParseError(self.path, self.line if line is None else line, problem)

    def next(self, what: str = "a token") -> str:
        if self.i >= len(self.toks):
            raise self.error(f"unexpected end of file, expected {what}")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def expect(self, tok: str, context: str = "") -> None:
        line = self.line
        got = self.next(repr(tok))
        if got != tok:
            where = f" {context}" if context else ""
            raise self.error(f"expected {tok!r}{where}, got {got!r}", line)

    def number(self, what: str = "a number") -> float:
        """A finite number within float32 range."""
        line = self.line
        tok = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(f"expected {what}, got {tok!r}", line) from None
        if not math.isfinite(v):
            raise self.error(f"expected {what}, got {tok!r} (not finite)", line)
        if abs(v) > FLOAT32_MAX:
            raise self.error(f"expected {what}, got {tok!r} (overflows float32, the device precision)", line)
        return v

    def integer(self, what: str = "an integer") -> int:
        """An integer in ``[-2**31, 2**31)`` (``12`` or ``12.0``; not ``nan``, ``inf`` or ``1.5``)."""
        line = self.line
        tok = self.next(what)
        try:
            v = int(tok)
        except ValueError:
            try:
                f = float(tok)
            except ValueError:
                raise self.error(f"expected {what}, got {tok!r}", line) from None
            if not (math.isfinite(f) and f == math.floor(f)):
                raise self.error(f"expected {what}, got {tok!r}", line) from None
            v = int(f)
        if not -INT_LIMIT <= v < INT_LIMIT:
            raise self.error(f"expected {what}, got {tok!r} (out of the int32 range)", line)
        return v

    def count(self, what: str = "a count") -> int:
        """A non-negative integer (a block's row count)."""
        line = self.line
        n = self.integer(what)
        if n < 0:
            raise self.error(f"expected {what}, got {n} (negative)", line)
        return n

    def numbers(self, n: int, what: str = "a number") -> list[float]:
        return [self.number(what) for _ in range(n)]

    def count_block(self, keyword: str, count: int, width: int, start_line: int, lines: list | None = None):
        """Read ``{`` then ``count`` rows of ``width`` numbers then ``}``; errors name the line.

        If ``lines`` is given, each row's line number is appended to it.
        """
        self.expect("{", f"after {keyword} {count}")
        rows = []
        for k in range(count):
            if self.peek() == "}":
                raise self.error(f"{keyword}: count says {count} but the block ends after {k}")
            if lines is not None:
                lines.append(self.line)
            rows.append(self.numbers(width, f"a number in {keyword}"))
        if self.peek() != "}":
            raise self.error(f"{keyword}: more values than the count {count} (block opened at line {start_line})")
        self.next()
        return rows
