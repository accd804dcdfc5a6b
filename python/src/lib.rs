//! `facefuse._facefuse`: the facefuse library as a Python extension module, behind the Python
//! package `facefuse` (python/facefuse/), which gives it its public API. Nothing is computed
//! here that the library does not compute for the CLI: photos and landmarks cross as numpy
//! arrays, plans are built by the library's planner and frames drawn by its renderers.

mod convert;
mod engine;
mod error;

use pyo3::prelude::*;

/// A photo read with facefuse's image reader (PNG or JPEG, within its size limits): an
/// H×W×3 `uint8` array, or H×W×4 where a pixel is not opaque.
#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyAny>> {
    Ok(convert::read(&path)?.into_python(py))
}

#[pymodule]
fn _facefuse(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<engine::Synthesizer>()?;
    m.add_class::<engine::Plan>()?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(engine::_timeline_frames, m)?)?;
    m.add_function(wrap_pyfunction!(error::_set_error_classes, m)?)?;
    let names: Vec<&str> =
        facefuse::expression::Expression::EVERY.iter().map(|e| e.name()).collect();
    m.add("EXPRESSIONS", names)?;
    let methods: Vec<&str> = facefuse::plan::Method::EVERY.iter().map(|e| e.name()).collect();
    m.add("METHODS", methods)?;
    Ok(())
}
