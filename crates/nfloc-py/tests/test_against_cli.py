"""Every function against the CLI's --json output on the same inputs, to the bit.

JSON numbers are written by serde_json with round-trip precision and read by Python's float
parser, both correctly rounded, so equal doubles compare equal: the comparisons are exact
(``==`` on dicts of floats), apart from wall times.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import nfloc

PRESETS = ["unit", "random", "ps-focus", "ttd-focus"]
BOUNDS = ["known-pilot", "conditional", "paper-style"]

SMALL_TOML = """
[array]
elements = 64
[band]
subcarriers = 4
[hybrid]
rf_chains = 8
ttds_per_chain = 4
[signal]
snapshots = 32
snr_db = 0.0
[[users]]
range_m = 0.9
angle_rad = 0.25
[[users]]
range_m = 1.4
angle_rad = -0.35
"""


@pytest.fixture(scope="module")
def table_i():
    return nfloc.Scenario.table_i()


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 64-element, 4-subcarrier scenario (fast Monte Carlo in a debug CLI) and its file."""
    path = tmp_path_factory.mktemp("cfg") / "small.toml"
    path.write_text(SMALL_TOML)
    return nfloc.Scenario.from_toml(path), path


def test_table_i_is_the_cli_default(cli, table_i):
    import tomllib

    printed = tomllib.loads(cli("crb", "--print-config").stdout)
    assert table_i.to_dict() == printed
    assert table_i.elements == 256 and table_i.rf_chains == 8 and table_i.subcarriers == 12
    assert table_i.users_polar.shape == (2, 2)
    np.testing.assert_array_equal(table_i.users_polar[:, 0], [8.0, 8.0])
    # x = d cos θ, y = d sin θ (docs/model.md §1), to rounding.
    d, th = table_i.users_polar.T
    np.testing.assert_allclose(table_i.users_xy, np.c_[d * np.cos(th), d * np.sin(th)], rtol=0, atol=1e-14)


def test_from_dict_equals_from_toml(small):
    sc, path = small
    import tomllib

    d = tomllib.loads(path.read_text())
    again = nfloc.Scenario.from_dict(d)
    assert again.to_dict() == sc.to_dict()
    # numpy scalars are accepted as numbers.
    d["array"]["elements"] = np.int64(64)
    d["signal"]["snr_db"] = np.float64(0.0)
    assert nfloc.Scenario.from_dict(d).to_dict() == sc.to_dict()
    # to_dict round-trips.
    assert nfloc.Scenario.from_dict(sc.to_dict()).to_dict() == sc.to_dict()


@pytest.mark.parametrize("analog", PRESETS)
def test_crb_equals_cli(cli_json, table_i, analog):
    a = nfloc.Analog.preset(analog, table_i, seed=3)
    lines = cli_json(
        "crb", "--analog", analog, "--seed", "3", "--bound", ",".join(BOUNDS), "--snr-db", "-20", "10"
    )
    assert len(lines) == 6
    for line in lines:
        r = nfloc.crb(table_i, a, line["bound"], snr_db=line["snr_db"])
        assert r.to_dict() == line
        assert r.peb_m == line["peb_m"] and list(r.peb_per_user_m) == line["peb_per_user_m"]
        assert list(r.std_range_m) == line["std_range_m"]
        # The FIM and its inverse: 2K x 2K, symmetric, inverse of each other.
        assert r.fim.shape == (4, 4) and r.crb_polar.shape == (4, 4)
        np.testing.assert_allclose(r.fim, r.fim.T, rtol=1e-12, atol=0)
        # Equilibrated, since the entries span many decades (1/m² vs 1/rad²).
        dd = 1 / np.sqrt(np.diag(r.fim))
        ident = (dd[:, None] * r.fim * dd[None, :]) @ (r.crb_polar / dd[:, None] / dd[None, :])
        np.testing.assert_allclose(ident, np.eye(4), rtol=0, atol=1e-8)
        # std_range_m / std_angle_rad are the square roots of the CRB's diagonal.
        np.testing.assert_allclose(r.std_range_m, np.sqrt(np.diag(r.crb_polar))[:2], rtol=1e-12)
        np.testing.assert_allclose(r.std_angle_rad, np.sqrt(np.diag(r.crb_polar))[2:], rtol=1e-12)


def test_crb_default_bound_and_snr(cli_json, table_i):
    a = nfloc.Analog.preset("unit", table_i)
    line = cli_json("crb", "--bound", "conditional")[0]
    assert nfloc.crb(table_i, a).to_dict() == line
    assert line["snr_db"] == table_i.snr_db == -10.0


def test_crb_with_config_and_analog_file(cli, cli_json, small, tmp_path):
    sc, path = small
    a = nfloc.Analog.preset("ttd-focus", sc, focus_user=1)
    f = tmp_path / "a.json"
    a.save(f)
    b = nfloc.Analog.from_file(f)
    np.testing.assert_array_equal(a.phases_rad, b.phases_rad)
    np.testing.assert_array_equal(a.delays_s, b.delays_s)
    assert b.delays_s.shape == (8, 4) and b.phases_rad.shape == (64,)
    for via in (["--analog", "ttd-focus", "--focus-user", "1"], ["--analog-file", f]):
        lines = cli_json("crb", "--config", path, *via, "--bound", "known-pilot,conditional")
        for line in lines:
            assert nfloc.crb(sc, b, line["bound"]).to_dict() == line
            assert nfloc.crb(sc, a, line["bound"]).to_dict() == line


def test_peb_map_equals_cli(cli_json, table_i):
    a = nfloc.Analog.preset("ps-focus", table_i)
    x = np.linspace(0.5, 19.5, 7)
    y = np.array([-9.5, -3.0, 0.0, 2.5, 9.5])
    for bound in ["known-pilot", "conditional"]:
        m = nfloc.peb_map(table_i, a, x, y, bound=bound)
        assert m.shape == (5, 7) and m.dtype == np.float64
        (line,) = cli_json(
            "map", "--analog", "ps-focus", "--bound", bound, "--x-m", *(repr(float(v)) for v in x), "--y-m", *(repr(float(v)) for v in y)
        )
        assert line["x_m"] == list(x) and line["y_m"] == list(y)
        cli_map = np.array([[math.inf if v is None else v for v in row] for row in line["peb_m"]])
        np.testing.assert_array_equal(m, cli_map)
        assert np.isfinite(m).all() and (m > 0).all()


def test_peb_map_cells_equal_single_user_bounds(cli_json, tmp_path):
    """Independent check of the map's K = 1 closed form: each cell against the general FIM of
    a one-user scenario through the CLI (different arithmetic, so to a relative 1e-9: the 2 x 2
    inverse in closed form vs the equilibrated eigendecomposition, condition numbers up to ~1e4
    here, so agreement to ~1e-12 is expected and 1e-9 leaves room for the conditioning)."""
    sc = nfloc.Scenario.table_i()
    a = nfloc.Analog.preset("unit", sc)
    x = np.array([2.0, 6.5])
    y = np.array([-4.0, 1.5])
    for bound in ["known-pilot", "conditional", "paper-style"]:
        m = nfloc.peb_map(sc, a, x, y, bound=bound, snr_db=5.0)
        for j, yy in enumerate(y):
            for i, xx in enumerate(x):
                d, th = math.hypot(xx, yy), math.atan2(yy, xx)
                cfg = tmp_path / f"one_{i}_{j}.toml"
                cfg.write_text(f"[[users]]\nrange_m = {d!r}\nangle_rad = {th!r}\n")
                (line,) = cli_json("crb", "--config", cfg, "--bound", bound, "--snr-db", "5")
                assert m[j, i] == pytest.approx(line["peb_m"], rel=1e-9, abs=0)


def test_peb_map_outside_is_inf(table_i):
    a = nfloc.Analog.preset("unit", table_i)
    m = nfloc.peb_map(table_i, a, [-1.0, 3.0], [0.0])
    assert m[0, 0] == math.inf and np.isfinite(m[0, 1])


def test_locate_equals_cli(cli_json, small):
    sc, path = small
    a = nfloc.Analog.preset("random", sc, seed=3)
    (line,) = cli_json(
        "locate", "--config", path, "--analog", "random", "--seed", "3", "--snr-db", "20", "--trials", "24"
    )
    r = nfloc.locate(sc, a, 20.0, 24, seed=3, threads=2)
    d = r.to_dict()
    d.pop("seconds_per_trial")
    line.pop("seconds_per_trial")
    assert d == line
    assert r.estimates.shape == (24, 2, 2) and r.errors_xy_m.shape == (24, 2, 2)
    assert r.rmse_m == line["rmse_m"] and r.efficiency == line["efficiency"]
    # The estimates are meaningful (not constants, near the users at 20 dB).
    err = np.linalg.norm(r.errors_xy_m, axis=2)
    assert np.median(err) < 0.1
    assert len({tuple(e.ravel()) for e in r.estimates}) == 24
    # errors = estimates - truth, Cartesian.
    np.testing.assert_allclose(r.estimates_xy_m - sc.users_xy[None], r.errors_xy_m, rtol=0, atol=1e-13)
    # RMSE_k from the per-trial errors.
    np.testing.assert_allclose(r.rmse_per_user_m, np.sqrt((err**2).mean(axis=0)), rtol=1e-13)


def test_locate_threads_do_not_change_numbers(small):
    sc, _ = small
    a = nfloc.Analog.preset("random", sc, seed=3)
    one = nfloc.locate(sc, a, 20.0, 40, seed=5, threads=1)
    two = nfloc.locate(sc, a, 20.0, 40, seed=5, threads=2)
    np.testing.assert_array_equal(one.estimates, two.estimates)
    assert one.rmse_m == two.rmse_m


def test_synthesize_then_estimate_equals_locate_trial_by_trial(small):
    sc, _ = small
    a = nfloc.Analog.preset("random", sc, seed=3)
    trials, seed, snr = 12, 7, 15.0
    r = nfloc.locate(sc, a, snr, trials, seed=seed)
    for t in range(trials):
        cov = nfloc.synthesize(sc, a, snr, seed, t)
        assert cov.shape == (4, 8, 8) and cov.dtype == np.complex128
        # Sample covariances are Hermitian positive semi-definite.
        np.testing.assert_allclose(cov, np.conj(np.transpose(cov, (0, 2, 1))), rtol=0, atol=1e-12 * abs(cov).max())
        e = nfloc.estimate(sc, a, cov)
        np.testing.assert_array_equal(e.matched_polar, r.estimates[t])
        np.testing.assert_array_equal(e.matched_xy_m, r.estimates_xy_m[t])
        # The raw order is a permutation of the matched one.
        assert sorted(map(tuple, e.polar)) == sorted(map(tuple, e.matched_polar))
        assert e.steps and e.steps[-1]["log_likelihood"] == e.log_likelihood
        assert e.steps[0]["estimates_polar"].shape == (1, 2)
    # Different trials draw different observations.
    assert not np.array_equal(nfloc.synthesize(sc, a, snr, seed, 0), nfloc.synthesize(sc, a, snr, seed, 1))


def test_design_equals_cli(cli_json, small, tmp_path):
    sc, path = small
    out = tmp_path / "d.json"
    (meta,) = cli_json(
        "design", "--config", path, "--objective", "peb-conditional", "--max-rounds", "3", "--out", out
    )
    d = nfloc.design(sc, "peb-conditional", max_rounds=3)
    rec = d.record
    for m in (rec, meta):
        m.pop("design_seconds")
    assert rec == meta
    f = json.loads(out.read_text())
    assert list(d.phases_rad) == f["phases_rad"]
    assert d.delays_s.tolist() == f["delays_s"]
    # The designed analog gives the bound its record states, through crb and the CLI.
    r = nfloc.crb(sc, d, "conditional")
    assert r.peb_m == meta["bounds_at_true_positions"]["peb_conditional_m"]


def test_design_at_positions_equals_cli(cli_json, small, tmp_path):
    sc, path = small
    at = [[0.8, 0.3], [1.2, -0.5]]
    (meta,) = cli_json(
        "design", "--config", path, "--objective", "trace-known", "--at", "0.8,0.3;1.2,-0.5",
        "--t-max", "0", "--max-rounds", "2", "--out", tmp_path / "e.json",
    )
    for where in (np.array(at), "0.8,0.3;1.2,-0.5"):
        d = nfloc.design(sc, "trace-known", at=where, t_max=0.0, max_rounds=2)
        rec = d.record
        rec.pop("design_seconds")
        assert rec == {k: v for k, v in meta.items() if k != "design_seconds"}
        assert rec["scheme"] == "at"
        assert (d.delays_s == 0).all()
