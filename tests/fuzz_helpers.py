"""Mutation fuzzing helpers for the parser tests (``tests/test_fuzz_parsers.py``).

A *case* is one input file handed to one parser. Its only allowed outcomes are

* it parses, and the result passes the format's consistency check (finite
  numbers, the declared frame count, ...): no silent garbage; or
* it raises :class:`pftrack.errors.PftrackError` whose message names the file
  and, for line-oriented text formats, the 1-based line.

Anything else (another exception type, a hang) fails the test. Depth: every
hypothesis test runs ``FUZZ_EXAMPLES`` examples, set by the environment
variable ``PFTRACK_FUZZ_EXAMPLES`` (default small, for the normal test suite).
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

from pftrack.errors import ParseError, PftrackError

FUZZ_EXAMPLES = max(1, int(os.environ.get("PFTRACK_FUZZ_EXAMPLES", "20")))
CASE_TIMEOUT_S = float(os.environ.get("PFTRACK_FUZZ_TIMEOUT", "10"))
CMU_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu"


# --------------------------------------------------------------------------- case counting

class CaseCounter:
    """Counts cases per parser and outcome (``parsed`` / ``error``)."""

    def __init__(self):
        self.counts: dict[str, dict[str, int]] = defaultdict(lambda: {"parsed": 0, "error": 0})

    def add(self, parser: str, outcome: str) -> None:
        self.counts[parser][outcome] += 1

    @property
    def total(self) -> int:
        return sum(v["parsed"] + v["error"] for v in self.counts.values())

    def as_dict(self) -> dict:
        return {"examples_per_test": FUZZ_EXAMPLES, "total_cases": self.total,
                "per_parser": {k: dict(v) for k, v in sorted(self.counts.items())}}

    def summary(self) -> str:
        per = ", ".join(f"{k} {v['parsed'] + v['error']} ({v['error']} errors)"
                        for k, v in sorted(self.counts.items()))
        return (f"pftrack parser fuzzing: {self.total} cases at PFTRACK_FUZZ_EXAMPLES={FUZZ_EXAMPLES}: "
                f"{per}")


COUNTER = CaseCounter()


# --------------------------------------------------------------------------- running one case

class CaseTimeout(AssertionError):
    """A parser took longer than ``CASE_TIMEOUT_S`` on a (small) input: a hang."""


@contextmanager
def time_limit(seconds: float):
    """Raise :class:`CaseTimeout` in the main thread after ``seconds`` (SIGALRM)."""
    def on_alarm(signum, frame):
        raise CaseTimeout(f"parser still running after {seconds} s (hang?)")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def expect_parse_or_error(parser: str, parse, path: Path, validate=None, needs_line: bool = False,
                          line_optional=None, check_error=None):
    """Run ``parse(path)`` as one case; returns the result, or None if it raised a PftrackError.

    Parameters
    ----------
    needs_line : bool
        The format is line-oriented text: a ParseError must carry the line
        (``e.line`` set and shown as ``path:line`` in the message).
    line_optional : callable, optional
        ``(error) -> bool``: errors that legitimately have no line (e.g. a
        whole-skeleton problem found after parsing).
    validate : callable, optional
        Checks a parsed result for consistency (raises AssertionError).
    check_error : callable, optional
        Checks a raised PftrackError further (e.g. that it names the field).
    """
    path = Path(path)
    try:
        with time_limit(CASE_TIMEOUT_S):
            result = parse(path)
    except PftrackError as e:
        msg = str(e)
        assert str(path) in msg or path.name in msg, f"error does not name the file: {msg!r}"
        if needs_line and not (line_optional and line_optional(e)):
            assert isinstance(e, ParseError), f"{type(e).__name__} instead of ParseError: {msg!r}"
            assert e.line is not None and e.line >= 1, f"ParseError without a line: {msg!r}"
            assert f":{e.line}:" in msg, f"line not shown in the message: {msg!r}"
        if check_error is not None:
            check_error(e)
        COUNTER.add(parser, "error")
        return None
    if validate is not None:
        validate(result)
    COUNTER.add(parser, "parsed")
    return result


# --------------------------------------------------------------------------- mutations

NASTY_NUMBERS = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e308", "-1e308", "1e400", "-1e400",
                 "1e9", "1.0000001e9", "1e10", "1e-320", "0", "-0", "1e", "x", "1.2.3", "0x10", "1_000",
                 "--1", "+", ".", "9" * 400]
TEXT_OPS = ("truncate", "flip", "delete_line", "duplicate_line", "swap_lines", "delete_block",
            "number", "drop_token", "add_token", "crlf", "cr_only", "utf16", "latin1", "bom", "nul",
            "tabs", "upper_line", "blank_lines")
WHOLE_FILE_OPS = ("empty", "whitespace_only")


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _number_spans(data: bytes) -> list[tuple[int, int]]:
    return [m.span() for m in re.finditer(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", data)]


def mutate_text(data: bytes, op: str, seed: int) -> bytes:
    """One mutation ``op`` of a text file's bytes, its positions drawn from ``seed``."""
    r = random.Random(seed)
    if op == "empty":
        return b""
    if op == "whitespace_only":
        return r.choice([b"\n", b"\n\n  \n", b"\r\n\r\n", b"   ", b"\t\n"])
    if not data:
        return data
    if op == "truncate":
        return data[:r.randrange(len(data))]
    if op == "flip":
        b = bytearray(data)
        for _ in range(r.randint(1, 3)):
            i = r.randrange(len(b))
            b[i] ^= r.randint(1, 255)
        return bytes(b)
    lines = _lines(data)
    if op == "delete_line":
        del lines[r.randrange(len(lines))]
        return b"\n".join(lines)
    if op == "duplicate_line":
        i = r.randrange(len(lines))
        lines.insert(i, lines[i])
        return b"\n".join(lines)
    if op == "swap_lines":
        i, j = r.randrange(len(lines)), r.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines)
    if op == "delete_block":  # a missing section
        i = r.randrange(len(lines))
        del lines[i:i + r.randint(2, 40)]
        return b"\n".join(lines)
    if op == "number":
        spans = _number_spans(data)
        if not spans:
            return data
        a, b = r.choice(spans)
        return data[:a] + r.choice(NASTY_NUMBERS).encode() + data[b:]
    if op in ("drop_token", "add_token"):  # wrong dof / value counts
        cand = [k for k, ln in enumerate(lines) if ln.split()]
        if not cand:
            return data
        k = r.choice(cand)
        toks = lines[k].split()
        if op == "drop_token":
            del toks[r.randrange(len(toks))]
        else:
            toks.insert(r.randint(0, len(toks)), r.choice([b"0", b"1.5", b"-3", b"nan", b"word"]))
        lines[k] = b" ".join(toks)
        return b"\n".join(lines)
    if op == "crlf":
        return data.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n")
    if op == "cr_only":
        return data.replace(b"\r\n", b"\n").replace(b"\n", b"\r")
    if op == "utf16":
        return data.decode("utf-8", "replace").encode(r.choice(["utf-16", "utf-16-le", "utf-16-be"]))
    if op == "latin1":
        i = r.randrange(len(data) + 1)
        return data[:i] + r.choice([b"\xe9", b"\xfc\xdf", b"\xff", b"\xa0"]) + data[i:]
    if op == "bom":
        return b"\xef\xbb\xbf" + data
    if op == "nul":
        i = r.randrange(len(data) + 1)
        return data[:i] + b"\x00" + data[i:]
    if op == "tabs":
        return data.replace(b" ", b"\t")
    if op == "upper_line":
        k = r.randrange(len(lines))
        lines[k] = lines[k].upper() if r.random() < 0.5 else lines[k].lower()
        return b"\n".join(lines)
    if op == "blank_lines":
        k = r.randrange(len(lines) + 1)
        lines[k:k] = [b"", b"   "]
        return b"\n".join(lines)
    raise ValueError(op)


def apply_mutations(data: bytes, ops) -> bytes:
    """Apply a list of (op, seed) text mutations in turn."""
    for op, seed in ops:
        data = mutate_text(data, op, seed)
    return data


# JSON values a structured mutation may put anywhere in a document.
NASTY_JSON = [None, True, "x", "", -1, 0, 1e308, -1e308, float("nan"), float("inf"), -float("inf"),
              [], {}, [1, 2], [[1.0, 2.0]], 1e9, 2 ** 63, 0.5]


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:8]):  # the first few items of long lists are enough
            yield from _paths(v, prefix + (i,))


def mutate_json(doc, seed: int):
    """A structurally mutated copy of a JSON document: one value replaced, deleted or wrapped."""
    doc = json.loads(json.dumps(doc))
    r = random.Random(seed)
    paths = [p for p in _paths(doc) if p]
    if not paths:
        return r.choice(NASTY_JSON)
    path = r.choice(paths)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    op = r.choice(["replace", "replace", "delete", "wrap", "extend", "rename"])
    if op == "replace":
        parent[key] = r.choice(NASTY_JSON)
    elif op == "delete":
        del parent[key]
    elif op == "wrap":
        parent[key] = [parent[key]]
    elif op == "extend" and isinstance(parent[key], list):
        parent[key] = parent[key] + parent[key][:1]
    elif op == "rename" and isinstance(parent, dict):
        parent[str(key) + "_x"] = parent.pop(key)
    return doc


def dump_json(doc) -> bytes:
    """JSON text, NaN and Infinity allowed (Python's json reads them back)."""
    return json.dumps(doc).encode()
