//! What `simulate(scenario)` accepts, turned into a [`Scenario`]: a dict
//! (the TOML structure), TOML text, a file path or a built-in case's name.

use crate::to_py_err;
use flexloop::BadInput;
use flexloop::scenario::Scenario;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

/// The scenario `obj` names. A str is TOML text if it holds a newline, a
/// path if it ends in ".toml" or holds a path separator, else a preset
/// name; errors are the CLI's (`--scenario`, `--case`).
pub fn scenario(obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    let bad = |e| to_py_err(BadInput::wrap(e));
    if let Ok(dict) = obj.cast::<PyDict>() {
        return pythonize::depythonize::<Scenario>(dict.as_any()).map_err(|e| {
            // serde's message names no key; read through TOML, the error
            // names it as for a file (`plant.integrator`: ...).
            let keyed = pythonize::depythonize::<toml::Table>(dict.as_any())
                .ok()
                .and_then(|table| Scenario::from_structure(&table, "scenario dict").err());
            PyValueError::new_err(match keyed {
                Some(k) => format!("{k:#}"),
                None => format!("scenario dict: {e}"),
            })
        });
    }
    if let Ok(text) = obj.cast::<PyString>() {
        // An owned copy: abi3 before Python 3.10 cannot borrow the UTF-8.
        let text: String = text.extract()?;
        let text = text.as_str();
        return if text.contains('\n') {
            Scenario::from_toml(text, "scenario text").map_err(bad)
        } else if text.ends_with(".toml") || text.contains(std::path::MAIN_SEPARATOR) {
            Scenario::from_file(Path::new(text)).map_err(bad)
        } else {
            Scenario::preset(text).map_err(bad)
        };
    }
    if let Ok(path) = obj.extract::<PathBuf>() {
        return Scenario::from_file(&path).map_err(bad);
    }
    Err(PyTypeError::new_err(format!(
        "scenario must be a dict, a str or a path, got {}",
        obj.get_type().name()?
    )))
}
