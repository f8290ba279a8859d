//! `exocal._exocal`: the Python extension over the exocal library (PyO3, abi3;
//! README "Use from Python"). Nothing here computes: each function converts Python
//! values to the library's types, calls one library entry point and converts back.
//!
//! - `Device.load` → [`exocal_core::device::Device::load`];
//! - `calibrate` → [`exocal_calibrate::calibrate::run::calibrate`] over recordings read by
//!   [`ExoRecording::read`] (a path) or [`ExoRecording::from_columns`] (columns);
//! - `Links` → [`LinksFile`] (its JSON is [`exocal_core::files::json_bytes`], the CLI's bytes);
//! - `track` → [`exocal_track::track_table`] (the four-lane kernel), the GIL
//!   released while it runs;
//! - `view` → [`exocal_view::replay`] and [`exocal_view::page`] (the page of `exocal
//!   view`), the GIL released while the methods are tracked;
//! - `read_c3d` → [`exocal_formats::c3d::C3d::read`].
//!
//! Errors: an I/O error on a named file is `OSError`, anything else about the input is
//! `ValueError`, each with the CLI's message. DataFrames and dicts are turned into
//! columns by the pure-Python layer (`exocal/__init__.py`).

use exocal_calibrate::calibrate::run::{self as cal, CalibrateInputs, WeightsSource};
use exocal_core::device::Device as LibDevice;
use exocal_core::model::Digit;
use exocal_core::Error;
use exocal_formats::c3d::{C3d, C3dError};
use exocal_formats::links::LinksFile;
use exocal_formats::recording::ExoRecording;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The library's error as a Python exception with the CLI's message: `OSError` for files,
/// `RuntimeError` for an internal failure, `ValueError` for bad input.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        Error::Internal(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A JSON value as a Python object (through the `json` module: dicts, lists, floats).
fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// A device description (the device TOML), checked.
#[pyclass(module = "exocal", frozen)]
struct Device {
    inner: LibDevice,
    path: PathBuf,
}

#[pymethods]
impl Device {
    /// Load and check a device description (TOML), e.g. `pipelines/devices/maestro-twin.toml`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Device> {
        Ok(Device { inner: LibDevice::load(&path).map_err(py_err)?, path })
    }

    /// The device's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The digits the device has, in name order.
    #[getter]
    fn digits(&self) -> Vec<String> {
        self.inner.digits.keys().map(|d| d.to_string()).collect()
    }

    /// The exo CSV's sensor columns of a digit in the device's order: `<digit>_<sensor>`,
    /// or the labels of the device file's `[exo_channels]`.
    fn sensor_columns(&self, digit: &str) -> PyResult<Vec<String>> {
        let m = self.inner.digit_named(digit).map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.inner.sensor_labels(m.digit).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The exo CSV's time column (`time_s`, or the `[exo_channels]` time_label).
    #[getter]
    fn time_column(&self) -> String {
        self.inner.time_label().to_string()
    }

    /// The file it was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    fn __repr__(&self) -> String {
        format!("Device({:?}, digits={:?})", self.inner.name, self.digits())
    }
}

/// A links file: the calibrated (or nominal) virtual links per digit, their standard
/// errors, the calibration's diagnostics and its provenance.
#[pyclass(module = "exocal", frozen)]
struct Links {
    inner: LinksFile,
    /// The device the links were checked against (what `track` needs beside them).
    device: LibDevice,
    /// The links' name in messages: the file's path, or where they came from.
    name: PathBuf,
}

#[pymethods]
impl Links {
    /// The device the links are for.
    #[getter]
    fn device(&self) -> String {
        self.inner.device.clone()
    }

    /// Per digit, the virtual links x1, y1, x2, y2, x3, y3[, x4, y4] [mm].
    #[getter]
    fn links(&self) -> BTreeMap<String, Vec<f64>> {
        self.inner.digits.iter().map(|(d, l)| (d.to_string(), l.links_mm.clone())).collect()
    }

    /// Per digit, the segment lengths L1, L2, L3 [mm].
    #[getter]
    fn segments(&self) -> BTreeMap<String, Vec<f64>> {
        self.inner.digits.iter().map(|(d, l)| (d.to_string(), l.segments_mm.to_vec())).collect()
    }

    /// Per digit, the standard errors of the links [mm] (NaN where not identifiable);
    /// absent for links that were not calibrated.
    #[getter]
    fn standard_errors(&self) -> BTreeMap<String, Vec<f64>> {
        self.inner
            .digits
            .iter()
            .filter_map(|(d, l)| {
                Some((d.to_string(), l.calibration.as_ref()?.identifiability.standard_errors_mm.clone()?))
            })
            .collect()
    }

    /// Per digit, everything the calibration recorded beside the links (cost,
    /// iterations, termination, identifiability, weights, prior, checks_failed, …).
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (digit, l) in &self.inner.digits {
            let mut keys = match serde_json::to_value(l) {
                Ok(serde_json::Value::Object(keys)) => keys,
                Ok(other) => return Err(PyRuntimeError::new_err(format!("digit '{digit}': not an object: {other}"))),
                Err(e) => return Err(PyRuntimeError::new_err(format!("digit '{digit}': {e}"))),
            };
            keys.remove("links_mm");
            keys.remove("segments_mm");
            d.set_item(digit.as_str(), json_to_py(py, &serde_json::Value::Object(keys))?)?;
        }
        Ok(d)
    }

    /// What produced the links (tool, hand length, weights file and hash, pipeline,
    /// settings, recordings).
    #[getter]
    fn provenance(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let keys = self.inner.top_level_keys().map_err(|e| PyValueError::new_err(e.to_string()))?;
        json_to_py(py, &serde_json::Value::Object(keys))
    }

    /// The checks that failed, `digit: message` (empty when the links can be trusted).
    #[getter]
    fn checks_failed(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (d, l) in &self.inner.digits {
            out.extend(l.checks_failed().iter().map(|m| format!("{d}: {m}")));
        }
        out
    }

    /// The links file's text, byte for byte what `exocal calibrate` writes.
    fn to_json(&self) -> PyResult<String> {
        let bytes = self.inner.to_json_bytes().map_err(py_err)?;
        String::from_utf8(bytes).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Links from a links file's text, checked against the device.
    #[staticmethod]
    fn from_json(text: &str, device: &Device) -> PyResult<Links> {
        let inner = LinksFile::from_json(text, Path::new("<json>"), &device.inner).map_err(py_err)?;
        Ok(Links { inner, device: device.inner.clone(), name: "<json>".into() })
    }

    /// Read and check a links file.
    #[staticmethod]
    fn load(path: PathBuf, device: &Device) -> PyResult<Links> {
        let inner = LinksFile::load(&path, &device.inner).map_err(py_err)?;
        Ok(Links { inner, device: device.inner.clone(), name: path })
    }

    /// The nominal (uncalibrated) links of every digit of the device.
    #[staticmethod]
    #[pyo3(signature = (device, hand_length_cm=None))]
    fn nominal(device: &Device, hand_length_cm: Option<f64>) -> PyResult<Links> {
        cal::check_hand_length(hand_length_cm).map_err(py_err)?;
        let inner = LinksFile::nominal(&device.inner, hand_length_cm);
        Ok(Links { inner, device: device.inner.clone(), name: "<nominal links>".into() })
    }

    /// Write the links file atomically (the bytes of `to_json`).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(py_err)
    }

    fn __repr__(&self) -> String {
        format!("Links(device={:?}, digits={:?})", self.inner.device, self.inner.digits.keys().collect::<Vec<_>>())
    }
}

/// A recording given as a path, or as `(name, [(column, float64 array), …])`.
fn recording(device: &LibDevice, rec: &Bound<'_, PyAny>) -> PyResult<ExoRecording> {
    if let Ok(path) = rec.extract::<PathBuf>() {
        return ExoRecording::read(&path, device).map_err(py_err);
    }
    let (name, cols): (String, Vec<(String, PyReadonlyArray1<'_, f64>)>) = rec.extract()?;
    let columns: Vec<(String, Vec<f64>)> = cols.into_iter().map(|(c, a)| (c, a.as_array().to_vec())).collect();
    ExoRecording::from_columns(Path::new(&name), &columns, device).map_err(py_err)
}

/// Each digit's weights and where they came from ([`weights`]).
type DigitWeights = (BTreeMap<Digit, Vec<f64>>, Option<WeightsSource>);

/// The weights as a path to a weights file or a dict digit → weights.
fn weights(device: &LibDevice, w: Option<&Bound<'_, PyAny>>) -> PyResult<DigitWeights> {
    let Some(w) = w else { return Ok((BTreeMap::new(), None)) };
    if let Ok(path) = w.extract::<PathBuf>() {
        let map = cal::load_weights(&path, device).map_err(py_err)?;
        return Ok((map, Some(cal::weights_file_source(&path).map_err(py_err)?)));
    }
    let map: BTreeMap<String, Vec<f64>> = w.extract()?;
    // Checked as a weights file is, under the name the provenance gives it.
    let text = serde_json::to_string(&map).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let name = "<weights dict>";
    let mut typed = BTreeMap::new();
    for (digit, v) in map {
        let model = device.digit_named(&digit).map_err(|e| py_err(Error::invalid(name, e)))?;
        exocal_calibrate::calibrate::problem::check_weights(model, &v).map_err(|e| py_err(Error::invalid(name, e)))?;
        typed.insert(model.digit, v);
    }
    Ok((typed, Some(WeightsSource { file: name.into(), sha256: exocal_core::files::sha256_hex(text.as_bytes()) })))
}

/// `exocal.calibrate`'s core: see `exocal/__init__.py`. Returns the links and, when a
/// check failed, the CLI's message about it.
#[pyfunction]
#[pyo3(signature = (device, flat, mcp, weights=None, hand_length_cm=None, pipeline=None))]
fn calibrate_recordings(
    py: Python<'_>,
    device: &Device,
    flat: &Bound<'_, PyAny>,
    mcp: &Bound<'_, PyAny>,
    weights: Option<&Bound<'_, PyAny>>,
    hand_length_cm: Option<f64>,
    pipeline: Option<PathBuf>,
) -> PyResult<(Links, Option<String>, Option<String>)> {
    let dev = &device.inner;
    let settings = cal::load_settings(pipeline.as_deref()).map_err(py_err)?;
    cal::check_hand_length(hand_length_cm).map_err(py_err)?;
    let (w, weights_source) = self::weights(dev, weights)?;
    let flat = recording(dev, flat)?;
    let mcp = recording(dev, mcp)?;
    let inputs = CalibrateInputs {
        device: dev,
        flat: &flat,
        mcp: &mcp,
        weights: &w,
        weights_source,
        hand_length_cm,
        settings: &settings,
        pipeline: pipeline.as_deref(),
    };
    let out = py.detach(|| cal::calibrate(&inputs)).map_err(py_err)?;
    let failed = out.check_error("the returned links").map(|e| e.to_string());
    Ok((Links { inner: out.links, device: dev.clone(), name: "<calibrated links>".into() }, failed, out.notice))
}

/// What [`track_columns`] returns: the output column names, one array per column, the
/// rows in which some linkage did not close, the notice and the policy's warnings.
type TrackColumns<'py> = (Vec<String>, Bound<'py, PyList>, usize, Option<String>, Vec<String>);

/// `exocal.track`'s core: the columns of a recording → the names and values of `exocal
/// track`'s output columns, its notice (ignored columns, untracked digits) and the
/// warnings of the digit policy (links whose checks failed, with `allow_failed_checks`).
/// The digits are chosen as `exocal track` chooses them (`digits` = `--digits`).
#[pyfunction]
#[pyo3(signature = (links, recording, digits=None, allow_failed_checks=false))]
fn track_columns<'py>(
    py: Python<'py>,
    links: &Links,
    recording: &Bound<'py, PyAny>,
    digits: Option<Vec<String>>,
    allow_failed_checks: bool,
) -> PyResult<TrackColumns<'py>> {
    let digits: Option<Vec<Digit>> = digits
        .map(|v| v.iter().map(|d| d.parse::<Digit>()).collect::<Result<_, _>>())
        .transpose()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let rec = self::recording(&links.device, recording)?;
    let policy = exocal_track::DigitPolicy { links_name: &links.name, digits: digits.as_deref(), allow_failed_checks };
    let table = py.detach(|| exocal_track::track_table(&links.device, &links.inner, &rec, &policy)).map_err(py_err)?;
    let arrays = PyList::empty(py);
    for v in table.values {
        arrays.append(v.into_pyarray(py))?;
    }
    Ok((table.columns, arrays, table.rows_not_closed, table.notice, table.warnings))
}

/// A table's name and its named columns of values.
type NamedColumns = (String, Vec<(String, Vec<f64>)>);

/// Columns given as `(name, [(column, float64 array), …])`.
fn columns(rec: &Bound<'_, PyAny>) -> PyResult<NamedColumns> {
    let (name, cols): (String, Vec<(String, PyReadonlyArray1<'_, f64>)>) = rec.extract()?;
    Ok((name, cols.into_iter().map(|(c, a)| (c, a.as_array().to_vec())).collect()))
}

/// `exocal.view`'s core: the replay page (HTML) of a recording with these links and, for
/// `compare`, `nominal` or `adaptive` beside them; `mocap` a mocap table of the BUILD form
/// on the exo clock (exo time = mocap time + `mocap_offset_s`), drawn with the links'
/// segment lengths (docs/formats.md §7, `exocal view`).
#[pyfunction]
#[pyo3(signature = (links, recording, mocap=None, mocap_offset_s=0.0, compare=None, display_hz=exocal_view::DISPLAY_HZ, title=None))]
#[allow(clippy::too_many_arguments)]
fn view_page(
    py: Python<'_>,
    links: &Links,
    recording: &Bound<'_, PyAny>,
    mocap: Option<&Bound<'_, PyAny>>,
    mocap_offset_s: f64,
    compare: Option<Vec<String>>,
    display_hz: f64,
    title: Option<String>,
) -> PyResult<String> {
    use exocal_view::{Method, MethodInput, PageText, Replay};
    let (name, csv) = match recording.extract::<PathBuf>() {
        Ok(path) => (path.clone(), exocal_core::files::read_bytes(&path).map_err(py_err)?),
        Err(_) => {
            let (name, cols) = columns(recording)?;
            (PathBuf::from(name), exocal_view::csv_from_columns(&cols))
        }
    };
    let segments = |d: Digit, m: &exocal_core::model::DigitModel| {
        links.inner.digits.get(&d).map_or(m.nominal_segments, |l| l.segments_mm)
    };
    let mocap = match mocap {
        Some(m) => {
            let (mname, cols) = columns(m)?;
            Some(
                exocal_view::mocap_from_columns(Path::new(&mname), &cols, mocap_offset_s, &links.device, &segments)
                    .map_err(py_err)?,
            )
        }
        None => None,
    };
    let nominal = exocal_view::nominal_links(&links.device, &links.inner);
    let adapt = exocal_core::settings::AdaptSettings::default();
    let nominal_name = PathBuf::from(format!("{} (nominal)", links.device.name));
    let mut methods =
        vec![MethodInput { method: Method::Calibrated, links: &links.inner, links_name: &links.name, adapt: None }];
    for c in compare.unwrap_or_else(|| vec!["nominal".into()]) {
        methods.push(match c.as_str() {
            "nominal" => MethodInput { method: Method::Nominal, links: &nominal, links_name: &nominal_name, adapt: None },
            "adaptive" => MethodInput {
                method: Method::Adaptive,
                links: &links.inner,
                links_name: &links.name,
                adapt: Some((&adapt, 1.0)),
            },
            other => {
                return Err(PyValueError::new_err(format!(
                    "compare: expected 'nominal' or 'adaptive', found '{other}' (even and optimal need the command line's --build)"
                )))
            }
        });
    }
    let report = exocal_core::settings::ReportSettings::default();
    let r = Replay {
        device: &links.device,
        exo_csv: &csv,
        exo_name: &name,
        methods,
        mocap: mocap.as_ref(),
        placement: &report,
        display_hz,
    };
    let data = py.detach(|| exocal_view::replay(&r)).map_err(py_err)?;
    let text = PageText {
        title: title.unwrap_or_else(|| format!("Replay: {}", name.display())),
        subtitle: format!(
            "device {}, {} frames; hand frame H: x distal, y dorsal, z radial (mm)",
            links.device.name,
            data.time_s.len()
        ),
        notes: vec!["Each method's angles and fingertips are exocal track's output for its links.".into()],
    };
    exocal_view::page(&data, &text).map_err(py_err)
}

/// A C3D recording: marker trajectories (mm, NaN in gaps) and analog channels.
#[pyclass(module = "exocal", frozen)]
struct C3dRecording {
    inner: C3d,
}

#[pymethods]
impl C3dRecording {
    /// Marker labels, one per marker (as in the file: may repeat).
    #[getter]
    fn labels(&self) -> Vec<String> {
        self.inner.labels.clone()
    }
    /// Point (marker) frame rate [Hz].
    #[getter]
    fn point_rate_hz(&self) -> f64 {
        self.inner.point_rate_hz
    }
    /// Analog sample rate [Hz] (0 when there are no channels).
    #[getter]
    fn analog_rate_hz(&self) -> f64 {
        self.inner.analog_rate_hz
    }
    /// The first frame's number as the file counts it.
    #[getter]
    fn first_frame(&self) -> u32 {
        self.inner.first_frame
    }
    /// POINT:UNITS as found in the file (points are in mm regardless).
    #[getter]
    fn units(&self) -> String {
        self.inner.units.clone()
    }
    /// Analog channel labels.
    #[getter]
    fn analog_labels(&self) -> Vec<String> {
        self.inner.analog_labels.clone()
    }
    /// Points as a frames × markers × 3 float64 array [mm], NaN in gaps.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (f, m) = (self.inner.frames, self.inner.labels.len());
        let flat: Vec<f64> = self.inner.points.iter().flat_map(|p| p.unwrap_or([f64::NAN; 3])).collect();
        flat.into_pyarray(py).reshape([f, m, 3])
    }
    /// Analog samples as a channels × samples float64 array (scaled to the channels' units).
    #[getter]
    fn analog<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.analog.first().map_or(0, Vec::len);
        let flat: Vec<f64> = self.inner.analog.iter().flatten().copied().collect();
        flat.into_pyarray(py).reshape([self.inner.analog.len(), n])
    }
    /// Frame times [s] from the first frame (frame index / point rate).
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let r = self.inner.point_rate_hz;
        (0..self.inner.frames).map(|i| i as f64 / r).collect::<Vec<_>>().into_pyarray(py)
    }
    /// Markers as a pandas DataFrame: a row per frame (index time_s), columns (marker, axis) [mm], NaN in gaps.
    fn to_pandas(slf: &Bound<'_, Self>) -> PyResult<Py<PyAny>> {
        Ok(slf.py().import("exocal")?.getattr("_c3d_to_pandas")?.call1((slf,))?.unbind())
    }
    /// Analog channels as a pandas DataFrame: a row per analog sample, a column per channel.
    fn analog_to_pandas(slf: &Bound<'_, Self>) -> PyResult<Py<PyAny>> {
        Ok(slf.py().import("exocal")?.getattr("_c3d_analog_to_pandas")?.call1((slf,))?.unbind())
    }
    fn __repr__(&self) -> String {
        format!(
            "C3dRecording({} frames × {} markers at {} Hz, {} analog channels)",
            self.inner.frames,
            self.inner.labels.len(),
            self.inner.point_rate_hz,
            self.inner.analog_labels.len()
        )
    }
}

/// Read a C3D file (Intel, DEC or MIPS; integer or float).
#[pyfunction]
fn read_c3d(path: PathBuf) -> PyResult<C3dRecording> {
    match C3d::read(&path) {
        Ok(inner) => Ok(C3dRecording { inner }),
        Err(e @ C3dError::Io { .. }) => Err(PyOSError::new_err(e.to_string())),
        Err(e) => Err(PyValueError::new_err(e.to_string())),
    }
}

/// The library's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _exocal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Device>()?;
    m.add_class::<Links>()?;
    m.add_class::<C3dRecording>()?;
    m.add_function(wrap_pyfunction!(calibrate_recordings, m)?)?;
    m.add_function(wrap_pyfunction!(track_columns, m)?)?;
    m.add_function(wrap_pyfunction!(view_page, m)?)?;
    m.add_function(wrap_pyfunction!(read_c3d, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
