//! `lrfcal._lrfcal`: the PyO3 extension under the Python package `lrfcal`
//! (`python/lrfcal/__init__.py`, which makes numpy arrays and dicts of what this returns).
//!
//! Only [`bind`] names the library; this file converts between Python and [`bind`]'s plain Rust
//! values, releases the GIL around detection, calibration and studies, and maps [`bind::Failure`]
//! to the exceptions below (the CLI's exit classes). Everything is behind the `python` feature,
//! which maturin turns on (pyproject.toml); without it the crate is empty, so `cargo test
//! --workspace` neither builds PyO3 nor links an extension module.
#![cfg(feature = "python")]

mod bind;

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

create_exception!(
    lrfcal,
    Error,
    PyException,
    "Base class of lrfcal's errors; `exit_code` is the CLI's exit status for the same error."
);
create_exception!(
    lrfcal,
    BadInputError,
    Error,
    "Bad input: a file, a value, or observations the library refuses (CLI exit 1)."
);
create_exception!(
    lrfcal,
    UsageError,
    Error,
    "Wrong call: an unknown choice or missing argument (the CLI's usage errors, exit 2)."
);
create_exception!(
    lrfcal,
    CalibrationError,
    Error,
    "The calibration failed: too few usable views, degenerate geometry, numerical or laser failure (CLI exit 3)."
);
create_exception!(
    lrfcal,
    UndeterminedError,
    CalibrationError,
    "A parameter the run set out to estimate is not determined by the data (CLI exit 3)."
);

fn to_py(f: bind::Failure) -> PyErr {
    match f.class {
        bind::Class::BadInput => BadInputError::new_err(f.message),
        bind::Class::Usage => UsageError::new_err(f.message),
        bind::Class::Calibration => CalibrationError::new_err(f.message),
        bind::Class::Undetermined => UndeterminedError::new_err(f.message),
    }
}

/// f64s of a native-endian buffer (numpy's `tobytes()` of a float64 array).
fn f64s(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect()
}

fn bytes_of<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let mut out = Vec::with_capacity(8 * v.len());
    for x in v {
        out.extend_from_slice(&x.to_ne_bytes());
    }
    PyBytes::new(py, &out)
}

/// A calibration result held natively (the Python `Calibration` wraps it): a 1-D beam or a 2-D /
/// 3-D scanner, the observations it used, and its bootstrap (JSON) when one was run.
#[pyclass(frozen, module = "lrfcal._lrfcal")]
struct NativeCalibration {
    cal: bind::AnyResult,
    obs: Option<lrfcal::Observations>,
    bootstrap: Option<String>,
}

impl NativeCalibration {
    fn held(cal: bind::AnyResult) -> Self {
        Self {
            cal,
            obs: None,
            bootstrap: None,
        }
    }
    fn points<'py>(
        &self,
        py: Python<'py>,
        pixels: &[u8],
        f: fn(&lrfcal::camera::Camera, [f64; 2]) -> Vec<f64>,
    ) -> Bound<'py, PyBytes> {
        let cam = self.cal.camera();
        let v: Vec<f64> = f64s(pixels)
            .chunks_exact(2)
            .flat_map(|p| f(&cam, [p[0], p[1]]))
            .collect();
        bytes_of(py, &v)
    }
}

#[pymethods]
impl NativeCalibration {
    /// Read a result file of `lrfcal calibrate -o` (either kind).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let cal = py.detach(|| bind::load_any(&path)).map_err(to_py)?;
        Ok(Self::held(cal))
    }
    /// A result of its JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let cal = bind::any_result_from_json(text, "the result dict").map_err(to_py)?;
        Ok(Self::held(cal))
    }
    /// The result file's JSON text.
    fn to_json(&self) -> String {
        self.cal.to_json()
    }
    /// The observations of the calibration (None for a loaded result).
    fn observations_json(&self) -> Option<String> {
        self.obs.as_ref().map(bind::to_json)
    }
    /// The bootstrap report's JSON (the CLI's `*.bootstrap.json`), None when not run.
    fn bootstrap_json(&self) -> Option<String> {
        self.bootstrap.clone()
    }
    /// "beam" or "scanner".
    fn family(&self) -> &'static str {
        match self.cal {
            bind::AnyResult::Beam(_) => "beam",
            bind::AnyResult::Scanner(_) => "scanner",
        }
    }
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.cal.save(&path)).map_err(to_py)
    }
    fn report(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.cal.report(self.obs.as_ref(), &path))
            .map_err(to_py)
    }
    fn summary(&self) -> String {
        self.cal.summary()
    }
    /// (pixels, points) of float64 ranges, as flat float64 buffers (a 1-D beam only).
    fn project_range<'py>(
        &self,
        py: Python<'py>,
        ranges: &[u8],
    ) -> PyResult<(Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let bind::AnyResult::Beam(cal) = &self.cal else {
            return Err(UsageError::new_err(
                "project_range: a 2-D / 3-D scanner result has no single beam (use laser.rotation / laser.translation)",
            ));
        };
        let (mut px, mut pt) = (Vec::new(), Vec::new());
        for r in f64s(ranges) {
            let (a, b) = bind::project_range(cal, r);
            px.extend(a);
            pt.extend(b);
        }
        Ok((bytes_of(py, &px), bytes_of(py, &pt)))
    }
    fn pixel_ray<'py>(&self, py: Python<'py>, pixels: &[u8]) -> Bound<'py, PyBytes> {
        self.points(py, pixels, |c, p| bind::pixel_ray(c, p).to_vec())
    }
    fn undistort_points<'py>(&self, py: Python<'py>, pixels: &[u8]) -> Bound<'py, PyBytes> {
        self.points(py, pixels, |c, p| bind::undistort_point(c, p).to_vec())
    }
    fn distort_points<'py>(&self, py: Python<'py>, pixels: &[u8]) -> Bound<'py, PyBytes> {
        self.points(py, pixels, |c, p| bind::distort_point(c, p).to_vec())
    }
}

/// A JSON value of a Python object (dict, list, tuple, str, int, float, bool, None, and numpy
/// arrays and scalars through `tolist()`), taken as it is: floats keep every bit (no text round
/// trip), and this is 10x faster than `json.dumps` on a 100-view observation dict.
fn value_of(o: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde_json::Value;
    if o.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = o.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(f) = o.cast::<PyFloat>() {
        return Ok(serde_json::Number::from_f64(f.value()).map_or(Value::Null, Value::Number));
    }
    if o.cast::<PyInt>().is_ok() {
        if let Ok(i) = o.extract::<i64>() {
            return Ok(Value::from(i));
        }
        return Ok(Value::from(o.extract::<u64>()?));
    }
    if let Ok(s) = o.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = o.cast::<PyDict>() {
        let mut m = serde_json::Map::new();
        for (k, v) in d.iter() {
            m.insert(k.str()?.to_cow()?.into_owned(), value_of(&v)?);
        }
        return Ok(Value::Object(m));
    }
    if let Ok(l) = o.cast::<PyList>() {
        return l
            .iter()
            .map(|x| value_of(&x))
            .collect::<PyResult<Vec<_>>>()
            .map(Value::Array);
    }
    if let Ok(t) = o.cast::<PyTuple>() {
        return t
            .iter()
            .map(|x| value_of(&x))
            .collect::<PyResult<Vec<_>>>()
            .map(Value::Array);
    }
    if o.hasattr("tolist")? {
        return value_of(&o.call_method0("tolist")?);
    }
    Err(BadInputError::new_err(format!(
        "observations: cannot convert a {} (use dicts, lists, numbers, strings, None or numpy arrays)",
        o.get_type().name()?
    )))
}

/// Calibrate from an observation dict.
#[pyfunction]
fn calibrate_dict(
    py: Python<'_>,
    observations: &Bound<'_, PyAny>,
    flags: &str,
) -> PyResult<(NativeCalibration, Vec<String>)> {
    let input = bind::Input::Json(value_of(observations)?);
    calibrate_input(py, input, flags)
}

/// Calibrate: `source` is "file" (observation file) or "dataset" (folder). Returns the result and
/// the front-end's notes.
#[pyfunction]
fn calibrate(
    py: Python<'_>,
    source: &str,
    input: String,
    flags: &str,
) -> PyResult<(NativeCalibration, Vec<String>)> {
    let input = match source {
        "file" => bind::Input::File(input.into()),
        _ => bind::Input::Dataset(input.into()),
    };
    calibrate_input(py, input, flags)
}

fn calibrate_input(
    py: Python<'_>,
    input: bind::Input,
    flags: &str,
) -> PyResult<(NativeCalibration, Vec<String>)> {
    let flags = bind::CalFlags::from_json(flags).map_err(to_py)?;
    let r = py
        .detach(|| bind::calibrate_any(&input, &flags))
        .map_err(to_py)?;
    Ok(match r {
        bind::Outcome::Beam(r) => (
            NativeCalibration {
                cal: bind::AnyResult::Beam(r.cal),
                obs: Some(r.obs),
                bootstrap: r.bootstrap.as_ref().map(bind::to_json),
            },
            r.notes,
        ),
        bind::Outcome::Scanner(r) => (
            NativeCalibration {
                cal: bind::AnyResult::Scanner(r.cal),
                obs: Some(r.obs),
                bootstrap: r.bootstrap.as_ref().map(bind::to_json),
            },
            r.notes,
        ),
    })
}

/// Detect a dataset folder: (observations JSON, warnings).
#[pyfunction]
fn detect(py: Python<'_>, dataset: PathBuf, flags: &str) -> PyResult<(String, Vec<String>)> {
    let flags = bind::DetectFlags::from_json(flags).map_err(to_py)?;
    py.detach(|| bind::detect(&dataset, &flags)).map_err(to_py)
}

/// Detect the board and spot in one image buffer; a dict of plain values.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn detect_image<'py>(
    py: Python<'py>,
    data: &[u8],
    height: u32,
    width: u32,
    channels: u32,
    bits: u32,
    board: (f64, f64, f64),
    flags: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let flags = bind::DetectFlags::from_json(flags).map_err(to_py)?;
    let img = bind::RawImage {
        data,
        width,
        height,
        channels,
        bits,
    };
    let f = py
        .detach(|| bind::detect_image(&img, [board.0, board.1, board.2], &flags))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    let corners: Option<Vec<f64>> = f.corners.map(|c| c.into_iter().flatten().collect());
    d.set_item("corners", corners.map(|c| bytes_of(py, &c)))?;
    d.set_item("spot", f.spot.map(|s| bytes_of(py, &s.px)))?;
    d.set_item(
        "spot_cov",
        f.spot
            .and_then(|s| s.cov)
            .map(|c| bytes_of(py, &[c[0][0], c[0][1], c[1][0], c[1][1]])),
    )?;
    if let Some(s) = f.spot {
        d.set_item("spot_snr", s.snr)?;
        d.set_item("spot_sigma_px", s.sigma_px)?;
        d.set_item("spot_score", s.score)?;
        d.set_item("spot_saturated", s.saturated)?;
    }
    d.set_item("error", f.error)?;
    d.set_item("attempt", f.attempt)?;
    d.set_item("refined_by", f.refined_by)?;
    d.set_item("unrefined", f.unrefined)?;
    d.set_item("edge_width_px", f.edge_width_px)?;
    d.set_item("oriented_by_colour", f.oriented_by_colour)?;
    d.set_item("notes", f.notes)?;
    Ok(d)
}

/// Decode an image file as the CLI does: (RGB8 bytes, height, width).
#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyBytes>, u32, u32)> {
    let (b, w, h) = py.detach(|| bind::read_image(&path)).map_err(to_py)?;
    Ok((PyBytes::new(py, &b), h, w))
}

/// `lrfcal simulate`: (observations JSON or None with render, truth JSON).
#[pyfunction]
fn simulate(py: Python<'_>, flags: &str) -> PyResult<(Option<String>, String)> {
    let flags = bind::SimFlags::from_json(flags).map_err(to_py)?;
    py.detach(|| bind::simulate(&flags)).map_err(to_py)
}

/// `lrfcal study`: (result JSON, markdown). Runs on a worker thread while this thread waits with
/// the GIL released and checks for signals every 50 ms; on Ctrl-C no further trial starts, the
/// running ones end, and the KeyboardInterrupt is raised.
#[pyfunction]
fn study(py: Python<'_>, flags: &str) -> PyResult<(String, String)> {
    let flags = bind::StudyFlags::from_json(flags).map_err(to_py)?;
    let cfg = bind::study_config(&flags).map_err(to_py)?;
    let out = flags.output.clone();
    interruptible(py, move |stop| bind::study(&cfg, out.as_deref(), stop))
}

/// `study robust` and the scanner study: (the CLI's JSON, its table); Ctrl-C as for `study`
/// (no further trial starts).
#[pyfunction]
fn study_other(py: Python<'_>, flags: &str) -> PyResult<(String, String)> {
    let flags = bind::OtherStudyFlags::from_json(flags).map_err(to_py)?;
    interruptible(py, move |stop| bind::study_other(&flags, stop))
}

/// Run `job` on a worker thread with the GIL released, checking for Ctrl-C every 50 ms: on
/// Ctrl-C the job's stop flag is set, and when it returns (`None`: it stopped early) the
/// KeyboardInterrupt is raised.
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    job: impl FnOnce(&AtomicBool) -> bind::Res<Option<T>> + Send + 'static,
) -> PyResult<T> {
    let stop = Arc::new(AtomicBool::new(false));
    let stop_w = Arc::clone(&stop);
    let (tx, rx) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        // the receiver is gone only when the caller stopped waiting
        let _ = tx.send(job(&stop_w));
    });
    let mut rx = rx;
    let mut interrupt: Option<PyErr> = None;
    loop {
        // the receiver is moved in and out: it is Send but not Sync
        let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
        rx = back;
        match got {
            Ok(r) => {
                let _ = py.detach(|| worker.join());
                if let Some(e) = interrupt {
                    return Err(e);
                }
                return match r {
                    Ok(Some(v)) => Ok(v),
                    Ok(None) => Err(PyKeyboardInterrupt::new_err("study interrupted")),
                    Err(f) => Err(to_py(f)),
                };
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if interrupt.is_none() {
                    if let Err(e) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        interrupt = Some(e);
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let _ = py.detach(|| worker.join());
                return Err(Error::new_err(
                    "the study's worker thread ended without a result",
                ));
            }
        }
    }
}

/// Trials a study of these options runs (checks the options).
#[pyfunction]
fn study_jobs(flags: &str) -> PyResult<usize> {
    let flags = bind::StudyFlags::from_json(flags).map_err(to_py)?;
    Ok(bind::study_jobs(
        &bind::study_config(&flags).map_err(to_py)?,
    ))
}

#[pymodule]
fn _lrfcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", bind::version())?;
    m.add("Error", py.get_type::<Error>())?;
    m.add("BadInputError", py.get_type::<BadInputError>())?;
    m.add("UsageError", py.get_type::<UsageError>())?;
    m.add("CalibrationError", py.get_type::<CalibrationError>())?;
    m.add("UndeterminedError", py.get_type::<UndeterminedError>())?;
    m.add_class::<NativeCalibration>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_dict, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(detect_image, m)?)?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(study_jobs, m)?)?;
    m.add_function(wrap_pyfunction!(study_other, m)?)?;
    Ok(())
}
