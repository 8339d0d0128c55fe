//! The `flexloop` Python module: the offline simulation (and its
//! summary.json), the paper's
//! section 3.1 analysis, the built-in cases and single sweep points
//! (`flexloop sweep`'s grid as independent points), for notebooks and for
//! Dask (docs/python.md).
//!
//! Every function releases the GIL while it computes (`Python::detach`),
//! so that Python threads, a Dask worker's among them, can run simulations
//! side by side. Bad input raises `ValueError` with the one-line message the CLI
//! prints after `error: `; a failure while running raises `RuntimeError`
//! (the CLI's exit codes 2 and 1).
//!
//! ```python
//! import flexloop
//! run = flexloop.simulate("paper-case3")
//! run["tip"].shape            # (3000, 3)
//! ```

mod scenario_arg;
mod sweep;
mod trajectory;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The Python exception for a flexloop error: `ValueError` for bad input,
/// `RuntimeError` otherwise, with the CLI's one-line message.
fn to_py_err(e: anyhow::Error) -> PyErr {
    let message = format!("{e:#}");
    if flexloop::exit_code(&e) == 2 {
        PyValueError::new_err(message)
    } else {
        PyRuntimeError::new_err(message)
    }
}

/// simulate(scenario) -> dict[str, numpy.ndarray]
///
/// Runs a scenario offline, as `flexloop sim` does, and returns its
/// trajectory: one row per control period, the columns of trajectory.csv
/// grouped by name ("t_s", "q", "qd", "qf", "qfd", "tip", "tip_vel",
/// "tip_des", "tip_vel_des", "q_des", "qd_des", "torque", "stage",
/// "plant_mode") plus the deflections of paper Fig. 4.
///
/// `scenario` is a dict with the TOML file's structure, or a str: TOML
/// text if it has a newline, a file path if it ends in ".toml" or holds a
/// "/", else a built-in case's name; or an os.PathLike (a file path).
#[pyfunction]
fn simulate<'py>(py: Python<'py>, scenario: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let (_, out) = run_offline(py, scenario)?;
    trajectory::to_dict(py, &out.samples)
}

/// simulate_with_summary(scenario) -> tuple[dict[str, numpy.ndarray], dict]
///
/// As simulate(), and also the run's summary: the dict that `flexloop sim`
/// writes as summary.json (the same keys and values; built by the same
/// function, `flexloop::summary::offline`).
#[pyfunction]
fn simulate_with_summary<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>)> {
    let (s, out) = run_offline(py, scenario)?;
    let summary = flexloop::summary::offline_kept(&s, &out).map_err(to_py_err)?;
    Ok((
        trajectory::to_dict(py, &out.samples)?,
        pythonize::pythonize(py, &summary)?,
    ))
}

/// The scenario `scenario` names, run offline with the GIL released.
fn run_offline<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<(flexloop::scenario::Scenario, flexloop::sim::SimOutput)> {
    let s = scenario_arg::scenario(scenario)?;
    let cfg = s
        .to_config()
        .map_err(|e| to_py_err(flexloop::BadInput::wrap(e)))?;
    let out = py
        .detach(|| flexloop::sim::simulate(&cfg, &mut |_| {}))
        .map_err(to_py_err)?;
    Ok((s, out))
}

/// analyze(mass_scale=1.0, stiffness_scale=1.25, elements=2, samples=201) -> dict
///
/// The paper's section 3.1 along the built-in cases' helix for a computed
/// model with these scales: the same dict as `flexloop analyze --json`
/// (min_lambda_closed_loop, at_t_s, positive_definite_along_path, the
/// samples along the path, ...).
#[pyfunction]
#[pyo3(signature = (mass_scale = 1.0, stiffness_scale = 1.25, elements = 2, samples = 201))]
fn analyze<'py>(
    py: Python<'py>,
    mass_scale: f64,
    stiffness_scale: f64,
    elements: usize,
    samples: usize,
) -> PyResult<Bound<'py, PyAny>> {
    flexloop::analysis::check_inputs(mass_scale, stiffness_scale, elements, samples)
        .map_err(to_py_err)?;
    let a = py
        .detach(|| flexloop::analysis::section_3_1(mass_scale, stiffness_scale, elements, samples))
        .map_err(to_py_err)?;
    Ok(pythonize::pythonize(py, &a)?)
}

/// presets() -> list[str]
///
/// The names of the built-in cases (the paper's three and the default,
/// paper case 3 on a finer plant), in order.
#[pyfunction]
fn presets<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    PyList::new(
        py,
        flexloop::scenario::PRESETS.iter().map(|(name, _)| *name),
    )
}

/// preset(name) -> dict
///
/// A built-in case as a scenario dict (every key filled in), to change and
/// pass to simulate().
#[pyfunction]
fn preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let s = flexloop::scenario::Scenario::preset(name)
        .map_err(|e| to_py_err(flexloop::BadInput::wrap(e)))?;
    Ok(pythonize::pythonize(py, &s)?)
}

/// The module: its functions, DEFAULT_CASE and SWEEP_COLUMNS.
#[pymodule(name = "flexloop")]
fn flexloop_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_with_summary, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_point, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_grid, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_csv, m)?)?;
    m.add("SWEEP_COLUMNS", flexloop::sweep::COLUMNS.to_vec())?;
    m.add("DEFAULT_CASE", flexloop::scenario::DEFAULT_CASE)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
