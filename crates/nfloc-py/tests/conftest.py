"""Shared fixtures: the nfloc CLI binary and helpers that run it.

The CLI is the reference: every Python function is compared with the CLI's ``--json`` output on
the same inputs. Build it first with ``cargo build --bin nfloc`` (or point ``NFLOC_CLI`` at a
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
    p = Path(os.environ.get("NFLOC_CLI", REPO / "target" / "debug" / "nfloc"))
    if not p.is_file():
        raise RuntimeError(f"nfloc CLI not found at {p}: run `cargo build --bin nfloc` or set NFLOC_CLI")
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
