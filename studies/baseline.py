"""Baseline capture: the study's baseline design (SPEC section 6) in the reference scenario (section 1).

One mission, simulated with a recorded trajectory, scored (fuel, I_CQI,
N_L, success, failure, peak thread tensions against their limits) and
rendered: key frames at t = 0, 10, 18, 25 s and the end, and an mp4.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from studies.common import (
    REPO_DIR,
    Budget,
    Report,
    Workspace,
    capture,
    finish,
    fmt,
    main_for,
    pyplot,
    read_json,
    save_figure,
    scale_note,
)

NAME = "baseline"


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    from tnmjx import baseline
    from tnmjx.design import catalogue

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    path = ws.study_dir(NAME) / "results.json"
    if path.is_file():  # one deterministic mission: a finished run with its frames and video is not redone
        old = read_json(path)
        r = old.get("renders", {})
        have = all(ws.result_file(f).is_file() for f in r.get("frames", ())) and (
            not ws.scale.video or (r.get("video") is not None and ws.render_file(r["video"]).is_file()))
        if old.get("complete") and have:
            plot(ws)
            report(ws)  # the report gives the wall time of the run that simulated it
            return old
    d = baseline()
    res = capture(ws, NAME, d, "baseline")
    limits = {
        "net": catalogue.thread_limit(d.material, d["r_thread"]),
        "corner": catalogue.thread_limit(d.material, d["r_corner"]),
    }
    res.update(name=NAME, scale=ws.scale.name, complete=True, progress="1 of 1 missions",
               thread_limits=limits)
    return finish(ws, sys.modules[__name__], res, started)


def plot(ws: Workspace) -> list[Path]:
    """The segment-lock and closing-tension figure of the baseline capture."""
    plt = pyplot()
    import numpy as np

    res = read_json(ws.study_dir(NAME) / "results.json")
    o = res["outcome"]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    seg = np.arange(1, 13)
    tension = np.array(o["closing_tension"], dtype=float)
    colors = ["tab:green" if lk else "tab:red" for lk in o["locked"]]
    ax.bar(seg, tension, color=colors)
    ax.set_xticks(seg)
    ax.set_xlabel("closing segment")
    ax.set_ylabel("tension at the end, N")
    ax.set_title(f"baseline: {o['n_locked']}/12 segments locked (green), I_CQI {o['cqi']:.3f}")
    path = save_figure(fig, ws.study_dir(NAME) / "closing_segments.png")
    return [path]


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    o = res["outcome"]
    rep = Report("Baseline capture", ws, NAME)
    rep.status(res, started)
    rep.para(scale_note(ws.scale) + " The baseline design of SPEC section 6 (thruster 1, material 1, "
             "N_k = 11, K_cls = 1, L_net = 22 m, L_ct = 2.414 m, m_MU = 2 kg) in the reference scenario.")
    rep.heading("Outcome")
    rep.table(["quantity", "value"], [
        ["success", o["success"]],
        ["fuel, kg", o["fuel"]],
        [f"objective f_MU (beta = {fmt(o.get('beta'))})", o["objective"]],
        ["I_CQI (success needs <= 2.5)", o["cqi"]],
        ["locked closing segments N_L", f"{o['n_locked']} / 12"],
        ["failure", o["failure"]],
        ["debris CoM inside the net's hull", o["inside"]],
        ["first contact, s", o["first_contact"]],
        ["hull volume V_n, m^3", o["V_n"]],
        ["hull area S_n, m^2", o["S_n"]],
        ["CoM distance q_n, m", o["q_n"]],
        ["physics step, s", o["timestep"]],
        ["simulation wall time, s", o["sim_wall_s"]],
    ])
    lim = res["thread_limits"]
    rep.heading("Peak thread tensions")
    rep.table(["thread class", "peak tension, N", "breaking load, N"], [
        ["net", o["peak_net"], lim["net"]],
        ["corner", o["peak_corner"], lim["corner"]],
        ["closing", o["peak_closing"], None],
        ["main tether", o["peak_tether"], None],
    ])
    unlocked = [i + 1 for i, lk in enumerate(o["locked"]) if not lk]
    if unlocked:
        rep.para(f"Segments not locked: {', '.join(map(str, unlocked))}. The closing winch pulls each segment "
                 "with a force capped at its stall force, and a segment locks once it has been reeled to its lock "
                 f"length; {len(unlocked)} segment(s) stalled before locking, so by SPEC section 5 the capture "
                 "does not count as a success" + (" although the debris is inside the net." if o["inside"] else ".")
                 + " At a tenth of the thread stiffness (the PRODUCTION fidelity) the same design locks all "
                 "twelve (README, Simulation): the result is sensitive to the thread model.")
    for p in ws.study_dir(NAME).glob("closing_segments.png"):
        rep.figure(p, "Closing-segment tensions at the end of the mission; green = locked")
    frames = res["renders"]["frames"]
    if frames:
        rep.heading("Renders")
        for f, t in zip(frames, res["renders"]["frame_times"], strict=True):
            rep.figure(ws.result_file(f), f"t = {fmt(t, 3)} s")
        if res["renders"]["video"]:
            video = ws.render_file(res["renders"]["video"]).resolve()
            shown = video.relative_to(REPO_DIR) if video.is_relative_to(REPO_DIR) else video
            rep.para(f"Video of the whole capture: `{shown}` (videos are not committed; rerun the study to "
                     "write it).")
    return rep.write()


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
