"""Shared fixtures: the nfloc CLI binary and helpers that run it.

The CLI is the reference: every Python function is compared with the CLI's ``--json`` output on
the same inputs. Build it first with ``cargo build --release --bin nfloc`` (or point ``NFLOC_CLI`` at a
binary). A missing binary is an error, never a skip: a suite that skips everything would pass.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def cli_path() -> Path:
    p = Path(os.environ.get("NFLOC_CLI", REPO / "target" / "release" / "nfloc"))
    if not p.is_file():
        raise RuntimeError(f"nfloc CLI not found at {p}: run `cargo build --release --bin nfloc` or set NFLOC_CLI")
    return p


@pytest.fixture(scope="session")
def cli():
    """``cli(*args)`` runs the CLI and returns the CompletedProcess (text mode)."""
    exe = cli_path()

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=600)
        if check and r.returncode != 0:
            raise AssertionError(f"nfloc {' '.join(map(str, args))} exited {r.returncode}: {r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    """``cli_json(*args)``: the CLI's JSON lines (``--json`` is added) as a list of dicts."""

    def run(*args: str) -> list[dict]:
        out = cli(*args, "--json").stdout
        return [json.loads(line) for line in out.splitlines() if line.strip()]

    return run


@pytest.fixture(scope="session")
def cli_error(cli):
    """``cli_error(*args)``: (exit status, message) of a CLI run that must fail; the message is
    stderr without the ``error: `` prefix."""

    def run(*args: str) -> tuple[int, str]:
        r = cli(*args, check=False)
        assert r.returncode != 0, f"nfloc {' '.join(map(str, args))} succeeded"
        assert r.stdout == "", "nothing on stdout on an error"
        msg = r.stderr.strip()
        assert msg.startswith("error: "), msg
        return r.returncode, msg[len("error: ") :]

    return run


@pytest.fixture(scope="session")
def sigint_during():
    """``sigint_during(setup, call, after_s, timeout_s)``: runs ``setup`` then ``call`` (Python
    source, one statement each; ``sys``, ``time`` and ``nfloc`` are imported) in a fresh
    interpreter, sends SIGINT ``after_s`` seconds after ``setup`` is done, and returns
    ``(returncode, stdout, stderr, latency_s)``. The child exits 0 printing ``interrupted …`` if
    the call raised KeyboardInterrupt, 3 printing ``finished`` if it ran to its end."""
    import signal
    import sys
    import textwrap
    import time

    def run(setup: str, call: str, after_s: float, timeout_s: float) -> tuple[int, str, str, float]:
        code = textwrap.dedent(
            f"""
            import sys, time, nfloc
            {setup}
            print("ready", flush=True)
            t0 = time.perf_counter()
            try:
                {call}
            except KeyboardInterrupt:
                print(f"interrupted {{time.perf_counter() - t0:.3f}}", flush=True)
                sys.exit(0)
            print("finished", flush=True)
            sys.exit(3)
            """
        )
        # The child gets SIGINT's default disposition back: a runner started as a background job
        # of a non-interactive shell (or under nohup) has SIGINT ignored, the ignored disposition
        # survives exec, and Python then installs no KeyboardInterrupt handler at all.
        p = subprocess.Popen(
            [sys.executable, "-c", code],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        assert p.stdout.readline().strip() == "ready"
        time.sleep(after_s)
        sent = time.perf_counter()
        p.send_signal(signal.SIGINT)
        try:
            out, err = p.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            # Never leave the child running (it would hold a core for the rest of the run).
            p.kill()
            p.communicate()
            raise
        return p.returncode, out, err, time.perf_counter() - sent

    return run
