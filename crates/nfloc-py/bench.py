"""Speed of the Python bindings against the CLI and the numpy peer, in one run.

    python crates/nfloc-py/bench.py --cli target/release/nfloc \
        --baseline PATH/TO/numpy_baseline.py [--reps 3] [--threads 2]

Times (median of --reps wall times, time.perf_counter):
  peb_map  : the 200 x 200 heatmap grid (x = 0.05..19.95 m, y = -9.95..9.95 m, KnownPilot, K = 1,
             ps-focus on user 1 of Table I, -10 dB per point) through nfloc.peb_map, through
             `nfloc map --json` (a process: start-up, the same computation, JSON out), and the numpy
             peer's heatmap_known_peb (which also serves as a check of the values);
  locate   : 100 trials of Table I at 20 dB, ps-focus on user 0, through nfloc.locate and
             `nfloc locate --json` (the numpy peer has no estimator; its simulate_R, one synthesis,
             is set against nfloc.synthesize).
The numpy peer is loaded from --baseline; it is not part of the package. Its BLAS is held to one
thread (OPENBLAS_NUM_THREADS=1, set before numpy loads) as its docstring asks.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import nfloc  # noqa: E402


def median_time(fn, reps):
    ts, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cli", required=True, help="the nfloc binary (build it in the profile of the wheel)")
    ap.add_argument("--baseline", required=True, help="path of numpy_baseline.py")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None, help="locate threads (default: all cores)")
    args = ap.parse_args()

    spec = importlib.util.spec_from_file_location("numpy_baseline", args.baseline)
    peer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peer)

    sc = nfloc.Scenario.table_i()
    x = 0.05 + 0.1 * np.arange(200)
    y = -9.95 + 0.1 * np.arange(200)
    a1 = nfloc.Analog.preset("ps-focus", sc, focus_user=1)
    a0 = nfloc.Analog.preset("ps-focus", sc, focus_user=0)

    # --- peb_map -------------------------------------------------------------------------
    t_py, m = median_time(lambda: nfloc.peb_map(sc, a1, x, y, "known-pilot", snr_db=-10.0), args.reps)
    cmd = [args.cli, "map", "--analog", "ps-focus", "--focus-user", "1", "--snr-db", "-10", "--json",
           "--x-m", *(repr(float(v)) for v in x), "--y-m", *(repr(float(v)) for v in y)]

    def run_cli():
        return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout

    t_cli, out = median_time(run_cli, args.reps)
    cli_map = np.array([[np.inf if v is None else v for v in r] for r in json.loads(out)["peb_m"]])
    assert np.array_equal(cli_map, m), "the CLI's map differs from the Python call's"
    a_np, t0 = peer.ps_focus([peer.USERS[1][0]], [peer.USERS[1][1]])
    Qh = peer.combiner(a_np[0], t0)
    t_np, ref = median_time(lambda: peer.heatmap_known_peb(Qh), args.reps)
    ref = ref.reshape(200, 200).T  # the peer's cells are x-major; ours are one row per y
    rel = float(np.max(np.abs(m - ref) / ref))

    # --- locate --------------------------------------------------------------------------
    threads = [] if args.threads is None else ["--threads", str(args.threads)]
    t_loc_py, r = median_time(
        lambda: nfloc.locate(sc, a0, 20.0, 100, seed=1, threads=args.threads), args.reps
    )
    lcmd = [args.cli, "locate", "--analog", "ps-focus", "--snr-db", "20", "--trials", "100", "--json", *threads]
    t_loc_cli, lout = median_time(
        lambda: subprocess.run(lcmd, check=True, capture_output=True, text=True).stdout, args.reps
    )
    line = json.loads(lout)
    assert line["rmse_m"] == r.rmse_m, "the CLI's locate differs from the Python call's"
    t_syn_py, _ = median_time(lambda: nfloc.synthesize(sc, a0, -10.0, 1, 0), max(args.reps, 5))
    a_np0, _ = peer.ps_focus([peer.USERS[0][0]], [peer.USERS[0][1]])
    Q0 = peer.combiner(a_np0[0], t0)
    t_syn_np, _ = median_time(lambda: peer.simulate_R(Q0), max(args.reps, 5))

    rows = [
        ("peb_map 200x200", t_py, t_cli, t_np),
        ("locate 100 trials", t_loc_py, t_loc_cli, None),
        ("synthesize (one R_m set)", t_syn_py, None, t_syn_np),
    ]
    print(f"nfloc {nfloc.__version__}, numpy {np.__version__}, {os.cpu_count()} cores, median of {args.reps}")
    print(f"{'task':<26} {'Python[s]':>10} {'CLI[s]':>10} {'numpy[s]':>10} {'Py/CLI':>8} {'numpy/Py':>9}")

    def f(v):
        return f"{v:10.4g}" if v is not None else f"{'n/a':>10}"

    for name, p, c, n in rows:
        pc = f"{p / c:8.3f}" if c else f"{'n/a':>8}"
        npy = f"{n / p:9.1f}" if n else f"{'n/a':>9}"
        print(f"{name:<26} {f(p)} {f(c)} {f(n)} {pc} {npy}")
    print(f"peb_map vs the numpy peer: largest relative difference {rel:.3g}")
    print(f"locate: RMSE {r.rmse_m:.4g} m, Conditional PEB {r.peb_conditional_m:.4g} m (Python = CLI)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
