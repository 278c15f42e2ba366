"""The long calls release the GIL, and Ctrl-C interrupts a long locate."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

import nfloc

SMALL = {
    "array": {"elements": 64},
    "band": {"subcarriers": 4},
    "hybrid": {"rf_chains": 8, "ttds_per_chain": 4},
    "signal": {"snapshots": 32, "snr_db": 20.0},
    "users": [{"range_m": 0.9, "angle_rad": 0.25}, {"range_m": 1.4, "angle_rad": -0.35}],
}


@pytest.fixture(scope="module")
def setup():
    sc = nfloc.Scenario.from_dict(SMALL)
    return sc, nfloc.Analog.preset("random", sc, seed=3)


def trials_for(sc, a, seconds):
    """Trials that take about ``seconds`` on one thread here."""
    t0 = time.perf_counter()
    nfloc.locate(sc, a, 20.0, 8, threads=1)
    per = (time.perf_counter() - t0) / 8
    return max(16, int(seconds / per))


def test_python_runs_while_locate_computes(setup):
    """A Python thread keeps ticking during locate: the GIL is released (with the GIL held it
    would tick at most once or twice over the whole call)."""
    sc, a = setup
    n = trials_for(sc, a, 1.0)
    ticks = 0
    done = threading.Event()

    def tick():
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.005)

    t = threading.Thread(target=tick)
    t.start()
    time.sleep(0.02)
    before = ticks
    t0 = time.perf_counter()
    nfloc.locate(sc, a, 20.0, n, threads=1)
    elapsed = time.perf_counter() - t0
    during = ticks - before
    done.set()
    t.join()
    assert elapsed > 0.3, f"the call took only {elapsed:.3f} s; the test needs a long call"
    assert during >= 20, f"{during} ticks in {elapsed:.2f} s of locate"


def test_two_threads_locate_concurrently(setup):
    """A short locate on the main thread starts and finishes while a long one runs on another
    thread. If either call held the GIL, the main call could not start before the other call
    ended."""
    sc, a = setup
    n = trials_for(sc, a, 1.5)
    times = {}
    results = {}
    started = threading.Event()

    def long_call():
        started.set()
        results["long"] = nfloc.locate(sc, a, 20.0, n, seed=2, threads=1)
        times["long_end"] = time.perf_counter()

    t = threading.Thread(target=long_call)
    t.start()
    started.wait()
    time.sleep(0.1)
    short = nfloc.locate(sc, a, 20.0, 16, seed=2, threads=1)
    times["short_end"] = time.perf_counter()
    t.join()
    assert times["short_end"] < times["long_end"], "the short call waited for the long one"
    # Both computed the same trials for the shared indices (concurrency changes no number).
    np.testing.assert_array_equal(short.estimates, results["long"].estimates[:16])


def test_ctrl_c_interrupts_locate(sigint_during):
    """SIGINT during a long locate raises KeyboardInterrupt within a chunk of trials."""
    code, out, err, latency = sigint_during(
        f"sc = nfloc.Scenario.from_dict({SMALL!r}); a = nfloc.Analog.preset('random', sc, seed=3)",
        "nfloc.locate(sc, a, 20.0, 1_000_000, threads=1)",
        1.0,
        60,
    )
    assert code == 0, (out, err)
    assert out.startswith("interrupted"), (out, err)
    # A chunk is 32 trials of a few ms (debug or release): far below 30 s even on a loaded machine.
    assert latency < 30, f"{latency:.1f} s from SIGINT to KeyboardInterrupt"


def test_api_names():
    for name in [
        "Scenario", "Analog", "crb", "peb_map", "synthesize", "estimate", "locate", "design", "figure",
    ]:
        assert hasattr(nfloc, name), name
    for name in ["table_i", "from_toml", "from_dict", "to_dict"]:
        assert hasattr(nfloc.Scenario, name), name
    for name in ["preset", "from_file", "save", "phases_rad", "delays_s"]:
        assert hasattr(nfloc.Analog, name), name
    here = os.path.dirname(nfloc.__file__)
    assert os.path.isfile(os.path.join(here, "py.typed"))
    assert os.path.isfile(os.path.join(here, "_nfloc.pyi"))
