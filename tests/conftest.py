"""Fixtures shared by the test folders.

The tests render off-screen with OSMesa unless the environment names another
GL backend: MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, so the
default is set here, before any test module imports it (a bare ``pytest``
then renders as the README's test command does).
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def _files(d):
    return sorted(p.name for p in d.rglob("*") if p.is_file())


def _disk_gone(*_a, **_k):
    raise OSError("disk gone")


@pytest.fixture
def failing_rename(monkeypatch):
    """``with failing_rename(): ...``: :func:`os.replace`, the last step of every atomic write, raises
    ``OSError("disk gone")`` inside the block, as a crash between writing and renaming would leave it."""

    @contextmanager
    def block():
        with monkeypatch.context() as m:
            m.setattr(os, "replace", _disk_gone)
            yield

    return block


@pytest.fixture
def crash_keeps_old(failing_rename):
    """``check(target, write)``: ``write()`` over an existing ``target`` with the final rename failing
    (a crash mid-write) keeps the old bytes and leaves no stray file in ``target``'s folder; a second,
    working ``write()`` replaces it with mode 0644.  A writer that writes in place, or leaves its
    temporary file behind, fails it."""

    def check(target, write):
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(b"old contents")
        before = _files(target.parent)
        with failing_rename(), pytest.raises(OSError, match="disk gone"):
            write()
        assert target.read_bytes() == b"old contents"
        assert _files(target.parent) == before, "no temporary file left behind"
        write()
        assert target.read_bytes() != b"old contents"
        assert target.stat().st_mode & 0o777 == 0o644
        assert _files(target.parent) == before

    return check
