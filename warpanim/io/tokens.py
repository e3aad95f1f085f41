"""A tokenizer for the course's brace-structured text formats, with line numbers.

Tokens are separated by any whitespace (spaces, tabs, CR, LF, CRLF); ``{``
and ``}`` are tokens even when glued to a word. Every error is a
:class:`~warpanim.errors.ParseError` whose message starts ``file:line:``.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import ParseError

_TOKEN = re.compile(r"[{}]|[^\s{}]+")


class Tokens:
    """A cursor over a file's tokens."""

    def __init__(self, path):
        self.path = Path(path)
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            raise ParseError(self.path, 0, "no such file") from None
        text = raw.decode("utf-8", errors="replace")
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
        line = self.line
        tok = self.next(what)
        try:
            return float(tok)
        except ValueError:
            raise self.error(f"expected {what}, got {tok!r}", line) from None

    def integer(self, what: str = "an integer") -> int:
        line = self.line
        tok = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(f"expected {what}, got {tok!r}", line) from None
        if v != int(v):
            raise self.error(f"expected {what}, got {tok!r}", line)
        return int(v)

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
