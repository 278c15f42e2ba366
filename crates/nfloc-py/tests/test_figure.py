"""``nfloc.figure`` equals ``nfloc figure NAME --quick --out D`` bit for bit; ``NAME.npz`` (written
by both) holds the CSV's columns; bad input raises the CLI's errors; Ctrl-C keeps the finished
units."""

from __future__ import annotations

import csv
import math
import re
import zipfile

import numpy as np
import pytest

import nfloc

# The cheapest figure: bounds only (no trials), 5 SNRs x 6 schemes in quick mode.
NAME = "crb-vs-snr"
INT = re.compile(r"^[+-]?[0-9]+$")


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def expected_columns(path):
    """The CSV's columns typed by their cells, independently of the Rust code: int64 if every
    cell is an integer, float64 if every cell is a number or empty (NaN), text otherwise."""
    header, rows = read_csv(path)
    out = {}
    for j, name in enumerate(header):
        cells = [r[j] for r in rows]
        if all(INT.match(c) for c in cells):
            out[name] = np.array([int(c) for c in cells], dtype=np.int64)
            continue
        try:
            out[name] = np.array([float(c) if c else math.nan for c in cells], dtype=np.float64)
        except ValueError:
            out[name] = np.array(cells, dtype=f"<U{max([len(c) for c in cells] + [1])}")
    return out


def assert_same_columns(got, want):
    assert list(got) == list(want), "column names and order"
    for k in want:
        g, w = got[k], want[k]
        assert g.dtype == w.dtype, (k, g.dtype, w.dtype)
        assert g.shape == w.shape, k
        if g.dtype.kind == "f":
            # Bit for bit, NaN (an empty cell) included.
            assert np.array_equal(g.view(np.uint64), w.view(np.uint64)), k
        else:
            assert np.array_equal(g, w), k


@pytest.fixture(scope="module")
def runs(cli, tmp_path_factory):
    """The CLI's and the Python call's output folders for the same quick figure."""
    d_cli = tmp_path_factory.mktemp("cli")
    d_py = tmp_path_factory.mktemp("py")
    cli("figure", NAME, "--quick", "--out", d_cli, "--json")
    table = nfloc.figure(NAME, quick=True, out=d_py)
    return d_cli, d_py, table


def test_figure_equals_the_cli_bit_for_bit(runs):
    d_cli, d_py, table = runs
    for ext in ("csv", "npz"):
        assert (d_py / f"{NAME}.{ext}").read_bytes() == (d_cli / f"{NAME}.{ext}").read_bytes(), ext
    for ext in ("json", "png", "svg", "parts.jsonl"):
        assert (d_py / f"{NAME}.{ext}").is_file(), ext
    assert isinstance(table, dict)
    assert_same_columns(table, expected_columns(d_cli / f"{NAME}.csv"))


def test_the_table_and_the_npz_are_the_csv(runs):
    d_cli, _, table = runs
    want = expected_columns(d_cli / f"{NAME}.csv")
    header, rows = read_csv(d_cli / f"{NAME}.csv")
    assert header == [
        "x", "scheme", "trials", "rmse_m", "rmse_ci95_lo_m", "rmse_ci95_hi_m",
        "peb_known_pilot_m", "peb_conditional_m", "peb_paper_style_m",
        "peb_pilot_gain_m", "peb_pilot_clock_m",
    ]
    assert len(rows) == 5 * 6
    with np.load(d_cli / f"{NAME}.npz") as z:
        assert z.files == header, "members in the CSV's order"
        npz = {k: z[k] for k in z.files}
    assert_same_columns(npz, want)
    assert_same_columns(table, npz)
    # Deterministic bytes: stored members with the fixed DOS timestamp and no extra fields.
    with zipfile.ZipFile(d_cli / f"{NAME}.npz") as z:
        for info in z.infolist():
            assert info.date_time == (1980, 1, 1, 0, 0, 0), info
            assert info.compress_type == zipfile.ZIP_STORED and info.extra == b"", info
    # The types the rule gives this table: SNRs and trial counts are integers, the scheme is
    # text, the bounds are numbers (the RMSE columns are empty: no trials).
    assert table["x"].dtype == np.int64 and table["trials"].dtype == np.int64
    assert table["scheme"].dtype.kind == "U"
    assert table["peb_conditional_m"].dtype == np.float64
    assert np.isnan(table["rmse_m"]).all()
    assert np.isfinite(table["peb_known_pilot_m"]).all()
    # Floats are the CSV's text, parsed: bit for bit.
    j = header.index("peb_conditional_m")
    for r, v in zip(rows, table["peb_conditional_m"]):
        assert float(r[j]) == v


def test_bad_names_and_values(cli_error, tmp_path):
    with pytest.raises(ValueError, match="unknown figure \"bogus\"; expected crb-vs-snr, rmse-vs-snr"):
        nfloc.figure("bogus", out=tmp_path / "a")
    code, msg = cli_error("figure", NAME, "--quick", "--trials", "0", "--out", tmp_path / "b")
    assert code == 2
    with pytest.raises(ValueError) as e:
        nfloc.figure(NAME, trials=0, out=tmp_path / "b")
    assert str(e.value) == msg
    code, msg = cli_error("figure", NAME, "--quick", "--threads", "0", "--out", tmp_path / "c")
    assert code == 2
    with pytest.raises(ValueError) as e:
        nfloc.figure(NAME, threads=0, out=tmp_path / "c")
    assert str(e.value) == msg
    with pytest.raises(OverflowError):
        nfloc.figure(NAME, trials=-1, out=tmp_path / "d")
    # A runtime failure: the output folder is a file (exit status 1 for the CLI).
    f = tmp_path / "file"
    f.write_text("")
    code, msg = cli_error("figure", NAME, "--quick", "--out", f)
    assert code == 1
    with pytest.raises(RuntimeError) as e:
        nfloc.figure(NAME, out=f)
    assert str(e.value) == msg
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


SMALL = {
    "array": {"elements": 64},
    "band": {"subcarriers": 4},
    "hybrid": {"rf_chains": 8, "ttds_per_chain": 4},
    "signal": {"snapshots": 32, "snr_db": 20.0},
    "users": [{"range_m": 0.9, "angle_rad": 0.25}, {"range_m": 1.4, "angle_rad": -0.35}],
}


def test_ctrl_c_interrupts_a_figure_and_keeps_the_finished_units(tmp_path, sigint_during):
    """SIGINT during a long figure raises KeyboardInterrupt once the running unit finishes; the
    parts file keeps the header and every finished unit, and no table is written."""
    code, out, err, latency = sigint_during(
        f"sc = nfloc.Scenario.from_dict({SMALL!r})",
        f"nfloc.figure('rmse-vs-snr', quick=False, trials=1000, scenario=sc, threads=1, out={str(tmp_path)!r})",
        3.0,
        120,
    )
    assert code == 0, (out, err)
    assert out.startswith("interrupted"), (out, err)
    # One unit (10 trials of a 64-element array, or one design) per worker: seconds at most.
    assert latency < 60, f"{latency:.1f} s from SIGINT to KeyboardInterrupt"
    lines = (tmp_path / "rmse-vs-snr.parts.jsonl").read_text().splitlines()
    assert len(lines) >= 1 and '"spec"' in lines[0], "the header"
    assert all(line.startswith('{"unit":') for line in lines[1:]), "complete unit lines"
    assert not (tmp_path / "rmse-vs-snr.csv").exists()
    assert not (tmp_path / "rmse-vs-snr.npz").exists()
