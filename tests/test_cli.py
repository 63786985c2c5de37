"""The tnmjx command line."""

import json
import subprocess
import sys

import pytest

from tnmjx.cli import main
from tnmjx.design import baseline


def test_models_command_writes_and_validates(tmp_path, capsys):
    assert main(["models", "--out", str(tmp_path), "--quiet"]) == 0
    files = sorted(p.name for p in tmp_path.glob("*.xml"))
    assert len(files) == 12 and "nk11_kcls+1.xml" in files
    assert "12 shape models written" in capsys.readouterr().out


def test_design_command_reads_json(tmp_path, capsys):
    path = tmp_path / "d.json"
    path.write_text(baseline().replace(L_net=23.0).to_json())
    assert main(["design", str(path)]) == 0
    rows = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines() if line.strip()}
    assert rows["L_net"][:2] == ["23", "m"] and rows["dx_1"][:2] == ["0", "m"]
    assert rows["L_ct"][:2] == ["2.414", "m"] and "outside optimization bounds" in " ".join(rows["L_ct"])
    assert rows["combination"][0] == "7:" and "N_k 11, K_cls +1" in " ".join(rows["combination"])


def test_bad_design_file_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "bad.json"
    data = json.loads(baseline().to_json())
    data["continuous"]["L_net"] = 40.0
    path.write_text(json.dumps(data))
    assert main(["simulate", "--design", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "L_net" in err and "[19, 25] m" in err


def test_simulate_command_prints_the_outcome_table():
    proc = subprocess.run(
        [sys.executable, "-m", "tnmjx.cli", "simulate", "--t-end", "0.3", "--fidelity", "production", "--quiet"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    rows = dict(line.split(None, 1) if not line.startswith(("locked", "peak", "first", "time", "debris"))
                else (line[:18].strip(), line[18:]) for line in proc.stdout.splitlines() if line.strip())
    assert rows["design"].startswith("combination 7") and rows["success"] == "False"  # 0.3 s: no capture yet
    fuel = float(rows["fuel"].split()[0])
    # the MUs have fired, at most all four at full thrust (thruster 1: 8.9 N, I_sp 60 s) for the 0.3 s
    assert 0.0 < fuel <= 4 * 8.9 * 0.3 / (60.0 * 9.80665) * (1 + 1e-3) and rows["fuel"].endswith("kg")
    assert rows["locked segments"] == "0 / 12" and rows["failure"] == "none"
    peaks = dict(p.split()[:2] for p in rows["peak tension"].split(", "))
    assert set(peaks) == {"net", "corner", "closing", "tether"}
    assert all(float(v) >= 0.0 and not v.startswith("-") for v in peaks.values()), peaks


def test_an_interrupt_is_one_line_and_exit_status_130(monkeypatch, capsys, tmp_path):
    import tnmjx.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_cmd_models", interrupted)
    assert cli.main(["models", "--out", str(tmp_path), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "run the same command again to resume" in err and "Traceback" not in err


def test_main_job_workers_default_and_bad_value(tmp_path, capsys):
    from tnmjx.cli import main_workers

    assert [main_workers(cores=c) for c in (1, 2, 16)] == [1, 2, 2]
    out = tmp_path / "models"
    assert main(["main", "--out", str(out), "--workers", "0"]) == 2
    assert "workers" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("when", ["start-up", "mission loop"])
def test_sigterm_ends_a_long_command_like_an_interrupt(when):
    """A background job (SIGINT ignored, as a shell starts it) stopped with SIGTERM ends with one line and 143.

    At start-up the signal can land in JAX's compilation of the MPC step or in its garbage collector callback
    (see tnmjx.command); in the mission loop, between control periods.
    """
    import signal

    code = ("import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); from tnmjx.cli import entry; "
            "entry(['simulate', '--fidelity', 'reference'])")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stderr.read(1)  # the command has set its handler and started
        while when == "mission loop" and "tick/s" not in first and proc.poll() is None:
            first += proc.stderr.read(1)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    err = first + err
    assert proc.returncode == 143, err[-2000:]
    assert "terminated" in err and "run the same command again to resume" in err and "Traceback" not in err
    assert "fuel" not in out  # it did not run to the end


def test_a_stop_during_a_jax_compilation_exits_143_not_a_crash():
    """SIGTERM while the main thread waits on an XLA compilation: the compilation goes on in XLA's threads.

    Ended with ``sys.exit``, the interpreter's finalization then crashes in that thread (SIGSEGV or SIGABRT:
    exit status -11 or -6); :func:`exit_process` skips the finalization once the command has unwound.
    """
    code = (
        "import os, signal, sys, threading\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "import jax, jax.numpy as jnp\n"
        "from tnmjx.command import exit_process, run_command\n"
        "def chain(x):\n"
        "    for i in range(1000):\n"
        "        x = jnp.sin(x) * 1.0001 + jnp.cos(x * i)\n"
        "    return x\n"
        "def work():\n"
        "    lowered = jax.jit(chain).lower(jnp.ones(3))  # traced; XLA's compilation takes seconds\n"
        "    kill = lambda: os.kill(os.getpid(), signal.SIGTERM)\n"
        "    threading.Timer(0.3, kill).start()\n"
        "    lowered.compile()\n"
        "    print('compiled before the signal', file=sys.stderr)\n"
        "    return 0\n"
        "exit_process(run_command('probe', work))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 143, proc.stderr[-2000:]
    assert "probe: terminated" in proc.stderr and "compiled before the signal" not in proc.stderr


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGINT"])
def test_a_lost_stop_is_raised_again_at_the_next_check(monkeypatch, signum):
    """A stop whose raise Python ignores still stops the command at check_stop, without a traceback.

    It came inside a garbage collector callback, as in JAX's ``_xla_gc_callback``, where it was seen lost.
    Other ignored exceptions are still reported.
    """
    import gc
    import os
    import signal

    from tnmjx.command import Terminated, check_stop, stops_as_interrupts

    signum = getattr(signal, signum)
    raised = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    reported = []

    def hook(unraisable):
        reported.append(unraisable.exc_type)

    monkeypatch.setattr(sys, "unraisablehook", hook)

    def signalled_in_callback(phase, info):
        if phase == "start":
            os.kill(os.getpid(), signum)
            for _ in range(1000):  # the handler runs here, and its exception is ignored
                pass

    class FailsInDel:
        def __del__(self):
            raise ValueError("not a stop")

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a foreground command
    try:
        with stops_as_interrupts():
            FailsInDel()
            gc.callbacks.append(signalled_in_callback)
            try:
                gc.collect()
            finally:
                gc.callbacks.remove(signalled_in_callback)
            # reaching this line means the raise was lost; only the unrelated exception was reported
            assert reported == [ValueError]
            with pytest.raises(raised) as exc:
                check_stop()
            assert exc.type is raised
        check_stop()  # nothing is pending once the block has ended
        assert sys.unraisablehook is hook and reported == [ValueError]  # the hook is restored
    except KeyboardInterrupt:
        pytest.fail("the stop was raised where it should have been lost")
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_ignored_sigint_stays_ignored_and_handlers_are_restored():
    import signal

    from tnmjx.command import stops_as_interrupts

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell starts a background job
    term = signal.getsignal(signal.SIGTERM)
    try:
        with stops_as_interrupts():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) is not term
        assert signal.getsignal(signal.SIGTERM) is term
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_command_logs_warnings_but_not_libraries_info_lines():
    """A library's module-level logging.debug (mujoco.mjx makes one) must not turn on INFO lines (Dask's)."""
    code = (
        "import logging, sys\n"
        "from tnmjx.command import run_command\n"
        "def work():\n"
        "    logging.debug('picking a device')  # what mujoco.mjx does: basicConfig() if the root has no handler\n"
        "    log = logging.getLogger('distributed.scheduler')\n"
        "    log.setLevel(logging.INFO)\n"
        "    log.info('State start')\n"
        "    log.warning('a real warning')\n"
        "    return 0\n"
        "sys.exit(run_command('probe', work))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "State start" not in proc.stderr
    assert "WARNING distributed.scheduler: a real warning" in proc.stderr
