"""Crash and resume: a SIGKILLed evaluation loses nothing committed and simulates nothing twice."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from _evaluate_helpers import SHORT, aiming_variants

from tnmjx.design import reference_scenario
from tnmjx.evaluate import Store, key_of

SCRIPT = Path(__file__).with_name("_evaluate_kill_script.py")


def _committed(db: Path) -> set[str]:
    if not db.exists():
        return set()
    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return {r[0] for r in conn.execute("SELECT key FROM evaluations")}
        finally:
            conn.close()
    except sqlite3.Error:
        return set()


def _markers(log: Path, tag: str) -> list[str]:
    if not log.exists():
        return []
    return [line.split()[1] for line in log.read_text().splitlines() if line.startswith(tag + " ")]


def test_sigkill_mid_run_then_resume(tmp_path):
    db, log = tmp_path / "study.db", tmp_path / "sim.log"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), str(db), str(log), "run1", "0.4"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while len(_committed(db)) < 12 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        assert proc.poll() is None, f"finished before the kill: {proc.stdout.read().decode()[-2000:]}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    after_kill = _committed(db)
    run1 = _markers(log, "run1")
    assert 12 <= len(after_kill) < 40
    assert len(after_kill) % 4 == 0, "a batch is committed whole or not at all"
    assert after_kill <= set(run1), "only simulated designs are stored"
    lost = set(run1) - after_kill
    assert len(lost) <= 4, "at most the batch in flight at the kill is lost"

    done = subprocess.run([sys.executable, str(SCRIPT), str(db), str(log), "run2", "0"], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    run2 = _markers(log, "run2")
    keys = {key_of(d, reference_scenario(), SHORT) for d in aiming_variants(40)}
    assert not set(run2) & after_kill, "nothing committed before the crash is simulated again"
    assert len(run2) == len(set(run2)) == 40 - len(after_kill)
    assert set(run2) | after_kill == keys
    assert f"simulated {40 - len(after_kill)}" in done.stdout
    with Store(db) as st:
        assert len(st) == 40
        assert {r["key"] for r in st.rows(("key",))} == keys
        assert st.integrity_check() == "ok"
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()

    # a third run finds everything stored and simulates nothing
    again = subprocess.run([sys.executable, str(SCRIPT), str(db), str(log), "run3", "0"], env=env,
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert _markers(log, "run3") == [] and "simulated 0" in again.stdout
