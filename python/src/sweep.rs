//! Sweep points from Python (`flexloop::sweep`): the grid of `flexloop
//! sweep` as a list of independent points, one point's run, and the rows of
//! its points.csv, so that a Dask cluster (python/examples/dask_sweep.py)
//! computes the same sweep, point for point.

use crate::{scenario_arg, to_py_err};
use flexloop::BadInput;
use flexloop::sweep::{Axis, Compensator, Grid, Point, PointResult, run_point};
use pyo3::prelude::*;
use pyo3::types::{PyAny, PyList};

/// sweep_point(scenario, mass_scale, stiffness_scale, compensator) -> dict
///
/// One point of a sweep: `scenario` (as simulate() takes it) with the
/// computed model's mass and stiffness scaled and the robust compensator
/// on or off, simulated to its end or to divergence, and the section 3.1
/// analysis of that model. The dict has the columns of `flexloop sweep`'s
/// points.csv (SWEEP_COLUMNS) as keys; "diverged_at_s" is None for a
/// bounded run. Divergence is a result; a point whose scenario does not
/// build raises ValueError.
#[pyfunction]
pub fn sweep_point<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    mass_scale: f64,
    stiffness_scale: f64,
    compensator: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let base = scenario_arg::scenario(scenario)?;
    let point = Point {
        mass_scale,
        stiffness_scale,
        compensator,
    };
    // Refused as `flexloop sweep` refuses a point, before anything runs.
    point.scenario(&base).to_config().map_err(|e| {
        to_py_err(BadInput::wrap(e.context(format!(
            "the point mass x{mass_scale}, stiffness x{stiffness_scale}"
        ))))
    })?;
    let r = py.detach(|| run_point(&base, &point)).map_err(to_py_err)?;
    Ok(pythonize::pythonize(py, &r)?)
}

/// sweep_grid(mass="0.3:1.7:29", stiffness="0.5:1.5:21", compensator="both") -> list
///
/// The points of `flexloop sweep --mass M --stiffness S --compensator C`,
/// in its order, as (mass_scale, stiffness_scale, compensator) tuples:
/// the same floats, bit for bit. Bad ranges raise ValueError with the
/// CLI's message.
#[pyfunction]
#[pyo3(signature = (mass = "0.3:1.7:29", stiffness = "0.5:1.5:21", compensator = "both"))]
pub fn sweep_grid<'py>(
    py: Python<'py>,
    mass: &str,
    stiffness: &str,
    compensator: &str,
) -> PyResult<Bound<'py, PyList>> {
    let bad = |e: anyhow::Error, flag: &'static str| to_py_err(BadInput::wrap(e.context(flag)));
    let grid = Grid {
        mass: mass.parse::<Axis>().map_err(|e| bad(e, "--mass"))?,
        stiffness: stiffness
            .parse::<Axis>()
            .map_err(|e| bad(e, "--stiffness"))?,
        compensator: compensator
            .parse::<Compensator>()
            .map_err(|e| bad(e, "--compensator"))?,
    };
    grid.validate().map_err(|e| to_py_err(BadInput::wrap(e)))?;
    let points = grid
        .points()
        .into_iter()
        .map(|p| (p.mass_scale, p.stiffness_scale, p.compensator));
    PyList::new(py, points)
}

/// sweep_csv(results) -> str
///
/// points.csv as `flexloop sweep` writes it (header and one line per
/// result, the same text for the same values), for a list of the dicts
/// sweep_point() returns.
#[pyfunction]
pub fn sweep_csv(results: &Bound<'_, PyList>) -> PyResult<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let io = |e: csv::Error| pyo3::exceptions::PyRuntimeError::new_err(e.to_string());
    for r in results.iter() {
        let r: PointResult = pythonize::depythonize(&r)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("a sweep result: {e}")))?;
        w.serialize(r).map_err(io)?;
    }
    if results.is_empty() {
        w.write_record(flexloop::sweep::COLUMNS).map_err(io)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}
