"""Every writer of results goes through one atomic write: a crash mid-write leaves the old file whole.

The crash is simulated by making :func:`os.replace` (the last step of an atomic write) fail; a writer
that wrote in place, or left its temporary file behind, fails these tests.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from studies.common import SCALES, Report, Workspace, write_index, write_json
from studies.compare import Cost
from tnmjx.fileio import write_atomic


def _files(d):
    return sorted(p.name for p in d.rglob("*") if p.is_file())


def _crash_keeps_old(monkeypatch, tmp_path, target, write):
    """``write()`` over an existing ``target`` with the rename failing: the old bytes and no stray file."""
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(b"old contents")
    before = _files(tmp_path)

    def fail(*_a, **_k):
        raise OSError("disk gone")

    with monkeypatch.context() as m:
        m.setattr(os, "replace", fail)
        with pytest.raises(OSError, match="disk gone"):
            write()
    assert target.read_bytes() == b"old contents"
    assert _files(tmp_path) == before  # no temporary file left behind
    write()
    assert target.read_bytes() != b"old contents"
    assert target.stat().st_mode & 0o777 == 0o644
    assert _files(tmp_path) == before


def test_write_atomic_text_bytes_mode_and_crash(monkeypatch, tmp_path):
    p = write_atomic(tmp_path / "sub" / "a.txt", "héllo")
    assert p.read_text(encoding="utf-8") == "héllo" and p.stat().st_mode & 0o777 == 0o644
    write_atomic(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    _crash_keeps_old(monkeypatch, tmp_path, tmp_path / "b.bin", lambda: write_atomic(tmp_path / "b.bin", b"new"))


def test_study_writers_are_atomic(monkeypatch, tmp_path):
    ws = Workspace(SCALES["smoke"], results=tmp_path / "results", renders=tmp_path / "renders", progress=False)
    js = ws.study_dir("baseline") / "results.json"
    _crash_keeps_old(monkeypatch, tmp_path, js, lambda: write_json(js, {"complete": True, "progress": "1/1"}))
    assert write_json(js, {"complete": True, "progress": "1/1"}) == js  # same contents: left as is

    rep = Report("Baseline", ws, "baseline")
    rep.lines.append("text")
    _crash_keeps_old(monkeypatch, tmp_path, ws.study_dir("baseline") / "report.md", rep.write)

    idx = tmp_path / "results" / "README.md"
    _crash_keeps_old(monkeypatch, tmp_path, idx, lambda: write_index(tmp_path / "results"))
    assert "baseline" in idx.read_text()

    cost = Cost(best_f=[0.1, 0.09], missions=[3, 2], sim_s=[30.0, 20.0], seen={1, 2, 3, 4, 5})
    npz = tmp_path / "cost_x.npz"
    _crash_keeps_old(monkeypatch, tmp_path, npz, lambda: cost.save(npz))
    back = Cost.load(npz)
    assert back.best_f == cost.best_f and back.sim_s == cost.sim_s and back.seen == cost.seen
    with np.load(npz, allow_pickle=False) as d:
        assert list(d["missions"]) == [3, 2]
