"""Planar arrays (``array.rows >= 2``, docs/model.md §10) against the CLI's --json output, to the
bit, and the 3-D shapes and identities of what the package returns.

The comparisons are exact (``==``), as in test_against_cli.py: both sides print or hold the same
doubles. Wall times are left out.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import nfloc

REPO = Path(__file__).resolve().parents[3]
URA_C = REPO / "examples" / "configs" / "ura-c.toml"

# 32 x 4 elements, 4 subcarriers: a planar Monte Carlo of a few trials runs in well under a second.
SMALL_PLANAR_TOML = """
[array]
elements = 32
rows = 4
[band]
subcarriers = 4
[hybrid]
rf_chains = 8
ttds_per_chain = 4
[signal]
snapshots = 32
snr_db = 0.0
[[users]]
range_m = 1.0
angle_rad = 0.3
elevation_rad = 0.1
[[users]]
range_m = 1.5
angle_rad = -0.3
elevation_rad = -0.1
"""


@pytest.fixture(scope="module")
def ura_c():
    return nfloc.Scenario.from_toml(URA_C)


@pytest.fixture(scope="module")
def small_planar(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "small-planar.toml"
    path.write_text(SMALL_PLANAR_TOML)
    return nfloc.Scenario.from_toml(path), path


def test_planar_scenario_is_the_cli_config(cli, ura_c):
    printed = tomllib.loads(cli("crb", "--config", URA_C, "--print-config").stdout)
    assert ura_c.to_dict() == printed
    assert ura_c.is_planar and ura_c.rows == 8 and ura_c.elements == 128 and ura_c.rf_chains == 16
    assert "N=128x8" in repr(ura_c)
    # (d, θ, φ) per user, and x = d cos φ cos θ, y = d cos φ sin θ, z = d sin φ (docs/model.md §10).
    assert ura_c.users_polar.shape == (2, 3)
    users = [[u["range_m"], u["angle_rad"], u["elevation_rad"]] for u in printed["users"]]
    np.testing.assert_array_equal(ura_c.users_polar, users)
    d, th, ph = ura_c.users_polar.T
    xyz = np.c_[d * np.cos(ph) * np.cos(th), d * np.cos(ph) * np.sin(th), d * np.sin(ph)]
    np.testing.assert_allclose(ura_c.users_xyz, xyz, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="users_xyz"):
        ura_c.users_xy  # noqa: B018
    # A linear scenario: not planar, z = 0.
    lin = nfloc.Scenario.table_i()
    assert not lin.is_planar and lin.rows == 1
    np.testing.assert_array_equal(lin.users_xyz, np.c_[lin.users_xy, np.zeros(2)])


@pytest.mark.parametrize("analog", ["unit", "random", "ps-focus", "ttd-focus", "fully-digital"])
def test_planar_crb_equals_cli(cli_json, ura_c, analog):
    a = nfloc.Analog.preset(analog, ura_c, seed=3)
    bounds = ["known-pilot", "conditional", "paper-style"]
    lines = cli_json(
        "crb", "--config", URA_C, "--analog", analog, "--seed", "3", "--bound", ",".join(bounds), "--snr-db", "-10", "10"
    )
    assert len(lines) == 6
    for line in lines:
        r = nfloc.crb(ura_c, a, line["bound"], snr_db=line["snr_db"])
        assert r.to_dict() == line
        assert list(r.std_elevation_rad) == line["std_elevation_rad"]
        # 3K x 3K in the order [d.., θ.., φ..]; the standard deviations are the CRB's diagonal.
        assert r.fim.shape == (6, 6) and r.crb_polar.shape == (6, 6)
        np.testing.assert_allclose(r.fim, r.fim.T, rtol=1e-12, atol=0)
        sd = np.sqrt(np.diag(r.crb_polar))
        np.testing.assert_allclose(r.std_range_m, sd[:2], rtol=1e-12)
        np.testing.assert_allclose(r.std_angle_rad, sd[2:4], rtol=1e-12)
        np.testing.assert_allclose(r.std_elevation_rad, sd[4:], rtol=1e-12)
        # Equilibrated product F F⁻¹ = I (entries span many decades).
        dd = 1 / np.sqrt(np.diag(r.fim))
        ident = (dd[:, None] * r.fim * dd[None, :]) @ (r.crb_polar / dd[:, None] / dd[None, :])
        np.testing.assert_allclose(ident, np.eye(6), rtol=0, atol=1e-8)


def test_planar_crb_ura_c_magnitudes(ura_c):
    # docs/model.md §10's URA-C row: total PEB 0.022 m (KnownPilot) and 0.84 m (Conditional) at
    # −10 dB with ps-focus, to the two digits it gives; the bounds scale as 1/sqrt(SNR).
    a = nfloc.Analog.preset("ps-focus", ura_c)
    k, c = nfloc.crb(ura_c, a, "known-pilot"), nfloc.crb(ura_c, a, "conditional")
    assert k.snr_db == c.snr_db == -10.0
    assert round(k.peb_m, 3) == 0.022 and round(c.peb_m, 2) == 0.84
    k10 = nfloc.crb(ura_c, a, "known-pilot", snr_db=10.0)
    assert k10.peb_m == pytest.approx(k.peb_m / 10, rel=1e-12)


def test_linear_crb_has_no_elevation():
    sc = nfloc.Scenario.table_i()
    r = nfloc.crb(sc, nfloc.Analog.preset("unit", sc))
    assert r.std_elevation_rad is None and "std_elevation_rad" not in r.to_dict()


def test_planar_analog_file_round_trip(cli_json, ura_c, tmp_path):
    a = nfloc.Analog.preset("ttd-focus", ura_c, focus_user=1)
    assert a.phases_rad.shape == (1024,) and a.delays_s.shape == (16, 8)
    f = tmp_path / "a.json"
    a.save(f)
    b = nfloc.Analog.from_file(f)
    (line,) = cli_json("crb", "--config", URA_C, "--analog-file", f, "--bound", "conditional")
    assert nfloc.crb(ura_c, b, "conditional").to_dict() == line
    # A linear file does not fit the planar array: the CLI's mismatch message.
    lin = nfloc.Scenario.table_i()
    with pytest.raises(ValueError, match="phases"):
        nfloc.crb(ura_c, nfloc.Analog.preset("unit", lin))


def test_planar_locate_equals_cli(cli_json, small_planar):
    sc, path = small_planar
    a = nfloc.Analog.preset("random", sc, seed=3)
    (line,) = cli_json(
        "locate", "--config", path, "--analog", "random", "--seed", "3", "--snr-db", "20", "--trials", "8"
    )
    r = nfloc.locate(sc, a, 20.0, 8, seed=3, threads=2)
    d = r.to_dict()
    d.pop("seconds_per_trial")
    line.pop("seconds_per_trial")
    assert d == line
    assert r.estimates.shape == (8, 2, 3) and r.estimates_xyz_m.shape == (8, 2, 3)
    assert r.errors_xyz_m.shape == (8, 2, 3) and r.bias_xyz_m.shape == (2, 3)
    assert r.estimates_xy_m is None and r.errors_xy_m is None and r.bias_xy_m is None
    # errors = estimates − truth (Cartesian); RMSE_k and the bias from the per-trial errors.
    np.testing.assert_allclose(r.estimates_xyz_m - sc.users_xyz[None], r.errors_xyz_m, rtol=0, atol=1e-13)
    err = np.linalg.norm(r.errors_xyz_m, axis=2)
    np.testing.assert_allclose(r.rmse_per_user_m, np.sqrt((err**2).mean(axis=0)), rtol=1e-13)
    np.testing.assert_allclose(r.bias_xyz_m, r.errors_xyz_m.mean(axis=0), rtol=1e-12, atol=1e-15)
    # (d, θ, φ) and (x, y, z) of the same estimates.
    d_, th, ph = np.moveaxis(r.estimates, 2, 0)
    xyz = np.stack([d_ * np.cos(ph) * np.cos(th), d_ * np.cos(ph) * np.sin(th), d_ * np.sin(ph)], axis=2)
    np.testing.assert_allclose(r.estimates_xyz_m, xyz, rtol=0, atol=1e-13)
    # Meaningful: distinct trials, within a few bounds of the users at 20 dB (this seed: 1.1).
    assert len({tuple(e.ravel()) for e in r.estimates}) == 8
    assert r.outlier_fraction == 0.0 and r.efficiency < 3


def test_planar_locate_threads_do_not_change_numbers(small_planar):
    sc, _ = small_planar
    a = nfloc.Analog.preset("random", sc, seed=3)
    one = nfloc.locate(sc, a, 20.0, 6, seed=5, threads=1)
    two = nfloc.locate(sc, a, 20.0, 6, seed=5, threads=2)
    np.testing.assert_array_equal(one.estimates, two.estimates)
    assert one.rmse_m == two.rmse_m


def test_linear_locate_xyz_is_xy_with_zero_z():
    d = tomllib.loads(SMALL_PLANAR_TOML)
    d["array"]["rows"] = 1
    for u in d["users"]:
        del u["elevation_rad"]
    sc = nfloc.Scenario.from_dict(d)
    a = nfloc.Analog.preset("random", sc, seed=3)
    r = nfloc.locate(sc, a, 20.0, 4, seed=3)
    np.testing.assert_array_equal(r.estimates_xyz_m[..., :2], r.estimates_xy_m)
    np.testing.assert_array_equal(r.errors_xyz_m[..., :2], r.errors_xy_m)
    assert (r.estimates_xyz_m[..., 2] == 0).all() and (r.bias_xyz_m[:, 2] == 0).all()


def test_planar_design_equals_cli(cli_json, small_planar, tmp_path):
    sc, path = small_planar
    out = tmp_path / "d.json"
    (meta,) = cli_json(
        "design", "--config", path, "--objective", "peb-conditional", "--max-rounds", "2", "--out", out
    )
    d = nfloc.design(sc, "peb-conditional", max_rounds=2)
    rec = d.record
    for m in (rec, meta):
        m.pop("design_seconds")
    assert rec == meta
    f = json.loads(out.read_text())
    assert list(d.phases_rad) == f["phases_rad"] and d.delays_s.tolist() == f["delays_s"]
    assert d.phases_rad.shape == (128,)
    # The designed analog gives the bound its record states.
    assert nfloc.crb(sc, d, "conditional").peb_m == meta["bounds_at_true_positions"]["peb_conditional_m"]


def test_planar_design_at_positions_equals_cli(cli_json, small_planar, tmp_path):
    sc, path = small_planar
    at = "0.9,0.3,0.1;1.4,-0.4,-0.15"
    (meta,) = cli_json(
        "design", "--config", path, "--objective", "trace-known", "--at", at, "--t-max", "0",
        "--max-rounds", "2", "--out", tmp_path / "e.json",
    )
    meta.pop("design_seconds")
    for where in (at, np.array([[0.9, 0.3, 0.1], [1.4, -0.4, -0.15]])):
        d = nfloc.design(sc, "trace-known", at=where, t_max=0.0, max_rounds=2)
        rec = d.record
        rec.pop("design_seconds")
        assert rec == meta
        assert (d.delays_s == 0).all()


@pytest.mark.parametrize("bound", ["known-pilot", "conditional"])
def test_planar_peb_map_equals_cli(cli_json, ura_c, bound):
    a = nfloc.Analog.preset("ps-focus", ura_c)
    x, y = np.array([1.0, 2.5, 4.0]), np.array([-1.0, 0.5, 2.0, 3.5])
    m = nfloc.peb_map(ura_c, a, x, y, bound=bound, z_m=0.3)
    assert m.shape == (4, 3)
    (line,) = cli_json(
        "map", "--config", URA_C, "--analog", "ps-focus", "--bound", bound,
        "--x-m", *map(repr, x.tolist()), "--y-m", *map(repr, y.tolist()), "--z-m", "0.3",
    )
    assert line["plane"] == "xy" and line["z_m"] == 0.3 and line["x_m"] == list(x) and line["y_m"] == list(y)
    np.testing.assert_array_equal(m, np.array(line["peb_m"]))
    # The y-z plane at x = 4 m: len(z) rows of len(y).
    yy, zz = np.array([0.0, 2.0, 3.0]), np.array([-0.4, 0.0, 0.4])
    m = nfloc.peb_map(ura_c, a, 4.0, yy, bound=bound, z_m=zz, plane="yz")
    assert m.shape == (3, 3) and np.isfinite(m).all()
    (line,) = cli_json(
        "map", "--config", URA_C, "--analog", "ps-focus", "--bound", bound, "--plane", "yz",
        "--x-m", "4", "--y-m", *map(repr, yy.tolist()), "--z-m", *map(repr, zz.tolist()),
    )
    assert line["plane"] == "yz" and line["x_m"] == 4.0 and line["z_m"] == list(zz)
    np.testing.assert_array_equal(m, np.array(line["peb_m"]))


def test_planar_peb_map_cells_equal_single_user_bounds(cli_json, tmp_path):
    """Independent check of the planar map's K = 1 path: each cell against the general 3K FIM of
    a one-user planar scenario through the CLI's crb (different arithmetic: the map's own
    single-user assembly and closed-form Cartesian transform against the general FIM's
    equilibrated inverse; both are exact to ~1e-12 here, 1e-9 leaves room for the conditioning)."""
    cfg = tomllib.loads(URA_C.read_text())
    sc = nfloc.Scenario.from_dict(cfg)
    a = nfloc.Analog.preset("unit", sc)
    pts = [(2.0, 0.5, 0.2), (3.0, -1.0, -0.3)]
    for plane in ["xy", "yz"]:
        for (x, y, z) in pts:
            if plane == "xy":
                m = nfloc.peb_map(sc, a, [x], [y], bound="conditional", snr_db=5.0, z_m=z)
            else:
                m = nfloc.peb_map(sc, a, x, [y], bound="conditional", snr_db=5.0, z_m=[z], plane="yz")
            d = float(np.sqrt(x * x + y * y + z * z))
            th, ph = float(np.arctan2(y, x)), float(np.arctan2(z, np.hypot(x, y)))
            one = dict(cfg, users=[{"range_m": d, "angle_rad": th, "elevation_rad": ph}])
            path = tmp_path / f"one_{plane}_{x}.toml"
            path.write_text(nfloc.Scenario.from_dict(one).to_toml())
            (line,) = cli_json("crb", "--config", path, "--analog", "unit", "--bound", "conditional", "--snr-db", "5")
            assert m[0, 0] == pytest.approx(line["peb_m"], rel=1e-9, abs=0)


def test_planar_synthesize_then_estimate_equals_locate_trial_by_trial(small_planar):
    sc, _ = small_planar
    a = nfloc.Analog.preset("random", sc, seed=3)
    trials, seed, snr = 6, 7, 20.0
    r = nfloc.locate(sc, a, snr, trials, seed=seed)
    for t in range(trials):
        cov = nfloc.synthesize(sc, a, snr, seed, t)
        assert cov.shape == (4, 8, 8) and cov.dtype == np.complex128
        np.testing.assert_allclose(cov, np.conj(np.transpose(cov, (0, 2, 1))), rtol=0, atol=1e-12 * abs(cov).max())
        e = nfloc.estimate(sc, a, cov)
        np.testing.assert_array_equal(e.matched_polar, r.estimates[t])
        np.testing.assert_array_equal(e.matched_xyz_m, r.estimates_xyz_m[t])
        assert e.polar.shape == (2, 3) and e.xy_m is None and e.matched_xy_m is None
        assert sorted(map(tuple, e.polar)) == sorted(map(tuple, e.matched_polar))
        assert e.steps and e.steps[-1]["log_likelihood"] == e.log_likelihood
        assert e.steps[0]["estimates_polar"].shape == (1, 3)
    assert not np.array_equal(nfloc.synthesize(sc, a, snr, seed, 0), nfloc.synthesize(sc, a, snr, seed, 1))
    # A covariance of the wrong shape is a usage error naming what is wrong.
    with pytest.raises(ValueError, match="covariances"):
        nfloc.estimate(sc, a, np.zeros((4, 6, 6), complex))
