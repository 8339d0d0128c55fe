//! A run's samples as NumPy arrays, one per field the record's list gives
//! to Python ([`flexloop_msgs::FIELDS`]), keyed as trajectory.csv's column
//! prefixes: floats 1-D, codes `uint8`, arrays (n, width).

use flexloop_msgs::record::View;
use flexloop_msgs::{FIELDS, Kind};
use flexloop_node::PeriodRecord;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The dict simulate() returns: keys as trajectory.csv's column prefixes.
pub fn to_dict<'py>(py: Python<'py>, samples: &[PeriodRecord]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = samples.first().map_or(0, PeriodRecord::n_flex);
    for f in FIELDS.iter().filter(|f| f.outputs.python) {
        let views = samples.iter().map(|s| f.view(s));
        let array = match f.kind {
            Kind::Num => {
                let v = views.map(|v| if let View::F64(x) = v { x } else { f64::NAN });
                PyArray1::from_vec(py, v.collect()).into_any()
            }
            Kind::Int | Kind::Code | Kind::Flag => {
                let code = |v| match v {
                    View::U32(x) => u8::try_from(x).unwrap_or(u8::MAX),
                    View::U64(x) => u8::try_from(x).unwrap_or(u8::MAX),
                    _ => u8::MAX,
                };
                PyArray1::from_vec(py, views.map(code).collect()).into_any()
            }
            Kind::Joints | Kind::Axes | Kind::Flex => {
                let width = if f.kind == Kind::Flex { n } else { 3 };
                let flat: Vec<f64> = samples
                    .iter()
                    .flat_map(|s| match f.view(s) {
                        View::F64s(v) => v[..width].to_vec(),
                        _ => vec![f64::NAN; width],
                    })
                    .collect();
                Array2::from_shape_vec((samples.len(), width), flat)
                    .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?
                    .into_pyarray(py)
                    .into_any()
            }
        };
        d.set_item(f.column, array)?;
    }
    Ok(d)
}
