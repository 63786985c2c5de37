"""Every writer of results goes through one atomic write: a crash mid-write leaves the old file whole.

The crash is simulated by making :func:`os.replace` (the last step of an atomic write) fail (the
``crash_keeps_old`` fixture); a writer that wrote in place, or left its temporary file behind, fails these
tests.  The store export, design CSV and ``evaluate --out`` writers are checked in ``tests/evaluate``.
"""

from __future__ import annotations

import numpy as np

from studies.common import SCALES, Report, Workspace, write_index, write_json
from studies.compare import Cost
from tnmjx.fileio import savefig_atomic, write_atomic, write_csv_atomic


def test_write_atomic_text_bytes_mode_and_crash(crash_keeps_old, tmp_path):
    p = write_atomic(tmp_path / "sub" / "a.txt", "héllo")
    assert p.read_text(encoding="utf-8") == "héllo" and p.stat().st_mode & 0o777 == 0o644
    write_atomic(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    crash_keeps_old(tmp_path / "b.bin", lambda: write_atomic(tmp_path / "b.bin", b"new"))


def test_study_writers_are_atomic(crash_keeps_old, tmp_path):
    ws = Workspace(SCALES["smoke"], results=tmp_path / "results", renders=tmp_path / "renders", progress=False)
    js = ws.study_dir("baseline") / "results.json"
    crash_keeps_old(js, lambda: write_json(js, {"complete": True, "progress": "1/1"}))
    assert write_json(js, {"complete": True, "progress": "1/1"}) == js  # same contents: left as is

    rep = Report("Baseline", ws, "baseline")
    rep.lines.append("text")
    crash_keeps_old(ws.study_dir("baseline") / "report.md", rep.write)

    idx = tmp_path / "results" / "README.md"
    crash_keeps_old(idx, lambda: write_index(tmp_path / "results"))
    assert "baseline" in idx.read_text()

    cost = Cost(best_f=[0.1, 0.09], missions=[3, 2], sim_s=[30.0, 20.0], seen={1, 2, 3, 4, 5})
    npz = tmp_path / "cost_x.npz"
    crash_keeps_old(npz, lambda: cost.save(npz))
    back = Cost.load(npz)
    assert back.best_f == cost.best_f and back.sim_s == cost.sim_s and back.seen == cost.seen
    with np.load(npz, allow_pickle=False) as d:
        assert list(d["missions"]) == [3, 2]


def test_csv_and_figure_writers_are_atomic(crash_keeps_old, tmp_path):
    import csv

    from studies.common import pyplot, save_figure
    from tnmjx.recommend.plots import plot_history

    p = tmp_path / "t.csv"
    crash_keeps_old(p, lambda: write_csv_atomic(p, [["a", "b"], [1, "x,y"], [2.5, ""]]))
    with open(p, newline="") as fh:
        assert list(csv.reader(fh)) == [["a", "b"], ["1", "x,y"], ["2.5", ""]]

    plt = pyplot()

    def fig():
        f, ax = plt.subplots()
        ax.plot([0, 1], [1, 0])
        return f

    png = tmp_path / "fig" / "a.png"
    crash_keeps_old(png, lambda: save_figure(fig(), png))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = savefig_atomic(fig(), tmp_path / "fig" / "b.svg")
    assert b"<svg" in svg.read_bytes()[:400]
    plt.close("all")

    hist = [{"epoch": e, "train_edge": 1.0 / e, "val_edge": 1.2 / e, "train_cycle": 0.5 / e, "val_cycle": 0.6 / e,
             "train_sign_acc": 0.5 + 0.01 * e, "val_sign_acc": 0.5 + 0.01 * e} for e in range(1, 4)]
    curves = tmp_path / "train" / "curves.png"
    crash_keeps_old(curves, lambda: plot_history(hist, curves, best_epoch=2))
    assert curves.read_bytes()[:4] == b"\x89PNG"
