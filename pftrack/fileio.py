"""Atomic file writing: a run that is interrupted leaves no half-written file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import PftrackError

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file keeps ``path``'s suffix (or ``suffix``) so that writers
    that dispatch on the extension (``numpy.savez``, ``cv2.imwrite``) behave.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{path.name}.", suffix=suffix or "".join(path.suffixes) or ".tmp",
            dir=path.parent)
        os.close(fd)
        # mkstemp creates 0600; give the file the permissions a plain open() would.
        os.chmod(tmp, 0o666 & ~_UMASK)
    except OSError as e:
        raise PftrackError(f"cannot write {path}: {e.strerror or e}") from e
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise PftrackError(f"cannot write {path}: {e.strerror or e}") from e
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8, LF line endings)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def read_json(path: str | Path):
    """Parse a JSON file, refusing a missing, unreadable or malformed one with a ParseError."""
    import json

    from .errors import ParseError

    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParseError(path, "file not found") from None
    except (UnicodeDecodeError, OSError) as e:
        raise ParseError(path, f"cannot read: {e}") from None
    except json.JSONDecodeError as e:
        raise ParseError(path, f"not valid JSON: {e.msg}", line=e.lineno) from None
    except (ValueError, RecursionError) as e:
        # Python refuses integers of more than 4,300 digits and nesting beyond its recursion limit.
        raise ParseError(path, f"not a usable JSON file: {e}") from None


def read_text(path: str | Path) -> str:
    """A text file decoded strictly as UTF-8 (a BOM allowed), with LF line endings.

    CRLF and lone CR become LF, as text mode reads them.

    Raises
    ------
    ParseError
        The file is missing or unreadable, or holds bytes that are not UTF-8
        (the line of the first bad byte is reported).
    """
    from .errors import ParseError

    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ParseError(path, "file not found") from None
    except OSError as e:
        raise ParseError(path, f"cannot read file: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ParseError(path, f"not a UTF-8 text file (byte 0x{data[e.start]:02x})", line=line) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")
