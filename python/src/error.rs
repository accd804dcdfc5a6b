//! Errors as Python sees them: `facefuse.Error`, and its two subclasses that are also
//! `ValueError` (bad input) and `FileNotFoundError` (a path that is not there). The classes are
//! defined in Python (`facefuse/__init__.py`) and handed to this module when it is imported, so
//! that one class can have both bases.

use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// The error classes `facefuse.Error`, `InputError` and `NotFoundError`.
static CLASSES: PyOnceLock<[Py<PyType>; 3]> = PyOnceLock::new();

/// What went wrong, as the Python class says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The call's arguments: an array's dtype or shape, an unknown name, a number out of range.
    Input,
    /// A path that is not there.
    NotFound,
    /// Anything else facefuse refuses (no face found, a damaged file, a face turned too far).
    Other,
}

/// Registers the Python classes (called once by `facefuse/__init__.py`).
#[pyfunction]
pub fn _set_error_classes(
    py: Python<'_>,
    error: Py<PyType>,
    input: Py<PyType>,
    not_found: Py<PyType>,
) {
    let _ = CLASSES.set(py, [error, input, not_found]);
}

/// The exception of `kind` with `message`, of facefuse's own classes where they are
/// registered, else of the builtin class it derives from.
pub fn raise(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| match CLASSES.get(py) {
        Some(classes) => {
            let class = match kind {
                Kind::Other => &classes[0],
                Kind::Input => &classes[1],
                Kind::NotFound => &classes[2],
            };
            match class.bind(py).call1((message.clone(),)) {
                Ok(instance) => PyErr::from_value(instance),
                Err(e) => e,
            }
        }
        None => match kind {
            Kind::Input => PyValueError::new_err(message),
            Kind::NotFound => PyFileNotFoundError::new_err(message),
            Kind::Other => PyRuntimeError::new_err(message),
        },
    })
}

/// An input problem.
pub fn input(message: impl Into<String>) -> PyErr {
    raise(Kind::Input, message)
}

/// A library error, with its causes on one line as the CLI prints them (a cause that the
/// message already quotes is left out).
pub fn other(e: &(dyn std::error::Error + 'static)) -> PyErr {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let c_text = c.to_string();
        if !text.contains(&c_text) {
            text = format!("{text}: {c_text}");
        }
        cause = c.source();
    }
    raise(Kind::Other, text)
}

/// Refuses a path that does not exist, naming what it was meant to be (`what`).
pub fn must_exist(what: &str, path: &std::path::Path) -> PyResult<()> {
    if path.exists() {
        Ok(())
    } else {
        Err(raise(Kind::NotFound, format!("{what} {}: no such file or folder", path.display())))
    }
}
