"""Bad input raises ValueError with the CLI's message (exit status 2 there); a failure while
computing raises RuntimeError (exit status 1); nothing panics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nfloc


@pytest.fixture(scope="module")
def sc():
    return nfloc.Scenario.table_i()


@pytest.fixture(scope="module")
def unit(sc):
    return nfloc.Analog.preset("unit", sc)


def same(cli_error, exc_type, status, fn, *cli_args):
    """``fn()`` raises ``exc_type`` whose message is the CLI's for ``cli_args``."""
    code, msg = cli_error(*cli_args)
    assert code == status, msg
    with pytest.raises(exc_type) as e:
        fn()
    assert str(e.value) == msg
    return msg


def test_bad_toml_file(cli_error, tmp_path):
    cases = {
        "unknown key": "[array]\nelemnts = 3\n",
        "wrong type": "[array]\nelements = \"many\"\n",
        "out of range": "[array]\nelements = 0\n",
        "not toml": "[array\n",
        "bad user": "[[users]]\nrange_m = -1.0\nangle_rad = 0.0\n",
        "duplicate key": "[band]\nsubcarriers = 3\nsubcarriers = 4\n",
    }
    for name, text in cases.items():
        p = tmp_path / f"{name.replace(' ', '_')}.toml"
        p.write_text(text)
        same(cli_error, ValueError, 2, lambda: nfloc.Scenario.from_toml(p), "crb", "--config", p)
    missing = tmp_path / "missing.toml"
    same(cli_error, ValueError, 2, lambda: nfloc.Scenario.from_toml(missing), "crb", "--config", missing)


def test_bad_dict():
    for d, key in [
        ({"array": {"elemnts": 3}}, "elemnts"),
        ({"array": {"elements": "many"}}, "elements"),
        ({"array": {"elements": 0}}, "array.elements"),
        ({"signal": {"snr_db": None}}, "signal.snr_db"),
        ({"signal": {"snr_db": math.nan}}, "snr"),
        ({"users": [{"range_m": 1.0}]}, "angle_rad"),
        ({"band": {"subcarriers": 2**70}}, "band.subcarriers"),
    ]:
        with pytest.raises(ValueError) as e:
            nfloc.Scenario.from_dict(d)
        assert key in str(e.value), (d, str(e.value))
    with pytest.raises(ValueError, match="expected a dict"):
        nfloc.Scenario.from_dict([1, 2])


def test_planar_bad_input_is_the_cli_message(cli_error, tmp_path):
    p = tmp_path / "planar.toml"
    p.write_text("[array]\nelements = 32\nrows = 4\n[hybrid]\nrf_chains = 8\nttds_per_chain = 4\n")
    sc = nfloc.Scenario.from_toml(p)
    a = nfloc.Analog.preset("unit", sc)
    # A pilot bound has no 3-D form yet: a usage error naming --bound.
    same(cli_error, ValueError, 2, lambda: nfloc.crb(sc, a, "pilot-gain"), "crb", "--config", p, "--bound", "pilot-gain")
    # --at needs X,Y,Z triples on a planar array.
    same(
        cli_error, ValueError, 2, lambda: nfloc.design(sc, "trace-known", at="1,0;2,0.5"),
        "design", "--config", p, "--objective", "trace-known", "--at", "1,0;2,0.5", "--out", tmp_path / "x.json",
    )
    # A planar map's plane and grids, and the planar options on a linear array.
    same(
        cli_error, ValueError, 2, lambda: nfloc.peb_map(sc, a, [1.0, 2.0], [0.0], z_m=[0.0, 0.1]),
        "map", "--config", p, "--x-m", "1", "2", "--y-m", "0", "--z-m", "0", "0.1",
    )
    same(
        cli_error, ValueError, 2, lambda: nfloc.peb_map(sc, a, 1.0, [0.0], plane="yz"),
        "map", "--config", p, "--plane", "yz", "--x-m", "1", "--y-m", "0",
    )
    same(
        cli_error, ValueError, 2, lambda: nfloc.peb_map(sc, a, [1.0], [0.0], plane="xz"),
        "map", "--config", p, "--plane", "xz", "--x-m", "1", "--y-m", "0",
    )
    lin = nfloc.Scenario.table_i()
    same(
        cli_error, ValueError, 2, lambda: nfloc.peb_map(lin, nfloc.Analog.preset("unit", lin), [1.0], [0.0], z_m=0.0),
        "map", "--x-m", "1", "--y-m", "0", "--z-m", "0",
    )
    with pytest.raises(ValueError, match="K x 3"):
        nfloc.design(sc, "trace-known", at=np.array([[1.0, 0.0], [2.0, 0.5]]))
    with pytest.raises(ValueError, match="three finite numbers"):
        nfloc.design(sc, "trace-known", at=np.array([[1.0, 0.0, np.nan], [2.0, 0.5, 0.0]]))
    # The config keys of docs/model.md §10, as the CLI names them.
    for bad, key in [
        ({"array": {"rows": 0}}, "array.rows"),
        ({"array": {"rows": 4, "row_spacing_m": 0.0}}, "array.row_spacing_m"),
        ({"users": [{"range_m": 4.0, "angle_rad": 0.0, "elevation_rad": 0.1}]}, "elevation_rad"),
        ({"array": {"rows": 4}, "users": [{"range_m": 4.0, "angle_rad": 0.0, "elevation_rad": 1.6}]}, "elevation_rad"),
    ]:
        with pytest.raises(ValueError) as e:
            nfloc.Scenario.from_dict(bad)
        assert key in str(e.value), (bad, str(e.value))


def test_size_limit_before_anything_is_built(cli_error, tmp_path, monkeypatch):
    p = tmp_path / "huge.toml"
    p.write_text("[band]\nsubcarriers = 100000000\n")
    same(cli_error, ValueError, 2, lambda: nfloc.Scenario.from_toml(p), "crb", "--config", p)
    with pytest.raises(ValueError, match="NFLOC_MAX_MEMORY_GIB"):
        nfloc.Scenario.from_dict({"band": {"subcarriers": 100_000_000}})
    monkeypatch.setenv("NFLOC_MAX_MEMORY_GIB", "zero")
    with pytest.raises(ValueError, match="NFLOC_MAX_MEMORY_GIB"):
        nfloc.Scenario.table_i()


def test_robust_design_counts_its_prior_samples(cli_error, sc, tmp_path):
    # 2**64 - 1 samples per user: refused by the size limit, as the CLI refuses it, before any
    # sample is built (it used to abort on a capacity overflow).
    same(
        cli_error,
        ValueError,
        2,
        lambda: nfloc.design(sc, "robust-peb-known", prior_sigma=0.1, prior_samples=2**64 - 1),
        "design", "--objective", "robust-peb-known", "--prior-sigma", "0.1",
        "--prior-samples", str(2**64 - 1), "--out", tmp_path / "d.json",
    )


def test_bad_bound_and_snr(cli_error, sc, unit):
    # The CLI refuses an unknown name while parsing its arguments (clap lists the values); the
    # library says the same list in its own words.
    with pytest.raises(ValueError, match="expected known-pilot, pilot-gain, pilot-clock, conditional or paper-style"):
        nfloc.crb(sc, unit, "bogus")
    same(
        cli_error, ValueError, 2, lambda: nfloc.crb(sc, unit, "known-pilot", snr_db=math.nan),
        "crb", "--bound", "known-pilot", "--snr-db", "NaN",
    )
    with pytest.raises(ValueError, match="not one bound"):
        nfloc.crb(sc, unit, "known-pilot,conditional")
    with pytest.raises(TypeError):
        nfloc.crb(sc, "unit")


def test_bad_analog(cli_error, sc, tmp_path):
    same(
        cli_error, ValueError, 2, lambda: nfloc.Analog.preset("ps-focus", sc, focus_user=5),
        "crb", "--analog", "ps-focus", "--focus-user", "5",
    )
    with pytest.raises(ValueError, match="unknown preset"):
        nfloc.Analog.preset("bogus", sc)
    missing = tmp_path / "none.json"
    same(cli_error, ValueError, 2, lambda: nfloc.Analog.from_file(missing), "crb", "--analog-file", missing)
    bad = tmp_path / "bad.json"
    bad.write_text("{\"rf_chains\": 8}")
    same(cli_error, ValueError, 2, lambda: nfloc.Analog.from_file(bad), "crb", "--analog-file", bad)
    # A file of another partition: refused when used, with every mismatch, as the CLI does.
    small = nfloc.Scenario.from_dict({"array": {"elements": 128}})
    (tmp_path / "small.toml").write_text(small.to_toml())
    other = tmp_path / "other.json"
    nfloc.Analog.preset("unit", small).save(other)
    a = nfloc.Analog.from_file(other)
    same(cli_error, ValueError, 2, lambda: nfloc.crb(sc, a), "crb", "--analog-file", other, "--bound", "conditional")
    # A delay beyond t_max.
    import json

    f = json.loads(other.read_text())
    f["delays_s"][1][2] = 1e-3
    late = tmp_path / "late.json"
    late.write_text(json.dumps(f))
    b = nfloc.Analog.from_file(late)
    same(
        cli_error, ValueError, 2, lambda: nfloc.crb(small, b),
        "crb", "--config", tmp_path / "small.toml", "--analog-file", late, "--bound", "conditional",
    )


def test_bad_locate_arguments(cli_error, sc, unit, tmp_path):
    same(cli_error, ValueError, 2, lambda: nfloc.locate(sc, unit, 10.0, 0), "locate", "--trials", "0")
    same(
        cli_error, ValueError, 2, lambda: nfloc.locate(sc, unit, 10.0, 5, threads=0),
        "locate", "--trials", "5", "--threads", "0",
    )
    same(
        cli_error, ValueError, 2, lambda: nfloc.locate(sc, unit, math.inf, 5),
        "locate", "--trials", "5", "--snr-db", "inf",
    )
    # K >= N_d: two users, two chains.
    p = tmp_path / "k.toml"
    p.write_text("[array]\nelements = 64\n[hybrid]\nrf_chains = 2\nttds_per_chain = 4\n")
    k = nfloc.Scenario.from_toml(p)
    same(
        cli_error, ValueError, 2, lambda: nfloc.locate(k, nfloc.Analog.preset("unit", k), 10.0, 5),
        "locate", "--config", p, "--trials", "5",
    )
    with pytest.raises(OverflowError):
        nfloc.locate(sc, unit, 10.0, -1)


def test_bad_design_arguments(cli_error, sc, tmp_path):
    out = tmp_path / "x.json"
    with pytest.raises(ValueError, match="expected paper, trace-known"):
        nfloc.design(sc, "bogus")
    same(
        cli_error, ValueError, 2, lambda: nfloc.design(sc, max_rounds=0),
        "design", "--max-rounds", "0", "--out", out,
    )
    same(
        cli_error, ValueError, 2, lambda: nfloc.design(sc, t_max=-1.0),
        "design", "--t-max", "-1", "--out", out,
    )
    same(
        cli_error, ValueError, 2, lambda: nfloc.design(sc, at="1,2"),
        "design", "--at", "1,2", "--out", out,
    )
    with pytest.raises(ValueError, match="expected delay-and-phase, delay-only or gradient"):
        nfloc.design(sc, ttd_update="sideways")
    same(
        cli_error, ValueError, 2, lambda: nfloc.design(sc, at=[[-1.0, 0.0], [2.0, 1.0]]),
        "design", "--at", "-1,0;2,1", "--out", out,
    )
    for at in ([[1.0, 2.0, 3.0]], [[math.nan, 1.0], [1.0, 1.0]], "x"):
        with pytest.raises(ValueError, match="--at"):
            nfloc.design(sc, at=at)
    assert not out.exists()


def test_bad_map_and_estimate_inputs(cli_error, sc, unit):
    same(
        cli_error, ValueError, 2, lambda: nfloc.peb_map(sc, unit, [1.0, math.nan], [0.0]),
        "map", "--x-m", "1", "NaN", "--y-m", "0",
    )
    for x in ([], [[1.0, 2.0]], ["a"]):
        with pytest.raises(ValueError, match="--x-m"):
            nfloc.peb_map(sc, unit, x, [0.0])
    cov = nfloc.synthesize(sc, unit, 10.0, 1, 0)
    for bad in (cov[:5], cov[:, :7, :7], cov[:, :, :7], cov[0], np.zeros((2, 2, 2, 2))):
        with pytest.raises(ValueError, match="covariances"):
            nfloc.estimate(sc, unit, bad)
    nan = cov.copy()
    nan[3, 1, 2] = complex(math.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        nfloc.estimate(sc, unit, nan)
    with pytest.raises(ValueError, match="covariances"):
        nfloc.estimate(sc, unit, "not an array")


def test_runtime_failure_is_runtime_error(cli_error, tmp_path):
    """Two users at one position: their combined steering vectors are linearly dependent, so the
    Conditional bound (and Algorithm 1's projection) cannot be formed (exit status 1). The
    KnownPilot bound exists (the pilots tell the users apart)."""
    p = tmp_path / "same.toml"
    p.write_text("[[users]]\nrange_m = 8.0\nangle_rad = 0.5\n[[users]]\nrange_m = 8.0\nangle_rad = 0.5\n")
    sc = nfloc.Scenario.from_toml(p)
    a = nfloc.Analog.preset("unit", sc)
    same(
        cli_error, RuntimeError, 1, lambda: nfloc.crb(sc, a, "conditional"),
        "crb", "--config", p, "--bound", "conditional",
    )
    assert math.isfinite(nfloc.crb(sc, a, "known-pilot").peb_m)
    same(cli_error, RuntimeError, 1, lambda: nfloc.locate(sc, a, 10.0, 2), "locate", "--config", p, "--trials", "2")


def test_save_to_an_unwritable_place_is_runtime_error(sc, unit, tmp_path):
    with pytest.raises(RuntimeError, match="cannot write"):
        unit.save(tmp_path / "no" / "such" / "dir" / "a.json")
