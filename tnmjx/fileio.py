"""Atomic file writes shared by every writer of results: models, checkpoints, data sets, reports, CSVs,
figures, frames and videos.

A file is written to a temporary file in its own directory, flushed to disk
and renamed over the target with :func:`os.replace`, so a crash mid-write
leaves the previous file whole.  The temporary file from :func:`tempfile.mkstemp`
is created with mode 0600; it is set to 0644 before the rename, since these
files are results meant to be shared.  The standard library has no atomic
write, hence this small helper.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that takes a file name (ffmpeg, PIL): when the block
    ends without error the file is flushed, set to mode 0644 and renamed over ``path``; otherwise removed.

    The temporary name keeps ``path``'s suffix (``capture.mp4.<random>.tmp.mp4``) so that writers which
    choose the format from it still do."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomic(path: Path | str, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically, with mode 0644."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def savez_atomic(path: Path | str, **arrays) -> Path:
    """:func:`numpy.savez` of ``arrays`` to ``path``, written with :func:`write_atomic`."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_atomic(path, buf.getvalue())


def write_csv_atomic(path: Path | str, rows: Iterable[Sequence]) -> Path:
    """Write ``rows`` (the header first) as CSV to ``path`` with :func:`write_atomic`."""
    buf = io.StringIO(newline="")
    csv.writer(buf).writerows(rows)
    return write_atomic(path, buf.getvalue())


def savefig_atomic(fig, path: Path | str, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` (format from its suffix), written with :func:`write_atomic`."""
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=kwargs.pop("format", path.suffix.lstrip(".") or "png"), **kwargs)
    return write_atomic(path, buf.getvalue())
