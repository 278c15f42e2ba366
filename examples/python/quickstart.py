"""nfloc from Python, notebook style: the bounds of Table I, a PEB map, localisation at 20 dB and
a peb-conditional design.

    pip install ./crates/nfloc-py matplotlib
    python examples/python/quickstart.py [--out DIR] [--trials N]

Writes DIR/peb_map.png (default DIR: the current directory).
"""

# %% Setup
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import nfloc  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", type=Path, default=Path("."))
ap.add_argument("--trials", type=int, default=50)
args = ap.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# %% The bounds of Table I (N = 256, N_d = 8, N_t = 16, 300 GHz, 30 GHz, M = 12, L = 256)
sc = nfloc.Scenario.table_i()
print(sc)
print("users (range m, angle rad):", np.round(sc.users_polar, 4).tolist())
focus = nfloc.Analog.preset("ps-focus", sc)
print(f"{'SNR[dB]':>8} {'bound':<12} {'PEB[m]':>10} {'mean PEB[m]':>12}")
for snr in (-20.0, -10.0, 0.0, 10.0):
    for bound in ("known-pilot", "conditional"):
        r = nfloc.crb(sc, focus, bound, snr_db=snr)
        print(f"{snr:8.1f} {bound:<12} {r.peb_m:10.3e} {r.peb_user_mean_m:12.3e}")

# %% A PEB map (KnownPilot, one user at each point, -10 dB per point) through ps-focus on user 0
x = np.linspace(0.1, 19.9, 100)
y = np.linspace(-9.9, 9.9, 100)
m = nfloc.peb_map(sc, focus, x, y, "known-pilot", snr_db=-10.0)
fig, ax = plt.subplots(figsize=(6.4, 5.2))
im = ax.pcolormesh(x, y, np.log10(m), shading="auto", cmap="viridis")
fig.colorbar(im, ax=ax, label="log10 PEB [m]")
ax.plot(*sc.users_xy.T, "r^", label="users (focus on user 0)")
ax.plot([0, 0], [0, 255 * 5e-4], "w-", lw=3, label="array")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title("KnownPilot PEB, one user, ps-focus on user 0, -10 dB")
ax.legend(loc="lower right")
fig.tight_layout()
png = args.out / "peb_map.png"
fig.savefig(png, dpi=100)
print(f"wrote {png} (PEB from {np.nanmin(m):.3e} m to {np.nanmax(m[np.isfinite(m)]):.3e} m)")

# %% Locate the users at 20 dB (Algorithm 1, Monte Carlo)
r = nfloc.locate(sc, focus, 20.0, args.trials, seed=1)
print(
    f"locate at 20 dB, {r.trials} trials: RMSE {r.rmse_m:.3e} m, Conditional PEB "
    f"{r.peb_conditional_m:.3e} m, efficiency {r.efficiency:.3f}, outliers {r.outlier_fraction:.3f}"
)
print("trial 0 estimates (x, y m):", np.round(r.estimates_xy_m[0], 4).tolist())

# %% Design the analog coefficients for the Conditional PEB
d = nfloc.design(sc, "peb-conditional")
rec = d.record
print(
    f"design peb-conditional: {rec['value']:.3e} m after {rec['rounds']} rounds "
    f"({'converged' if rec['converged'] else 'round limit'}), {rec['design_seconds']:.2f} s"
)
for snr in (-10.0, 10.0):
    before = nfloc.crb(sc, focus, "conditional", snr_db=snr).peb_m
    after = nfloc.crb(sc, d, "conditional", snr_db=snr).peb_m
    print(f"  Conditional PEB at {snr:5.1f} dB: ps-focus {before:.3e} m -> designed {after:.3e} m")
d.save(args.out / "designed_analog.json")
print(f"wrote {args.out / 'designed_analog.json'} (nfloc crb --analog-file reads it)")
