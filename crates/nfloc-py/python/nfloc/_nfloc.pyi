"""Type stubs of the extension module ``nfloc._nfloc`` (units in every name: _m metres,
_rad radians, _s seconds, _hz hertz, _db decibels)."""

from os import PathLike
from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike[str]]
_Floats = Union[npt.ArrayLike, Sequence[float]]

class Scenario:
    """A validated scenario: array, band, users, snapshots, SNR, TTD + PS partition and t_max
    (the keys of the CLI's TOML configuration; every default is the paper's Table I)."""

    @staticmethod
    def table_i() -> Scenario:
        """The paper's Table I: N = 256, 0.5 mm spacing, 300 GHz, 30 GHz, M = 12, N_d = 8,
        N_t = 16, t_max = 5 ns, L = 256, -10 dB, users at (8 m, 60°) and (8 m, 45°)."""
    @staticmethod
    def from_toml(path: _Path) -> Scenario:
        """A TOML configuration file; missing keys default to Table I. ValueError on an
        unknown key, a wrong type or a value out of range (the CLI's message)."""
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Scenario:
        """The same keys as the TOML file, e.g. {"array": {"elements": 128},
        "users": [{"range_m": 4.0, "angle_rad": 0.3}]}."""
    def to_dict(self) -> dict[str, Any]:
        """The whole configuration (defaults merged) with the TOML keys."""
    def to_toml(self) -> str:
        """The whole configuration as TOML (what ``nfloc crb --print-config`` prints)."""
    @property
    def users_polar(self) -> npt.NDArray[np.float64]:
        """K x 2: range (m), angle from broadside (rad); on a planar array K x 3: range (m),
        azimuth theta and elevation phi (rad)."""
    @property
    def users_xy(self) -> npt.NDArray[np.float64]:
        """K x 2: x, y (m). ValueError on a planar array (use users_xyz)."""
    @property
    def users_xyz(self) -> npt.NDArray[np.float64]:
        """K x 3: x, y, z (m); z = 0 on a linear array."""
    @property
    def frequencies_hz(self) -> npt.NDArray[np.float64]:
        """The M subcarrier frequencies, Hz."""
    @property
    def elements(self) -> int:
        """array.elements: N, or N_y (elements per row) on a planar array."""
    @property
    def rows(self) -> int:
        """array.rows, N_z: 1 for a linear array."""
    @property
    def is_planar(self) -> bool:
        """rows >= 2: users at (d, theta, phi), three parameters per user."""
    @property
    def rf_chains(self) -> int:
        """N_d."""
    @property
    def subcarriers(self) -> int:
        """M."""
    @property
    def snapshots(self) -> int:
        """L."""
    @property
    def snr_db(self) -> float:
        """SNR per antenna and subcarrier, dB."""

class Analog:
    """Phase shifts (N, rad) and delays (N_d x N_t, s): the CLI's analog file. Checked against
    a scenario when used, as ``--analog-file`` is."""

    @staticmethod
    def preset(name: str, scenario: Scenario, focus_user: int = 0, seed: Optional[int] = None) -> Analog:
        """``unit``, ``random`` (from seed, default 1), ``fully-digital``, ``ps-focus``,
        ``ttd-focus`` (focused on user focus_user, 0-based), as the CLI's ``--analog``."""
    @staticmethod
    def from_file(path: _Path) -> Analog:
        """An analog file (JSON) as written by ``nfloc design`` or ``save``."""
    def save(self, path: _Path) -> None:
        """Writes the analog file (JSON), atomically."""
    @property
    def phases_rad(self) -> npt.NDArray[np.float64]:
        """N phase shifts, rad."""
    @property
    def delays_s(self) -> npt.NDArray[np.float64]:
        """N_d x N_t delays, s."""
    @property
    def rf_chains(self) -> int: ...
    @property
    def ttds_per_chain(self) -> int: ...
    @property
    def elements_per_ttd(self) -> int: ...
    @property
    def record(self) -> dict[str, Any]:
        """A design's record (objective, values per round, positions used, both PEBs at the
        true positions, ...); empty for presets and files without metadata."""

class CrbResult:
    """One bound of one scenario at one SNR."""

    snr_db: float
    bound: str
    peb_m: float
    """sqrt(tr F_E^-1) over all users, m."""
    peb_per_user_m: npt.NDArray[np.float64]
    """K PEBs, m."""
    peb_user_mean_m: float
    """(1/K) sum_k PEB_k, m: the bound on the RMSE of locate."""
    fim: npt.NDArray[np.float64]
    """Polar FIM, 2K x 2K, order [d_0..d_{K-1}, theta_0..theta_{K-1}]; 3K x 3K,
    [d.., theta.., phi..], on a planar array."""
    crb_polar: npt.NDArray[np.float64]
    """Inverse of fim (m², m·rad, rad²)."""
    std_range_m: npt.NDArray[np.float64]
    std_angle_rad: npt.NDArray[np.float64]
    """The azimuth's on a planar array."""
    std_elevation_rad: Optional[npt.NDArray[np.float64]]
    """K values (rad) on a planar array; None on a linear one."""
    def to_dict(self) -> dict[str, Any]:
        """The CLI's ``nfloc crb --json`` object."""

class EstimateResult:
    """Algorithm 1 on one observation."""

    polar: npt.NDArray[np.float64]
    """K x 2 (range m, angle rad) in the order Algorithm 1 found the users; K x 3 (range,
    azimuth, elevation) on a planar array."""
    xy_m: Optional[npt.NDArray[np.float64]]
    """K x 2 (m); None on a planar array."""
    matched_polar: npt.NDArray[np.float64]
    """As polar, row k matched to the scenario's user k (what locate reports)."""
    matched_xy_m: Optional[npt.NDArray[np.float64]]
    xyz_m: npt.NDArray[np.float64]
    """K x 3 (m); z = 0 on a linear array."""
    matched_xyz_m: npt.NDArray[np.float64]
    steps: list[dict[str, Any]]
    """Each step: sweep, user, estimates_polar (users so far x 2, x 3 on a planar array),
    log_likelihood."""
    sweeps: int
    converged: bool
    log_likelihood: float
    seconds: float

class LocateResult:
    """A Monte Carlo run at one SNR."""

    snr_db: float
    trials: int
    rmse_m: float
    """(1/K) sum_k RMSE_k, m."""
    rmse_per_user_m: npt.NDArray[np.float64]
    peb_conditional_m: float
    """User-averaged Conditional PEB, m."""
    peb_known_pilot_m: float
    efficiency: float
    """rmse_m / peb_conditional_m."""
    efficiency_per_user: npt.NDArray[np.float64]
    bias_xy_m: Optional[npt.NDArray[np.float64]]
    """K x 2 (m); None on a planar array."""
    bias_xyz_m: npt.NDArray[np.float64]
    """K x 3 (m); z = 0 on a linear array."""
    outlier_fraction: float
    seconds_per_trial: float
    """Median wall time of one trial, s (not reproducible)."""
    estimates: npt.NDArray[np.float64]
    """trials x K x 2 (range m, angle rad), matched to the users; trials x K x 3 (range,
    azimuth, elevation) on a planar array."""
    estimates_xy_m: Optional[npt.NDArray[np.float64]]
    """trials x K x 2 (m); None on a planar array."""
    errors_xy_m: Optional[npt.NDArray[np.float64]]
    estimates_xyz_m: npt.NDArray[np.float64]
    """trials x K x 3 (m); z = 0 on a linear array."""
    errors_xyz_m: npt.NDArray[np.float64]
    def to_dict(self) -> dict[str, Any]:
        """The CLI's ``nfloc locate --json`` object."""

def crb(scenario: Scenario, analog: Analog, bound: str = "conditional", snr_db: Optional[float] = None) -> CrbResult:
    """The bound ``known-pilot``, ``conditional`` or ``paper-style`` at snr_db (dB; default
    the scenario's)."""

def peb_map(
    scenario: Scenario,
    analog: Analog,
    x_m: Union[float, _Floats],
    y_m: _Floats,
    bound: str = "known-pilot",
    snr_db: Optional[float] = None,
    z_m: Union[None, float, _Floats] = None,
    plane: Optional[str] = None,
) -> npt.NDArray[np.float64]:
    """Single-user PEB (m) on the grid, len(y_m) x len(x_m); inf where no bound exists.
    On a planar array, as ``nfloc map``: plane="xy" (default) maps x_m x y_m at the height z_m
    (a number, default 0); plane="yz" maps y_m x z_m at the distance x_m (a number),
    len(z_m) x len(y_m). plane and z_m are for planar arrays only."""

def synthesize(scenario: Scenario, analog: Analog, snr_db: float, seed: int, trial: int) -> npt.NDArray[np.complex128]:
    """Sample covariances M x N_d x N_d of locate's trial ``trial`` with ``seed``."""

def estimate(scenario: Scenario, analog: Analog, covariances: npt.ArrayLike) -> EstimateResult:
    """Algorithm 1 for the scenario's K users on M x N_d x N_d covariances (in 3-D on a
    planar array)."""

def locate(
    scenario: Scenario,
    analog: Analog,
    snr_db: float,
    trials: int,
    seed: int = 1,
    threads: Optional[int] = None,
) -> LocateResult:
    """Monte Carlo of synthesis + Algorithm 1; releases the GIL, Ctrl-C interrupts it."""

def design(
    scenario: Scenario,
    objective: str = "peb-conditional",
    at: Union[None, str, npt.ArrayLike] = None,
    t_max: Optional[float] = None,
    prior_sigma: Optional[float] = None,
    seed: int = 1,
    ttd_update: str = "delay-and-phase",
    max_rounds: int = 30,
    perturb_sigma: Optional[float] = None,
    prior_samples: int = 16,
    round_only: bool = False,
) -> Analog:
    """The analog design of ``nfloc design``; the record is in ``.record``.

    ``prior_sigma`` (m) is the prior of a ``robust-…`` objective, ``perturb_sigma`` (m) one
    seeded perturbation of the positions; ``round_only`` rounds to the quantisation grid."""

def figure(
    name: str,
    quick: bool = True,
    out: _Path = "figures",
    trials: Optional[int] = None,
    scenario: Optional[Scenario] = None,
    seed: int = 1,
    threads: Optional[int] = None,
    resume: bool = False,
) -> dict[str, npt.NDArray[Any]]:
    """Figure ``name`` of the paper (``crb-vs-snr``, ``rmse-vs-snr``, ``heatmap``, ``track``,
    ``convergence``, ``rmse-vs-nt``, ``rmse-vs-m``, ...) as ``nfloc figure NAME --out out``:
    writes NAME.csv, NAME.npz, NAME.json, NAME.png, NAME.svg and NAME.parts.jsonl into ``out``
    and returns the tidy table, one 1-D array per CSV column in the CSV's order (int64 where
    every cell is an integer, float64 where every cell is a number or empty = NaN, <U text
    otherwise; ``pandas.DataFrame(result)`` works). Columns carry their units: ``x`` is the
    figure's x axis (SNR in dB, N_t, M, ...), ``*_m`` metres. ``trials`` per point (default 500,
    20 with ``quick``); ``scenario`` is the ``--config`` (default Table I); results do not depend
    on ``threads``. Releases the GIL; Ctrl-C raises KeyboardInterrupt once the running units
    finish (kept in NAME.parts.jsonl: ``resume=True`` continues from them). ValueError for a bad
    name or value (the CLI's message), RuntimeError for a failure."""
