"""Atomic file writes: a checkpoint, a manifest or a demo is either the old file or the new one, never half."""

from __future__ import annotations

import errno
import gzip
import os
import tempfile
from pathlib import Path


def _synced_temp(target: Path, data: bytes) -> str:
    """A fully written and synced temporary file beside ``target`` (same folder, so it can be moved in place)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename."""
    target = Path(path)
    tmp = _synced_temp(target, data)
    try:
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


# Filesystems without hard links answer os.link with one of these; exclusive create is still safe there.
_NO_HARD_LINKS = (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.EXDEV)


def write_new_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Like ``atomic_write_bytes``, but FileExistsError when ``path`` exists: an existing file is never replaced,
    even one created between a check and the write (the finished file is hard-linked into place, which fails on
    an existing name where a rename would replace it)."""
    target = Path(path)
    tmp = _synced_temp(target, data)
    try:
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise
        except OSError as error:
            if error.errno not in _NO_HARD_LINKS:
                raise
            _write_exclusive(target, data)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target


def _write_exclusive(target: Path, data: bytes) -> None:
    with open(target, "xb") as handle:
        try:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        except BaseException:
            target.unlink(missing_ok=True)
            raise


def atomic_write_text(path: str | os.PathLike[str], text: str, compresslevel: int = 9) -> Path:
    """Like atomic_write_bytes; gzip-compressed (at ``compresslevel``) when the name ends in ``.gz``."""
    data = text.encode("utf-8")
    if str(path).endswith(".gz"):
        data = gzip.compress(data, compresslevel=compresslevel, mtime=0)
    return atomic_write_bytes(path, data)


def read_text(path: str | os.PathLike[str]) -> str:
    """Read a text file, transparently gunzipping ``.gz``."""
    raw = Path(path).read_bytes()
    if str(path).endswith(".gz"):
        raw = gzip.decompress(raw)
    return raw.decode("utf-8")
