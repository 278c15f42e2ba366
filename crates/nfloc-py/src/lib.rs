//! # nfloc-py
//!
//! The Python extension module `nfloc._nfloc` (PyO3 + numpy): the nfloc facade called on numpy
//! arrays. Every function calls the facade (`nfloc::crb`, `nfloc::locate`, `nfloc::design`,
//! `nfloc::analog`, `nfloc::Config`) in the order the CLI calls it, so results equal the CLI's
//! `--json` output bit for bit (docs/model.md §7 for the bounds, §6 for Algorithm 1, §8 for the
//! designs, §9 for the Monte Carlo).
//!
//! Errors: an [`NflocError`] that is a usage error ([`NflocError::is_usage`]) becomes a
//! `ValueError` with the CLI's message, any other a `RuntimeError`. Arguments of the wrong
//! Python type raise `TypeError` (PyO3's conversion). The long calls (`peb_map`, `locate`,
//! `estimate`, `design`) release the GIL; `locate` runs its trials in chunks and checks for
//! signals between chunks, so Ctrl-C raises `KeyboardInterrupt` within one chunk.
//!
//! faer matrices meet numpy through copies of slices (docs/decisions.md, "Python bindings"): the
//! arrays are small (`2K × 2K` FIMs, `M × N_d × N_d` covariances) next to the work on them.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use faer::{Mat, c64};
use nfloc::analog::{AnalogFile, AnalogPreset, planar_preset_on_grid, preset_on_grid};
use nfloc::ap_mle::ApInfo;
use nfloc::ap_mle::montecarlo::{McParams, match_users};
use nfloc::crb::{BoundSeries, CrbRow, planar_crb_rows};
use nfloc::design::{DesignPositions, DesignRequest, check_max_rounds, parse_objective, parse_ttd_update};
use nfloc::fim_crb::PlanarPositionErrorBound;
use nfloc::hybrid_array::{AnalogConfig, Combiner};
use nfloc::limits::{Limits, Workload};
use nfloc::locate::LocateRow;
use nfloc::nf_channel::{Cartesian, Cartesian3, Polar, Snr, Spherical};
use nfloc::{Config, NflocError, PlanarSetup, Setup};
use nfloc_experiments::npz::{Column, read_columns, text_width};
use nfloc_experiments::{ExperimentError, Figure, FigureOptions, run_figure_until};
use numpy::ndarray::{Array2, Array3};
use numpy::{Complex64, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;

/// The Python exception of a facade error: `ValueError` for the user's input, `RuntimeError`
/// for a failure while computing.
fn py_err(e: NflocError) -> PyErr {
    // The CLI prints `error: {e}`; a TOML parser message ends with a newline, which a Python
    // message does not need.
    let msg = e.to_string().trim_end().to_string();
    if e.is_usage() { PyValueError::new_err(msg) } else { PyRuntimeError::new_err(msg) }
}

/// `ValueError` from a facade result.
trait OrPy<T> {
    fn py(self) -> PyResult<T>;
}

impl<T, E: Into<NflocError>> OrPy<T> for Result<T, E> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| py_err(e.into()))
    }
}

/// A usage error naming `name` (as the CLI names its options).
fn usage(name: &'static str, message: impl Into<String>) -> PyErr {
    py_err(NflocError::InvalidArgument { name, message: message.into() })
}

/// The limits from the environment, checked for `workload` (as the CLI checks them).
fn check_limits(config: &Config, workload: Workload) -> PyResult<()> {
    config.check_limits(&workload, &Limits::from_env().py()?).py().map(|_| ())
}

// ---------------------------------------------------------------------------------------------
// JSON / TOML <-> Python

/// A JSON value as a Python object (`null` → `None`, numbers as `int` or `float`).
fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let items = a.iter().map(|x| json_to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python value of a scenario dictionary as TOML (`key` names it in messages).
fn py_to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let bad = |what: &str| {
        py_err(NflocError::ParseConfig {
            path: "<dict>".into(),
            message: format!("{key}: {what} is not a TOML value (use a number, string, bool, list or dict)"),
        })
    };
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<i64>().map(toml::Value::Integer).map_err(|_| bad("an integer beyond 64 bits"));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let Ok(k) = k.extract::<String>() else { return Err(bad("a key that is not a string")) };
            let sub = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
            t.insert(k, py_to_toml(&v, &sub)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj
            .try_iter()?
            .enumerate()
            .map(|(i, v)| py_to_toml(&v?, &format!("{key}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars: integers have __index__, floats __float__.
    if obj.hasattr("__index__")? {
        return obj.extract::<i64>().map(toml::Value::Integer).map_err(|_| bad("an integer beyond 64 bits"));
    }
    if obj.hasattr("dtype")? && obj.hasattr("__float__")? {
        return Ok(toml::Value::Float(obj.extract::<f64>()?));
    }
    if obj.is_none() { Err(bad("None")) } else { Err(bad(&format!("a {}", obj.get_type().name()?))) }
}

/// `np.asarray(obj, dtype)`.
fn as_array<'py>(obj: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = obj.py().import("numpy")?;
    np.call_method1("asarray", (obj, dtype))
}

/// A 1-D float64 copy of an array-like; `name` is the CLI option it stands for.
fn vec_f64(obj: &Bound<'_, PyAny>, name: &'static str) -> PyResult<Vec<f64>> {
    let a = as_array(obj, "float64").map_err(|e| usage(name, format!("not an array of numbers ({e})")))?;
    let a = a.cast::<PyArray1<f64>>().map_err(|_| usage(name, "must be a 1-D array of numbers"))?;
    Ok(a.readonly().as_array().to_vec())
}

/// A `K × 2` float64 array of `[[a, b], …]`.
fn pairs_to_array<'py>(py: Python<'py>, v: impl Iterator<Item = [f64; 2]>) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.flatten().collect();
    let rows = flat.len() / 2;
    Array2::from_shape_vec((rows, 2), flat).expect("rows of 2").into_pyarray(py)
}

fn polar_rows(p: &[Polar]) -> impl Iterator<Item = [f64; 2]> + '_ {
    p.iter().map(|u| [u.range_m, u.angle_rad])
}

fn xy_rows(p: &[Polar]) -> impl Iterator<Item = [f64; 2]> + '_ {
    p.iter().map(|u| {
        let c = u.to_cartesian();
        [c.x_m, c.y_m]
    })
}

fn mat_to_py<'py>(py: Python<'py>, m: &Mat<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

// ---------------------------------------------------------------------------------------------
// Scenario

/// What a scenario builds: a linear array with users in its plane (docs/model.md §1–§5), or a
/// planar array with users at `(d, θ, φ)` (`array.rows ≥ 2`, docs/model.md §10).
enum Shape {
    Linear(Setup),
    Planar(Box<PlanarSetup>),
}

/// A validated scenario: the configuration (TOML keys, Table I defaults) and what it builds
/// (array, band, users, snapshots, SNR, the TTD + PS partition and `t_max`; docs/model.md §1–§5,
/// and §10 for a planar array, `array.rows ≥ 2`).
#[pyclass(module = "nfloc._nfloc", frozen)]
struct Scenario {
    config: Config,
    shape: Shape,
}

impl Scenario {
    /// Checks the size limits of the smallest command (one bound, as `nfloc crb` does before it
    /// builds anything), then validates and builds the scenario: planar when `array.rows ≥ 2`, as
    /// the CLI decides.
    fn new(config: Config) -> PyResult<Self> {
        check_limits(&config, Workload::Bounds { rows: 1 })?;
        let shape = if config.is_planar() {
            Shape::Planar(Box::new(config.planar_setup().py()?))
        } else {
            Shape::Linear(config.setup().py()?)
        };
        Ok(Self { config, shape })
    }

    /// The linear setup, or the usage error naming `array.rows` for a function that `what`
    /// names (one that is linear only so far).
    fn linear(&self, what: &'static str) -> PyResult<&Setup> {
        match &self.shape {
            Shape::Linear(s) => Ok(s),
            Shape::Planar(_) => {
                Err(py_err(NflocError::PlanarUnsupported { rows: self.config.array.rows, what }))
            }
        }
    }

    /// The users' Cartesian positions `(x, y, z)` (m): `z = 0` on a linear array, whose users lie
    /// in its plane (docs/model.md §1, §10).
    fn users_xyz_rows(&self) -> Vec<[f64; 3]> {
        match &self.shape {
            Shape::Linear(s) => s.scenario.users().iter().map(|u| xy_to_xyz(u.to_cartesian())).collect(),
            Shape::Planar(s) => s.scenario.users().iter().map(|u| xyz(u.to_cartesian())).collect(),
        }
    }
}

/// `(x, y, z)` of a 3-D position, metres.
fn xyz(c: Cartesian3) -> [f64; 3] {
    [c.x_m, c.y_m, c.z_m]
}

/// `(x, y, 0)` of a position in the plane of a linear array, metres.
fn xy_to_xyz(c: Cartesian) -> [f64; 3] {
    [c.x_m, c.y_m, 0.0]
}

/// `(d, θ, φ)` of a 3-D position: metres, radians, radians.
fn spherical_row(s: &Spherical) -> [f64; 3] {
    [s.range_m, s.azimuth_rad, s.elevation_rad]
}

/// Rows of three as an `n × 3` float64 array.
fn triples_to_array<'py>(py: Python<'py>, rows: impl Iterator<Item = [f64; 3]>) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.flatten().collect();
    let n = flat.len() / 3;
    Array2::from_shape_vec((n, 3), flat).expect("rows of 3").into_pyarray(py)
}

#[pymethods]
impl Scenario {
    /// The paper's Table I (every default of the configuration).
    #[staticmethod]
    fn table_i() -> PyResult<Self> {
        Self::new(Config::default())
    }

    /// A scenario from a TOML file; every missing key defaults to Table I.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        Self::new(Config::from_file(&path).py()?)
    }

    /// A scenario from a dict with the keys of the TOML file (`{"array": {"elements": 128}}`);
    /// every missing key defaults to Table I. Messages name the key as the CLI does.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let d = d.cast::<PyDict>().map_err(|_| {
            py_err(NflocError::ParseConfig { path: "<dict>".into(), message: "expected a dict".into() })
        })?;
        let table = py_to_toml(d.as_any(), "")?;
        let text = toml::to_string(&table)
            .map_err(|e| py_err(NflocError::ParseConfig { path: "<dict>".into(), message: e.to_string() }))?;
        Self::new(Config::from_toml(&text, "<dict>").py()?)
    }

    /// The whole configuration (defaults merged) as a dict of the TOML keys.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.config).map_err(|e| py_err(NflocError::Output(e.to_string())))?;
        json_to_py(py, &v)
    }

    /// The whole configuration as TOML text (what `nfloc crb --print-config` prints).
    fn to_toml(&self) -> PyResult<String> {
        self.config.to_toml().py()
    }

    /// Users' polar positions: `K × 2`, range (m) and angle from broadside (rad), on a linear
    /// array; `K × 3`, range (m), azimuth θ and elevation φ (rad), on a planar one
    /// (docs/model.md §10).
    #[getter]
    fn users_polar<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        match &self.shape {
            Shape::Linear(s) => pairs_to_array(py, polar_rows(s.scenario.users())),
            Shape::Planar(s) => triples_to_array(py, s.scenario.users().iter().map(spherical_row)),
        }
    }

    /// Users' Cartesian positions in the plane of a linear array, `K × 2`: x, y (m). A planar
    /// array's users are 3-D: `users_xyz`.
    #[getter]
    fn users_xy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = self.linear("Scenario.users_xy (3-D positions: Scenario.users_xyz)")?;
        Ok(pairs_to_array(py, xy_rows(s.scenario.users())))
    }

    /// Users' Cartesian positions, `K × 3`: x, y, z (m); `z = 0` on a linear array.
    #[getter]
    fn users_xyz<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        triples_to_array(py, self.users_xyz_rows().into_iter())
    }

    /// Subcarrier frequencies `f_m`, Hz.
    #[getter]
    fn frequencies_hz<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let f = match &self.shape {
            Shape::Linear(s) => s.scenario.frequencies_hz(),
            Shape::Planar(s) => s.scenario.band().frequencies_hz(),
        };
        PyArray1::from_vec(py, f)
    }

    /// `array.elements`: `N` on a linear array, the elements per row `N_y` on a planar one (which
    /// has `N = N_y N_z`, `N_z = rows`).
    #[getter]
    fn elements(&self) -> usize {
        self.config.array.elements
    }

    /// `array.rows`, `N_z`: 1 for a linear array.
    #[getter]
    fn rows(&self) -> usize {
        self.config.array.rows
    }

    /// Whether the array is planar (`rows ≥ 2`, three parameters per user, docs/model.md §10).
    #[getter]
    fn is_planar(&self) -> bool {
        matches!(self.shape, Shape::Planar(_))
    }

    /// `N_d`, RF chains.
    #[getter]
    fn rf_chains(&self) -> usize {
        self.config.hybrid.rf_chains
    }

    /// `M`, subcarriers.
    #[getter]
    fn subcarriers(&self) -> usize {
        self.config.band.subcarriers
    }

    /// `L`, snapshots.
    #[getter]
    fn snapshots(&self) -> usize {
        self.config.signal.snapshots
    }

    /// The configured SNR per antenna and subcarrier, dB.
    #[getter]
    fn snr_db(&self) -> f64 {
        self.config.signal.snr_db
    }

    fn __repr__(&self) -> String {
        let c = &self.config;
        let n = if self.is_planar() {
            format!("{}x{}", c.array.elements, c.array.rows)
        } else {
            c.array.elements.to_string()
        };
        format!(
            "Scenario(N={n}, N_d={}, N_t={}, M={}, L={}, K={}, f_c={} GHz, B={} GHz, SNR={} dB)",
            c.hybrid.rf_chains,
            c.hybrid.ttds_per_chain,
            c.band.subcarriers,
            c.signal.snapshots,
            c.users.len(),
            c.band.carrier_hz / 1e9,
            c.band.bandwidth_hz / 1e9,
            c.signal.snr_db
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Analog

/// Analog settings: `N` phase shifts and `N_d × N_t` delays (docs/model.md §4), in the form of
/// the CLI's analog file. They are checked against a scenario when used (as `--analog-file`).
#[pyclass(module = "nfloc._nfloc", frozen)]
struct Analog {
    file: AnalogFile,
    /// Where it came from: a path, or `<preset NAME>` / `<design OBJECTIVE>` (in messages).
    source: String,
}

impl Analog {
    /// The validated configuration for `scenario` (every mismatch in one message, as the CLI's):
    /// `N` phases on a linear array, `N_y N_z` on a planar one.
    fn resolve(&self, scenario: &Scenario) -> PyResult<AnalogConfig> {
        match &scenario.shape {
            Shape::Linear(setup) => self.file.to_config(setup),
            Shape::Planar(setup) => self.file.to_planar_config(setup),
        }
        .map_err(|message| py_err(NflocError::AnalogFile { path: self.source.clone(), message }))
    }
}

#[pymethods]
impl Analog {
    /// A named preset as the CLI's `--analog`: `unit`, `random` (from `seed`, default 1),
    /// `fully-digital`, `ps-focus`, `ttd-focus` (on user `focus_user`, 0-based; on a planar array
    /// the presets of docs/model.md §10); rounded onto the scenario's quantisation grid as the CLI
    /// does (docs/model.md §12).
    #[staticmethod]
    #[pyo3(signature = (name, scenario, focus_user = 0, seed = None))]
    fn preset(name: &str, scenario: &Scenario, focus_user: usize, seed: Option<u64>) -> PyResult<Self> {
        let which = AnalogPreset::from_name(name).py()?;
        let quant = scenario.config.quantisation().py()?;
        let seed = seed.unwrap_or(1);
        let a = match &scenario.shape {
            Shape::Linear(setup) => preset_on_grid(setup, which, focus_user, seed, &quant),
            Shape::Planar(setup) => planar_preset_on_grid(setup, which, focus_user, seed, &quant),
        }
        .py()?;
        Ok(Self { file: AnalogFile::from_config(&a), source: format!("<preset {name}>") })
    }

    /// An analog file (JSON, as written by `nfloc design` or [`Analog.save`]).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let name = path.display().to_string();
        let err = |message: String| py_err(NflocError::AnalogFile { path: name.clone(), message });
        let text = std::fs::read_to_string(&path).map_err(|e| err(e.to_string()))?;
        let file: AnalogFile = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        Ok(Self { file, source: name })
    }

    /// Writes the analog file (JSON; `--analog-file` reads it), atomically.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let text = serde_json::to_string_pretty(&self.file)
            .map_err(|e| py_err(NflocError::Output(e.to_string())))?
            + "\n";
        nfloc::design::write_atomic(&path, &text).py()
    }

    /// Phase shifts `φ_n`, radians, `N` values.
    #[getter]
    fn phases_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.file.phases_rad.clone())
    }

    /// Delays `t_{i,l}`, seconds, `N_d × N_t` (chains × TTDs).
    #[getter]
    fn delays_s<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.file.delays_s.len();
        let cols = self.file.delays_s.first().map_or(0, Vec::len);
        let flat = self.file.delays_s.concat();
        Array2::from_shape_vec((rows, cols), flat).map(|a| a.into_pyarray(py)).map_err(|_| {
            py_err(NflocError::AnalogFile {
                path: self.source.clone(),
                message: "delays_s rows have different lengths".into(),
            })
        })
    }

    /// `N_d`.
    #[getter]
    fn rf_chains(&self) -> usize {
        self.file.rf_chains
    }

    /// `N_t`.
    #[getter]
    fn ttds_per_chain(&self) -> usize {
        self.file.ttds_per_chain
    }

    /// `N_s`.
    #[getter]
    fn elements_per_ttd(&self) -> usize {
        self.file.elements_per_ttd
    }

    /// The file's metadata: for a design, its record (objective, values per round, positions
    /// used, both PEBs at the true positions, ...); empty for presets.
    #[getter]
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &Value::Object(self.file.metadata.clone()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Analog(N_d={}, N_t={}, N_s={}, source={})",
            self.file.rf_chains, self.file.ttds_per_chain, self.file.elements_per_ttd, self.source
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Bounds

/// The bound of one scenario at one SNR (docs/model.md §7).
#[pyclass(module = "nfloc._nfloc", frozen)]
struct CrbResult {
    /// SNR, dB.
    #[pyo3(get)]
    snr_db: f64,
    /// `known-pilot`, `conditional` or `paper-style`.
    #[pyo3(get)]
    bound: String,
    /// `sqrt(tr F_E⁻¹)` over all users, m.
    #[pyo3(get)]
    peb_m: f64,
    /// PEB per user, m (`K`).
    #[pyo3(get)]
    peb_per_user_m: Py<PyArray1<f64>>,
    /// `(1/K) Σ_k PEB_k`, m.
    #[pyo3(get)]
    peb_user_mean_m: f64,
    /// Polar FIM `F`, `2K × 2K`, order `[d_0..d_{K−1}, θ_0..θ_{K−1}]` (1/m², 1/(m·rad), 1/rad²);
    /// on a planar array `3K × 3K`, order `[d.., θ.., φ..]` (docs/model.md §10).
    #[pyo3(get)]
    fim: Py<PyArray2<f64>>,
    /// `F⁻¹`, the FIM's shape (m², m·rad, rad²).
    #[pyo3(get)]
    crb_polar: Py<PyArray2<f64>>,
    /// `sqrt([F⁻¹]_{d_k d_k})`, m (`K`).
    #[pyo3(get)]
    std_range_m: Py<PyArray1<f64>>,
    /// `sqrt([F⁻¹]_{θ_k θ_k})`, rad (`K`): the azimuth's on a planar array.
    #[pyo3(get)]
    std_angle_rad: Py<PyArray1<f64>>,
    /// `sqrt([F⁻¹]_{φ_k φ_k})`, rad (`K`) on a planar array; `None` on a linear one (as the CLI's
    /// `std_elevation_rad`, absent there).
    #[pyo3(get)]
    std_elevation_rad: Option<Py<PyArray1<f64>>>,
    row: Value,
}

#[pymethods]
impl CrbResult {
    /// The CLI's `nfloc crb --json` object for this (SNR, bound).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.row)
    }

    fn __repr__(&self) -> String {
        format!(
            "CrbResult(bound={}, snr_db={}, peb_m={}, peb_user_mean_m={})",
            self.bound,
            self.snr_db,
            nfloc::limits::format_sig(self.peb_m),
            nfloc::limits::format_sig(self.peb_user_mean_m)
        )
    }
}

/// The SNR of a call: `snr_db`, or the scenario's.
fn snr_of(scenario: &Scenario, snr_db: Option<f64>) -> PyResult<(f64, Snr)> {
    let x = snr_db.unwrap_or(scenario.config.signal.snr_db);
    Ok((x, Snr::from_db(x).py()?))
}

/// The position error bound `bound` (`known-pilot`, `conditional`, `paper-style`) of
/// `scenario` through `analog` at `snr_db` (dB; default: the scenario's).
#[pyfunction]
#[pyo3(signature = (scenario, analog, bound = "conditional", snr_db = None))]
fn crb(
    py: Python<'_>,
    scenario: &Scenario,
    analog: &Analog,
    bound: &str,
    snr_db: Option<f64>,
) -> PyResult<CrbResult> {
    let series = BoundSeries::from_name(bound).py()?;
    check_limits(&scenario.config, Workload::Bounds { rows: 1 })?;
    let a = analog.resolve(scenario)?;
    let (x, snr) = snr_of(scenario, snr_db)?;
    let setup = match &scenario.shape {
        Shape::Linear(setup) => setup,
        Shape::Planar(setup) => return crb_planar(py, setup, &a, series, x, snr),
    };
    let (fim, peb, crb) = py
        .detach(|| -> Result<_, NflocError> {
            let comb = Combiner::new(&a, setup.scenario.band());
            let fim = series.fisher(setup, &comb, snr)?;
            let peb = fim.peb()?;
            let crb = fim.crb_polar()?;
            Ok((fim, peb, crb))
        })
        .py()?;
    let row = CrbRow { snr_db: x, bound: series, peb };
    let json = row.to_json();
    Ok(crb_result(py, x, series, row.peb.into(), fim.polar(), &crb, json))
}

/// The [`CrbResult`] of one bound: the PEBs `p` (without an elevation on a linear array), the
/// polar FIM and its inverse, and the CLI's JSON object.
fn crb_result(
    py: Python<'_>,
    snr_db: f64,
    series: BoundSeries,
    p: PlanarPositionErrorBound,
    fim: &Mat<f64>,
    crb: &Mat<f64>,
    row: Value,
) -> CrbResult {
    CrbResult {
        snr_db,
        bound: series.name().to_string(),
        peb_m: p.total_m,
        peb_per_user_m: PyArray1::from_vec(py, p.per_user_m).unbind(),
        peb_user_mean_m: p.user_mean_m,
        fim: mat_to_py(py, fim).unbind(),
        crb_polar: mat_to_py(py, crb).unbind(),
        std_range_m: PyArray1::from_vec(py, p.std_range_m).unbind(),
        std_angle_rad: PyArray1::from_vec(py, p.std_azimuth_rad).unbind(),
        std_elevation_rad: p.std_elevation_rad.map(|e| PyArray1::from_vec(py, e).unbind()),
        row,
    }
}

/// [`crb`] on a planar array (docs/model.md §10): the rows of `nfloc crb` on a planar config
/// (which refuse the pilot bounds naming `--bound`), with the `3K × 3K` FIM and its inverse.
fn crb_planar(
    py: Python<'_>,
    setup: &PlanarSetup,
    a: &AnalogConfig,
    series: BoundSeries,
    snr_db: f64,
    snr: Snr,
) -> PyResult<CrbResult> {
    let (row, fim, crb) = py
        .detach(|| -> Result<_, NflocError> {
            let row = planar_crb_rows(setup, a, &[series], &[snr_db])?.remove(0);
            let comb = Combiner::new(a, setup.scenario.band());
            let fim = series.planar_fisher(setup, &comb, snr)?;
            let crb = fim.crb_polar()?;
            Ok((row, fim, crb))
        })
        .py()?;
    let json = row.to_json();
    Ok(crb_result(py, snr_db, series, row.peb, fim.polar(), &crb, json))
}

/// Coordinates: a number (one value) or a 1-D array-like of numbers; `name` names it in messages.
fn coords(obj: &Bound<'_, PyAny>, name: &'static str) -> PyResult<Vec<f64>> {
    if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        return Ok(vec![obj.extract()?]);
    }
    vec_f64(obj, name)
}

/// The single-user PEB map (m) at the points `(x_m[i], y_m[j])` (metres; x from the array's
/// line, y along it): a `len(y_m) × len(x_m)` float64 array, `+inf` where no bound exists
/// (behind the array, on an element, singular FIM). Noise is referred to each point
/// (`σ_m² = α_m(p)²/SNR`, docs/model.md §7), at `snr_db` (default: the scenario's).
///
/// On a planar array (docs/model.md §10) the 3-D bound on a plane, as `nfloc map` on a planar
/// config: `plane="xy"` (the default) maps `x_m × y_m` at the height `z_m` (a number, default
/// 0 m), `len(y_m) × len(x_m)`; `plane="yz"` maps `y_m × z_m` at the distance `x_m` (a number),
/// `len(z_m) × len(y_m)`. `plane` and `z_m` are for planar arrays only.
#[pyfunction]
#[pyo3(signature = (scenario, analog, x_m, y_m, bound = "known-pilot", snr_db = None, z_m = None, plane = None))]
#[allow(clippy::too_many_arguments)]
fn peb_map<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    analog: &Analog,
    x_m: &Bound<'py, PyAny>,
    y_m: &Bound<'py, PyAny>,
    bound: &str,
    snr_db: Option<f64>,
    z_m: Option<&Bound<'py, PyAny>>,
    plane: Option<&str>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let series = BoundSeries::from_name(bound).py()?;
    let (x, y) = (coords(x_m, "--x-m")?, coords(y_m, "--y-m")?);
    let z = z_m.map(|z| coords(z, "--z-m")).transpose()?.unwrap_or_default();
    // The grid first, then the size limit, then the rest: the CLI's order.
    enum Job<'a> {
        Linear(&'a Setup),
        Planar(&'a PlanarSetup, nfloc::fim_crb::MapPlane, &'a [f64], &'a [f64]),
    }
    let (job, nu, nv) = match &scenario.shape {
        Shape::Linear(setup) => {
            nfloc::crb::check_linear_map_args(plane, &z).py()?;
            (Job::Linear(setup), x.len(), y.len())
        }
        Shape::Planar(setup) => {
            let (plane, u, v) = nfloc::crb::planar_map_grid(plane, &x, &y, &z).py()?;
            (Job::Planar(setup, plane, u, v), u.len(), v.len())
        }
    };
    check_limits(&scenario.config, Workload::Map { points: nu.saturating_mul(nv) })?;
    let a = analog.resolve(scenario)?;
    let (snr, _) = snr_of(scenario, snr_db)?;
    let map = py
        .detach(|| match job {
            Job::Linear(setup) => nfloc::crb::peb_map(setup, &a, &x, &y, series, Some(snr)),
            Job::Planar(setup, plane, u, v) => {
                nfloc::crb::planar_peb_map(setup, &a, plane, u, v, series, Some(snr))
            }
        })
        .py()?;
    Ok(Array2::from_shape_vec((nv, nu), map).expect("len(v) rows of len(u)").into_pyarray(py))
}

// ---------------------------------------------------------------------------------------------
// Estimation

/// The sample covariances `R_m` (`M × N_d × N_d`, complex128) of trial `trial` of a `locate`
/// run with `seed` at `snr_db` (dB): the observation that trial's Algorithm 1 sees
/// (docs/model.md §4–5).
#[pyfunction]
fn synthesize<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    analog: &Analog,
    snr_db: f64,
    seed: u64,
    trial: u64,
) -> PyResult<Bound<'py, PyArray3<Complex64>>> {
    check_limits(&scenario.config, Workload::Locate { snrs: 1, trials: 1, threads: Some(1) })?;
    let a = analog.resolve(scenario)?;
    let obs = py
        .detach(|| match &scenario.shape {
            Shape::Linear(setup) => nfloc::locate::synthesize_trial(setup, &a, snr_db, seed, trial),
            Shape::Planar(setup) => nfloc::locate::planar_synthesize_trial(setup, &a, snr_db, seed, trial),
        })
        .py()?;
    let r = obs.covariances();
    let nd = obs.rf_chains();
    let arr = Array3::from_shape_fn((r.len(), nd, nd), |(m, i, j)| r[m][(i, j)]);
    Ok(arr.into_pyarray(py))
}

/// Algorithm 1's result on one observation (docs/model.md §6).
#[pyclass(module = "nfloc._nfloc", frozen, get_all)]
struct EstimateResult {
    /// Estimates in the order Algorithm 1 found them, `K × 2`: range (m), angle (rad); `K × 3`
    /// on a planar array: range, azimuth, elevation.
    polar: Py<PyArray2<f64>>,
    /// The same, Cartesian, `K × 2`: x, y (m); `None` on a planar array.
    xy_m: Option<Py<PyArray2<f64>>>,
    /// Estimates matched to the scenario's users (row `k` goes with user `k`), polar as `polar`:
    /// what `locate` reports per trial.
    matched_polar: Py<PyArray2<f64>>,
    /// The matched estimates, Cartesian, `K × 2` (m); `None` on a planar array.
    matched_xy_m: Option<Py<PyArray2<f64>>>,
    /// The estimates, Cartesian, `K × 3` (m; `z = 0` on a linear array).
    xyz_m: Py<PyArray2<f64>>,
    /// The matched estimates, Cartesian, `K × 3` (m).
    matched_xyz_m: Py<PyArray2<f64>>,
    /// Algorithm 1's steps: dicts with `sweep`, `user`, `estimates_polar` (users found so far,
    /// `× 2`, or `× 3` on a planar array) and `log_likelihood` (concentrated).
    steps: Py<PyList>,
    /// AP sweeps run after the initialisation.
    sweeps: usize,
    /// Whether the sweeps converged.
    converged: bool,
    /// Final concentrated log-likelihood.
    log_likelihood: f64,
    /// Wall time, s.
    seconds: f64,
}

#[pymethods]
impl EstimateResult {
    fn __repr__(&self) -> String {
        format!(
            "EstimateResult(sweeps={}, converged={}, log_likelihood={})",
            self.sweeps,
            self.converged,
            nfloc::limits::format_sig(self.log_likelihood)
        )
    }
}

/// One step of Algorithm 1's record as the dict of `EstimateResult.steps`.
fn step_dict<'py>(
    py: Python<'py>,
    sweep: usize,
    user: usize,
    estimates_polar: Bound<'py, PyArray2<f64>>,
    log_likelihood: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("sweep", sweep)?;
    d.set_item("user", user)?;
    d.set_item("estimates_polar", estimates_polar)?;
    d.set_item("log_likelihood", log_likelihood)?;
    Ok(d)
}

/// Algorithm 1 (alternating projection, docs/model.md §6) for the scenario's `K` users on
/// sample covariances `covariances` (`M × N_d × N_d`, complex): as one `locate` trial runs it.
#[pyfunction]
fn estimate(
    py: Python<'_>,
    scenario: &Scenario,
    analog: &Analog,
    covariances: &Bound<'_, PyAny>,
) -> PyResult<EstimateResult> {
    check_limits(&scenario.config, Workload::Locate { snrs: 1, trials: 1, threads: Some(1) })?;
    let a = analog.resolve(scenario)?;
    let arr = as_array(covariances, "complex128")
        .map_err(|e| usage("covariances", format!("not an array of complex numbers ({e})")))?;
    let arr = arr
        .cast::<PyArray3<Complex64>>()
        .map_err(|_| usage("covariances", "must be a 3-D array M x N_d x N_d"))?;
    let shape = arr.shape().to_vec();
    if shape[1] != shape[2] {
        return Err(usage(
            "covariances",
            format!("each R_m must be square, got {} x {}", shape[1], shape[2]),
        ));
    }
    let view = arr.readonly();
    let view = view.as_array();
    let covs: Vec<Mat<c64>> =
        (0..shape[0]).map(|m| Mat::from_fn(shape[1], shape[2], |i, j| view[[m, i, j]])).collect();
    let snapshots = match &scenario.shape {
        Shape::Linear(s) => s.scenario.snapshots(),
        Shape::Planar(s) => s.scenario.snapshots(),
    };
    let obs = nfloc::ap_mle::Observation::from_covariances(covs, snapshots);
    let steps = PyList::empty(py);
    let setup = match &scenario.shape {
        Shape::Linear(setup) => setup,
        Shape::Planar(setup) => {
            let (est, info) = py.detach(|| nfloc::locate::planar_estimate(setup, &a, &obs)).py()?;
            let matched = nfloc::ap_mle::planar_montecarlo::match_users_planar(setup.scenario.users(), &est);
            for s in &info.steps {
                let est = triples_to_array(py, s.estimates.iter().map(spherical_row));
                steps.append(step_dict(py, s.sweep, s.user, est, s.log_likelihood)?)?;
            }
            let sph = |v: &[Spherical]| triples_to_array(py, v.iter().map(spherical_row)).unbind();
            let car =
                |v: &[Spherical]| triples_to_array(py, v.iter().map(|u| xyz(u.to_cartesian()))).unbind();
            return Ok(EstimateResult {
                polar: sph(&est),
                xy_m: None,
                matched_polar: sph(&matched),
                matched_xy_m: None,
                xyz_m: car(&est),
                matched_xyz_m: car(&matched),
                steps: steps.unbind(),
                sweeps: info.sweeps,
                converged: info.converged,
                log_likelihood: info.log_likelihood,
                seconds: info.seconds,
            });
        }
    };
    let (est, info): (Vec<Polar>, ApInfo) = py.detach(|| nfloc::locate::estimate(setup, &a, &obs)).py()?;
    let matched = match_users(setup.scenario.users(), &est);
    for s in &info.steps {
        let est = pairs_to_array(py, polar_rows(&s.estimates));
        steps.append(step_dict(py, s.sweep, s.user, est, s.log_likelihood)?)?;
    }
    let car = |v: &[Polar]| triples_to_array(py, v.iter().map(|u| xy_to_xyz(u.to_cartesian()))).unbind();
    Ok(EstimateResult {
        polar: pairs_to_array(py, polar_rows(&est)).unbind(),
        xy_m: Some(pairs_to_array(py, xy_rows(&est)).unbind()),
        matched_polar: pairs_to_array(py, polar_rows(&matched)).unbind(),
        matched_xy_m: Some(pairs_to_array(py, xy_rows(&matched)).unbind()),
        xyz_m: car(&est),
        matched_xyz_m: car(&matched),
        steps: steps.unbind(),
        sweeps: info.sweeps,
        converged: info.converged,
        log_likelihood: info.log_likelihood,
        seconds: info.seconds,
    })
}

/// A Monte Carlo run of synthesis + Algorithm 1 at one SNR (docs/model.md §9).
#[pyclass(module = "nfloc._nfloc", frozen)]
struct LocateResult {
    /// SNR, dB.
    #[pyo3(get)]
    snr_db: f64,
    /// Trials run.
    #[pyo3(get)]
    trials: usize,
    /// `(1/K) Σ_k RMSE_k`, m.
    #[pyo3(get)]
    rmse_m: f64,
    /// `RMSE_k`, m (`K`).
    #[pyo3(get)]
    rmse_per_user_m: Py<PyArray1<f64>>,
    /// User-averaged Conditional PEB, m.
    #[pyo3(get)]
    peb_conditional_m: f64,
    /// User-averaged KnownPilot PEB, m.
    #[pyo3(get)]
    peb_known_pilot_m: f64,
    /// `rmse_m / peb_conditional_m`.
    #[pyo3(get)]
    efficiency: f64,
    /// `RMSE_k / PEB_k` (Conditional), `K`.
    #[pyo3(get)]
    efficiency_per_user: Py<PyArray1<f64>>,
    /// Mean Cartesian error per user, `K × 2` (m); `None` on a planar array (`bias_xyz_m`).
    #[pyo3(get)]
    bias_xy_m: Option<Py<PyArray2<f64>>>,
    /// Mean Cartesian error per user, `K × 3` (m; `z` is 0 on a linear array).
    #[pyo3(get)]
    bias_xyz_m: Py<PyArray2<f64>>,
    /// Fraction of (trial, user) pairs beyond 10 × that user's Conditional PEB.
    #[pyo3(get)]
    outlier_fraction: f64,
    /// Median wall time of one trial, s (not reproducible).
    #[pyo3(get)]
    seconds_per_trial: f64,
    /// Per-trial estimates matched to the users, polar: `trials × K × 2`, range (m) and angle
    /// (rad), on a linear array; `trials × K × 3`, range, azimuth and elevation, on a planar one.
    #[pyo3(get)]
    estimates: Py<PyArray3<f64>>,
    /// The same, Cartesian, `trials × K × 2` (m); `None` on a planar array (`estimates_xyz_m`).
    #[pyo3(get)]
    estimates_xy_m: Option<Py<PyArray3<f64>>>,
    /// Per-trial errors `p̂_k − p_k`, `trials × K × 2` (m); `None` on a planar array.
    #[pyo3(get)]
    errors_xy_m: Option<Py<PyArray3<f64>>>,
    /// The estimates, Cartesian, `trials × K × 3` (m; `z` is 0 on a linear array).
    #[pyo3(get)]
    estimates_xyz_m: Py<PyArray3<f64>>,
    /// Per-trial errors `p̂_k − p_k`, `trials × K × 3` (m).
    #[pyo3(get)]
    errors_xyz_m: Py<PyArray3<f64>>,
    row: Value,
}

#[pymethods]
impl LocateResult {
    /// The CLI's `nfloc locate --json` object for this SNR.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.row)
    }

    fn __repr__(&self) -> String {
        format!(
            "LocateResult(snr_db={}, trials={}, rmse_m={}, peb_conditional_m={}, efficiency={})",
            self.snr_db,
            self.trials,
            nfloc::limits::format_sig(self.rmse_m),
            nfloc::limits::format_sig(self.peb_conditional_m),
            nfloc::limits::format_sig(self.efficiency)
        )
    }
}

/// Trials per chunk of `locate` between two checks for Ctrl-C: 8 per worker thread, at least
/// 32 (Table I: about 0.15 s of work per chunk on 2 threads).
fn chunk_for(threads: Option<usize>) -> usize {
    let t = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    (8 * t).max(32)
}

/// `trials` Monte Carlo trials of synthesis + Algorithm 1 at `snr_db` (dB), trial `t` on the
/// random stream `(seed, t)`, on `threads` worker threads (default: all cores; results do not
/// depend on it). Releases the GIL; Ctrl-C raises `KeyboardInterrupt` between chunks of trials.
#[pyfunction]
#[pyo3(signature = (scenario, analog, snr_db, trials, seed = 1, threads = None))]
fn locate(
    py: Python<'_>,
    scenario: &Scenario,
    analog: &Analog,
    snr_db: f64,
    trials: usize,
    seed: u64,
    threads: Option<usize>,
) -> PyResult<LocateResult> {
    nfloc::locate::check_run_args(trials, threads).py()?;
    check_limits(&scenario.config, Workload::Locate { snrs: 1, trials, threads })?;
    let a = analog.resolve(scenario)?;
    Snr::from_db(snr_db).py()?;
    match &scenario.shape {
        Shape::Linear(setup) => nfloc::locate::check_users(setup, &a),
        Shape::Planar(setup) => nfloc::locate::check_planar_users(setup, &a),
    }
    .py()?;
    let params = McParams { trials, seed, threads, ..Default::default() };
    let mut interrupt: Option<PyErr> = None;
    let chunk = chunk_for(threads);
    let mut keep_going = |_: usize| {
        Python::attach(|py| match py.check_signals() {
            Ok(()) => true,
            Err(e) => {
                interrupt = Some(e);
                false
            }
        })
    };
    let setup = match &scenario.shape {
        Shape::Linear(setup) => setup,
        Shape::Planar(setup) => {
            let result = py.detach(|| {
                nfloc::locate::planar_locate_row_interruptible(
                    setup,
                    &a,
                    snr_db,
                    &params,
                    chunk,
                    &mut keep_going,
                )
            });
            if let Some(e) = interrupt {
                return Err(e);
            }
            return Ok(planar_locate_result(py, result.py()?));
        }
    };
    let result = py.detach(|| {
        nfloc::locate::locate_row_interruptible(setup, &a, snr_db, &params, chunk, &mut keep_going)
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let row: LocateRow = result.py()?;
    let s = &row.summary;
    let k = setup.scenario.users().len();
    let cube = |f: &dyn Fn(&nfloc::ap_mle::montecarlo::TrialOutcome, usize) -> [f64; 2]| {
        Array3::from_shape_fn((s.outcomes.len(), k, 2), |(t, u, c)| f(&s.outcomes[t], u)[c]).into_pyarray(py)
    };
    let cube3 = |f: &dyn Fn(&nfloc::ap_mle::montecarlo::TrialOutcome, usize) -> [f64; 3]| {
        Array3::from_shape_fn((s.outcomes.len(), k, 3), |(t, u, c)| f(&s.outcomes[t], u)[c]).into_pyarray(py)
    };
    let est = cube(&|o, u| [o.estimates[u].range_m, o.estimates[u].angle_rad]);
    let est_xy = cube(&|o, u| {
        let c = o.estimates[u].to_cartesian();
        [c.x_m, c.y_m]
    });
    let err = cube(&|o, u| o.errors_xy_m[u]);
    let est_xyz = cube3(&|o, u| xy_to_xyz(o.estimates[u].to_cartesian()));
    let err_xyz = cube3(&|o, u| [o.errors_xy_m[u][0], o.errors_xy_m[u][1], 0.0]);
    Ok(LocateResult {
        snr_db,
        trials: s.trials,
        rmse_m: s.rmse_m,
        rmse_per_user_m: PyArray1::from_vec(py, s.rmse_per_user_m.clone()).unbind(),
        peb_conditional_m: s.peb_conditional_m,
        peb_known_pilot_m: s.peb_known_pilot_m,
        efficiency: s.efficiency,
        efficiency_per_user: PyArray1::from_vec(py, s.efficiency_per_user.clone()).unbind(),
        bias_xy_m: Some(pairs_to_array(py, s.bias_xy_m.iter().copied()).unbind()),
        bias_xyz_m: triples_to_array(py, s.bias_xy_m.iter().map(|b| [b[0], b[1], 0.0])).unbind(),
        outlier_fraction: s.outlier_fraction,
        seconds_per_trial: s.seconds_per_trial,
        estimates: est.unbind(),
        estimates_xy_m: Some(est_xy.unbind()),
        errors_xy_m: Some(err.unbind()),
        estimates_xyz_m: est_xyz.unbind(),
        errors_xyz_m: err_xyz.unbind(),
        row: row.to_json(),
    })
}

/// The [`LocateResult`] of a planar run (docs/model.md §10): 3-D RMSEs and bounds, estimates in
/// `(d, θ, φ)` and `(x, y, z)`.
fn planar_locate_result(py: Python<'_>, row: nfloc::locate::PlanarLocateRow) -> LocateResult {
    let s = &row.summary;
    let k = s.rmse_per_user_m.len();
    let cube = |f: &dyn Fn(&nfloc::ap_mle::planar_montecarlo::PlanarTrialOutcome, usize) -> [f64; 3]| {
        Array3::from_shape_fn((s.outcomes.len(), k, 3), |(t, u, c)| f(&s.outcomes[t], u)[c]).into_pyarray(py)
    };
    let est = cube(&|o, u| spherical_row(&o.estimates[u]));
    let est_xyz = cube(&|o, u| xyz(o.estimates[u].to_cartesian()));
    let err = cube(&|o, u| o.errors_xyz_m[u]);
    LocateResult {
        snr_db: row.snr_db,
        trials: s.trials,
        rmse_m: s.rmse_m,
        rmse_per_user_m: PyArray1::from_vec(py, s.rmse_per_user_m.clone()).unbind(),
        peb_conditional_m: s.peb_conditional_m,
        peb_known_pilot_m: s.peb_known_pilot_m,
        efficiency: s.efficiency,
        efficiency_per_user: PyArray1::from_vec(py, s.efficiency_per_user.clone()).unbind(),
        bias_xy_m: None,
        bias_xyz_m: triples_to_array(py, s.bias_xyz_m.iter().copied()).unbind(),
        outlier_fraction: s.outlier_fraction,
        seconds_per_trial: s.seconds_per_trial,
        estimates: est.unbind(),
        estimates_xy_m: None,
        errors_xy_m: None,
        estimates_xyz_m: est_xyz.unbind(),
        errors_xyz_m: err.unbind(),
        row: row.to_json(),
    }
}

// ---------------------------------------------------------------------------------------------
// Design

/// Where a design assumes the users: `None` or `"true"` (the scenario's positions), a string
/// `"X,Y;X,Y"` (m; `"X,Y,Z;X,Y,Z"` on a planar array), or an array-like `K × 2` of Cartesian
/// positions (m; `K × 3` on a planar array).
fn design_positions(at: Option<&Bound<'_, PyAny>>, planar: bool) -> PyResult<DesignPositions> {
    let Some(at) = at else { return Ok(DesignPositions::True) };
    if let Ok(s) = at.extract::<String>() {
        return DesignPositions::parse_for(&s, planar).py();
    }
    let (cols, what, form) = if planar {
        (3, "x, y, z", "three finite numbers X,Y,Z")
    } else {
        (2, "x, y", "two finite numbers X,Y")
    };
    let shape = format!("must be a K x {cols} array of {what} (m)");
    let a = as_array(at, "float64").map_err(|e| usage("--at", format!("not an array of numbers ({e})")))?;
    let a = a.cast::<PyArray2<f64>>().map_err(|_| usage("--at", shape.clone()))?;
    let v = a.readonly();
    let v = v.as_array();
    if v.ncols() != cols {
        return Err(usage("--at", format!("{shape}, got {} columns", v.ncols())));
    }
    let rows: Vec<Vec<f64>> = v.rows().into_iter().map(|r| r.to_vec()).collect();
    if let Some(r) = rows.iter().find(|r| !r.iter().all(|x| x.is_finite())) {
        return Err(usage("--at", format!("{r:?} is not {form}")));
    }
    Ok(if planar {
        DesignPositions::At3(rows.iter().map(|r| Cartesian3::new(r[0], r[1], r[2])).collect())
    } else {
        DesignPositions::At(rows.iter().map(|r| Cartesian::new(r[0], r[1])).collect())
    })
}

/// Designs the phase shifters and delays for localisation (paper §IV, docs/model.md §8), as
/// `nfloc design`: `objective` (`paper`, `trace-known`, `trace-conditional`, `peb-known`,
/// `peb-conditional`), assumed positions `at`, delay limit `t_max` (s; default the scenario's,
/// 0 for phase shifters only), `prior_sigma` (m; the Gaussian prior of a `robust-…` objective,
/// with `prior_samples` samples per user), `perturb_sigma` (m; one perturbation of the positions,
/// seeded by `seed`, then a point design), `ttd_update`, `max_rounds`, and `round_only` (on
/// quantised hardware: round the continuous design instead of improving it on the grid).
/// Returns the `Analog` with the design record in `.record`.
#[pyfunction]
#[pyo3(signature = (scenario, objective = "peb-conditional", at = None, t_max = None, prior_sigma = None, seed = 1, ttd_update = "delay-and-phase", max_rounds = 30, perturb_sigma = None, prior_samples = 16, round_only = false))]
#[allow(clippy::too_many_arguments)]
fn design(
    py: Python<'_>,
    scenario: &Scenario,
    objective: &str,
    at: Option<&Bound<'_, PyAny>>,
    t_max: Option<f64>,
    prior_sigma: Option<f64>,
    seed: u64,
    ttd_update: &str,
    max_rounds: usize,
    perturb_sigma: Option<f64>,
    prior_samples: usize,
    round_only: bool,
) -> PyResult<Analog> {
    let objective = parse_objective(objective).py()?;
    check_limits(&scenario.config, Workload::design(objective, max_rounds, prior_samples))?;
    check_max_rounds(max_rounds).py()?;
    let req = DesignRequest {
        objective,
        at: design_positions(at, scenario.is_planar())?,
        t_max_s: t_max,
        prior_sigma_m: prior_sigma,
        prior_samples,
        perturb_sigma_m: perturb_sigma,
        seed,
        options: nfloc::beamfocus::DesignOptions {
            ttd_update: parse_ttd_update(ttd_update).py()?,
            max_alternations: max_rounds,
            ..Default::default()
        },
        quantisation: scenario.config.quantisation().py()?,
        method: if round_only {
            nfloc::beamfocus::GridMethod::RoundOnly
        } else {
            nfloc::beamfocus::GridMethod::CoordinateAscent
        },
    };
    let file = py
        .detach(|| match &scenario.shape {
            Shape::Linear(setup) => nfloc::design::design(setup, &req).map(|d| d.1),
            Shape::Planar(setup) => nfloc::design::design_planar(setup, &req).map(|d| d.1),
        })
        .py()?;
    Ok(Analog { file, source: format!("<design {}>", objective.name()) })
}

// ---------------------------------------------------------------------------------------------
// Figures

/// The Python exception of an engine error: `ValueError` for the user's input (the CLI's exit
/// status 2), `RuntimeError` for a failure (exit status 1), with the CLI's message.
fn experiment_err(e: ExperimentError) -> PyErr {
    let msg = e.to_string().trim_end().to_string();
    if e.is_usage() { PyValueError::new_err(msg) } else { PyRuntimeError::new_err(msg) }
}

/// How often a running figure checks for Ctrl-C (the engine starts no unit after it).
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// A typed column of a figure's table as a numpy array: `int64`, `float64` (NaN for an empty
/// cell) or `<U{w}` text.
fn column_to_py<'py>(py: Python<'py>, col: Column) -> PyResult<Bound<'py, PyAny>> {
    Ok(match col {
        Column::Int(v) => PyArray1::from_vec(py, v).into_any(),
        Column::Float(v) => PyArray1::from_vec(py, v).into_any(),
        Column::Text(v) => {
            let dtype = format!("<U{}", text_width(&v));
            let list = PyList::new(py, v)?;
            py.import("numpy")?.call_method1("array", (list, dtype))?
        }
    })
}

/// Runs figure `name` of the paper (docs/model.md §9) as `nfloc figure NAME` does, into `out`
/// (`NAME.csv`, `NAME.npz`, `NAME.json`, `NAME.png`, `NAME.svg`, `NAME.parts.jsonl`), and returns
/// its tidy table as a dict of 1-D numpy arrays, one per CSV column in the CSV's order
/// (`pandas.DataFrame(result)` works): `int64` where every cell is an integer, `float64` where
/// every cell is a number or empty (NaN), `<U…` text otherwise; the values are the CSV's, floats
/// bit for bit. Options as the CLI's: `quick`, `trials` (per point; default 500, 20 with
/// `quick`), `scenario` (the `--config`; default Table I), `seed`, `threads` (results do not
/// depend on it), `resume`. Releases the GIL; Ctrl-C raises `KeyboardInterrupt` after the units
/// that are running finish (they are kept in `NAME.parts.jsonl`: `resume=True` continues).
#[pyfunction]
#[pyo3(signature = (name, quick = true, out = PathBuf::from("figures"), trials = None, scenario = None, seed = 1, threads = None, resume = false))]
#[allow(clippy::too_many_arguments)]
fn figure<'py>(
    py: Python<'py>,
    name: &str,
    quick: bool,
    out: PathBuf,
    trials: Option<usize>,
    scenario: Option<&Scenario>,
    seed: u64,
    threads: Option<usize>,
    resume: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let fig: Figure = name.parse().map_err(|e: nfloc::nf_channel::names::UnknownName| {
        usage("NAME", format!("unknown figure {:?}; expected {}", e.given, e.expected_text()))
    })?;
    if threads == Some(0) {
        return Err(usage("--threads", "must be at least 1"));
    }
    let config = scenario.map_or_else(Config::default, |s| s.config.clone());
    let opts = FigureOptions { trials, quick, seed, threads, progress: false, resume, ..Default::default() };
    let stop = AtomicBool::new(false);
    let mut interrupt: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|s| {
            let run = s.spawn(|| run_figure_until(fig, &config, &opts, &out, &stop));
            while !run.is_finished() {
                std::thread::sleep(SIGNAL_POLL);
                if interrupt.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    interrupt = Some(e);
                    stop.store(true, Ordering::Relaxed);
                }
            }
            run.join()
        })
    });
    let report = match result {
        Ok(r) => r.map_err(experiment_err)?,
        Err(_) => return Err(PyRuntimeError::new_err(format!("figure {name}: the run panicked"))),
    };
    // Ctrl-C: raised even if the units that were running completed the figure (its files are
    // then written, as an uninterrupted run's).
    if let Some(e) = interrupt {
        return Err(e);
    }
    if !report.complete {
        return Err(PyRuntimeError::new_err(format!("figure {name}: the run did not finish")));
    }
    let cols = read_columns(&out.join(format!("{}.csv", fig.name()))).map_err(experiment_err)?;
    let d = PyDict::new(py);
    for (k, col) in cols {
        d.set_item(k, column_to_py(py, col)?)?;
    }
    Ok(d)
}

/// The nfloc version this module was built from.
const VERSION: &str = env!("CARGO_PKG_VERSION");

/// nfloc: near-field wideband localisation with TTD + phase-shifter terahertz arrays.
#[pymodule]
fn _nfloc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", VERSION)?;
    m.add_class::<Scenario>()?;
    m.add_class::<Analog>()?;
    m.add_class::<CrbResult>()?;
    m.add_class::<EstimateResult>()?;
    m.add_class::<LocateResult>()?;
    m.add_function(wrap_pyfunction!(crb, m)?)?;
    m.add_function(wrap_pyfunction!(peb_map, m)?)?;
    m.add_function(wrap_pyfunction!(synthesize, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(locate, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(figure, m)?)?;
    Ok(())
}
