//! `yawguard._yawguard`, the compiled half of the Python package `yawguard` (python/yawguard/
//! is the other): the RL environments of `learn::rl` stepped in parallel in Rust
//! ([`env::EnvCore`]), policies of `control::policy` and parameter files of
//! `dynamics::param_file` ([`policy`]). Built with maturin (python/pyproject.toml).

mod env;
mod policy;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _yawguard(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::EnvCore>()?;
    m.add_class::<policy::PyPolicy>()?;
    m.add_class::<policy::PyParameterSet>()?;
    m.add_function(wrap_pyfunction!(policy::export_policy, m)?)?;
    m.add_function(wrap_pyfunction!(policy::load_params, m)?)?;
    m.add("OBS_DIM", control::policy::OBS_DIM)?;
    m.add("ACT_DIM", control::policy::ACT_DIM)?;
    Ok(())
}
