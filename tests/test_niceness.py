"""`--nice N`: work runs at nice N in a session of its own, with its status and interrupts passed through."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmtrack.cli import main
from swarmtrack.niceness import AUTOGROUP

pytestmark = pytest.mark.skipif(not hasattr(os, "setpriority"), reason="no process priorities here")

REPORT = """
import json, os, sys
from pathlib import Path
from swarmtrack.niceness import run_niced

def work():
    group = Path("/proc/self/autogroup")
    Path(sys.argv[1]).write_text(json.dumps({
        "nice": os.getpriority(os.PRIO_PROCESS, 0),
        "pid": os.getpid(),
        "parent_nice": os.getpriority(os.PRIO_PROCESS, os.getppid()),
        "own_session": os.getsid(0) == os.getpid(),
        "autogroup": group.read_text() if group.exists() else None,
    }))
    return 3

sys.exit(run_niced(19, work))
"""


def python(script: str, *args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *args], stderr=subprocess.PIPE, text=True, **kwargs)


def test_the_work_runs_at_the_nice_value_and_its_status_comes_back(tmp_path):
    out = tmp_path / "report.json"
    proc = python(REPORT, str(out))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    report = json.loads(out.read_text())
    assert report["nice"] == 19
    if AUTOGROUP.exists():  # Linux with autogroups: a child in a session of its own, the group lowered
        assert report["pid"] != proc.pid and report["own_session"]
        assert report["autogroup"].split()[-2:] == ["nice", "19"]
        assert report["parent_nice"] == os.getpriority(os.PRIO_PROCESS, 0)  # the caller keeps its priority


# Ctrl-C as from a terminal: a job started in the background by a non-interactive shell (`cmd &`)
# inherits SIGINT ignored, and so would this script and its niced child, which then sleeps on.
INTERRUPTIBLE = """
import signal, sys, time
from pathlib import Path
from swarmtrack.niceness import run_niced

signal.signal(signal.SIGINT, signal.default_int_handler)

def work():
    Path(sys.argv[1]).write_text("started")
    try:
        time.sleep(60)
    except KeyboardInterrupt:
        Path(sys.argv[1]).write_text("interrupted")
        return 130
    return 0

sys.exit(run_niced(19, work))
"""


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 128 + signal.SIGTERM)])
def test_an_interrupt_reaches_the_work(tmp_path, signum, status):
    marker = tmp_path / "marker"
    proc = python(INTERRUPTIBLE, str(marker))
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    if signum == signal.SIGINT:  # Ctrl-C: the work hears KeyboardInterrupt and stops in its own way
        assert marker.read_text() == "interrupted"


def test_a_crash_in_the_work_shows_its_traceback_and_status_1():
    proc = python("from swarmtrack.niceness import run_niced\nimport sys\n"
                  "def work():\n    raise RuntimeError('boom')\nsys.exit(run_niced(5, work))")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "RuntimeError: boom" in err


@pytest.mark.parametrize("value, says", [("20", "must be in 0..19"), ("-1", "must be in 0..19"),
                                         ("low", "not a whole number")])
def test_a_bad_nice_value_is_one_line_and_status_2(capsys, value, says):
    assert main(["train", "--algo", "fmasac", "--nice", value]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1


def test_train_with_nice_trains_and_reports_bad_input_in_one_line(tmp_path):
    command = [sys.executable, "-m", "swarmtrack.cli", "train", "--nice", "19", "--no-progress"]
    bad = subprocess.run([*command, "--algo", "nope"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("swarmtrack: error: unknown algo 'nope'")
    assert len(bad.stderr.strip().splitlines()) == 1
    run = tmp_path / "run"
    good = subprocess.run([*command, "--algo", "fmasac", "--steps", "800", "--out", str(run)], capture_output=True,
                          text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    assert "done: 800 steps" in good.stdout
    assert Path(run, "metrics.csv").exists()
