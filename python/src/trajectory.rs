//! A run's samples as NumPy arrays, one per column group of trajectory.csv.

use flexloop_node::Sample;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Reads one array field of a sample.
type Field = fn(&Sample) -> &[f64];

/// An (n, width) float array of one field of every sample.
fn rows<'py>(
    py: Python<'py>,
    samples: &[Sample],
    width: usize,
    field: Field,
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = samples
        .iter()
        .flat_map(|s| field(s)[..width].iter().copied())
        .collect();
    let a = Array2::from_shape_vec((samples.len(), width), flat)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The dict simulate() returns: keys as trajectory.csv's column prefixes.
pub fn to_dict<'py>(py: Python<'py>, samples: &[Sample]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = samples.first().map_or(0, |s| s.n_flex);
    let col = |f: fn(&Sample) -> f64| PyArray1::from_vec(py, samples.iter().map(f).collect());
    d.set_item("t_s", col(|s| s.t))?;
    let groups: [(&str, Field); 11] = [
        ("q", |s| &s.q),
        ("qd", |s| &s.qd),
        ("tip", |s| &s.tip),
        ("tip_vel", |s| &s.tip_vel),
        ("tip_des", |s| &s.tip_des),
        ("tip_vel_des", |s| &s.tip_vel_des),
        ("q_des", |s| &s.q_des),
        ("qd_des", |s| &s.qd_des),
        ("torque", |s| &s.torque),
        ("qf", |s| &s.qf),
        ("qfd", |s| &s.qfd),
    ];
    for (name, field) in groups {
        let width = if name.starts_with("qf") { n } else { 3 };
        d.set_item(name, rows(py, samples, width, field)?)?;
    }
    let small = |f: fn(&Sample) -> u8| PyArray1::from_vec(py, samples.iter().map(f).collect());
    d.set_item("stage", small(|s| s.stage))?;
    d.set_item("plant_mode", small(|s| s.plant_mode))?;
    d.set_item("link2_tip_v", col(|s| s.link2_tip_v))?;
    d.set_item("link2_tip_v_rate", col(|s| s.link2_tip_v_rate))?;
    d.set_item("link3_tip_slope", col(|s| s.link3_tip_slope))?;
    d.set_item("link3_tip_slope_rate", col(|s| s.link3_tip_slope_rate))?;
    Ok(d)
}
