//! Policies and parameter files from Python: `control::policy` (the inference the policy FMU
//! and the trainer run) and `dynamics::param_file` (the parameter-set format), no second
//! implementation of either.

use std::path::PathBuf;

use control::policy::{Activation, Dense, Mlp, Policy, ACT_DIM, OBS_DIM};
use dynamics::{ParameterSet, PARAM_INFO};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// One layer as numpy arrays: weight (outputs, inputs) and bias (outputs,).
type Layer<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An exported brake policy (policy.json + its .safetensors), evaluated by
/// `control::policy::Policy::act`: the numbers of the policy FMU and of `yawguard train`.
#[pyclass(name = "Policy", module = "yawguard._yawguard", frozen)]
pub struct PyPolicy {
    p: Policy,
}

#[pymethods]
impl PyPolicy {
    /// Reads a policy from its policy.json (the weights file beside it); every size, name
    /// and value is checked.
    #[new]
    fn new(path: PathBuf) -> PyResult<PyPolicy> {
        Ok(PyPolicy {
            p: Policy::load(&path).map_err(err)?,
        })
    }

    /// The deterministic pressures [bar] for observations in `OBSERVATION` order: shape (15,)
    /// gives (4,), shape (M, 15) gives (M, 4).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let shape = obs.shape().to_vec();
        let data: Vec<f64> = obs.as_array().iter().copied().collect();
        let p = &self.p;
        match shape.as_slice() {
            [OBS_DIM] => {
                let o: [f64; OBS_DIM] = std::array::from_fn(|i| data[i]);
                Ok(PyArray1::from_slice(py, &p.act(&o)).into_any())
            }
            [m, OBS_DIM] => {
                let m = *m;
                let out: Vec<f64> = py.detach(|| {
                    data.par_chunks(OBS_DIM)
                        .with_min_len(256)
                        .map_init(
                            || p.scratch(),
                            |s, c| {
                                let o: [f64; OBS_DIM] = std::array::from_fn(|i| c[i]);
                                p.act_with(&o, s)
                            },
                        )
                        .flatten_iter()
                        .collect()
                });
                Ok(PyArray1::from_vec(py, out)
                    .reshape([m, ACT_DIM])?
                    .into_any())
            }
            _ => Err(PyValueError::new_err(format!(
                "observations of shape {shape:?}; expected ({OBS_DIM},) or (M, {OBS_DIM})"
            ))),
        }
    }

    /// The vehicle the policy was trained for.
    #[getter]
    fn vehicle(&self) -> String {
        self.p.vehicle.clone()
    }

    /// How often the policy acts [s].
    #[getter]
    fn decision_period(&self) -> f64 {
        self.p.decision_period
    }

    /// Layer sizes, input first.
    #[getter]
    fn layers(&self) -> Vec<usize> {
        self.p.mlp.sizes()
    }

    /// Activation of the hidden layers ("tanh" or "relu").
    #[getter]
    fn activation(&self) -> &'static str {
        match self.p.mlp.activation {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
        }
    }

    /// Observation means, standard deviations and clip; action ranges (low, high) [bar].
    fn normalisation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("obs_mean", PyArray1::from_slice(py, &self.p.obs_mean))?;
        d.set_item("obs_std", PyArray1::from_slice(py, &self.p.obs_std))?;
        d.set_item("obs_clip", self.p.obs_clip)?;
        d.set_item("low", PyArray1::from_slice(py, &self.p.low))?;
        d.set_item("high", PyArray1::from_slice(py, &self.p.high))?;
        Ok(d)
    }

    /// The layers as a list of (weight (outputs, inputs), bias (outputs,)) arrays.
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Vec<Layer<'py>>> {
        self.p
            .mlp
            .layers
            .iter()
            .map(|l| {
                Ok((
                    PyArray1::from_slice(py, &l.weight).reshape([l.outputs, l.inputs])?,
                    PyArray1::from_slice(py, &l.bias),
                ))
            })
            .collect()
    }

    /// The training record of policy.json, as JSON text.
    fn training_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.p.training).map_err(err)
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy(layers={:?}, activation={}, vehicle={:?}, decision_period={})",
            self.p.mlp.sizes(),
            self.activation(),
            self.p.vehicle,
            self.p.decision_period
        )
    }
}

fn array<const N: usize>(name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<[f64; N]> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    v.try_into()
        .map_err(|v: Vec<f64>| err(format!("{name}: {} values; expected {N}", v.len())))
}

/// Writes the policy file pair `<dir>/<stem>.json` + `<dir>/<stem>.safetensors` (the format
/// the policy FMU reads) from numpy weights; returns the path of the .json. See
/// `yawguard.export_policy` for the arguments.
#[pyfunction]
#[pyo3(signature = (dir, layers, activation, obs_mean, obs_std, obs_clip, low, high, vehicle, decision_period, training_json=None, stem="policy"))]
#[allow(clippy::too_many_arguments)]
pub fn export_policy(
    dir: PathBuf,
    layers: Vec<(PyReadonlyArray2<'_, f64>, PyReadonlyArray1<'_, f64>)>,
    activation: &str,
    obs_mean: PyReadonlyArray1<'_, f64>,
    obs_std: PyReadonlyArray1<'_, f64>,
    obs_clip: f64,
    low: PyReadonlyArray1<'_, f64>,
    high: PyReadonlyArray1<'_, f64>,
    vehicle: String,
    decision_period: f64,
    training_json: Option<&str>,
    stem: &str,
) -> PyResult<PathBuf> {
    let activation = match activation {
        "tanh" => Activation::Tanh,
        "relu" => Activation::Relu,
        a => return Err(err(format!("activation '{a}': expected 'tanh' or 'relu'"))),
    };
    let dense = layers
        .iter()
        .enumerate()
        .map(|(i, (w, b))| {
            let s = w.shape();
            let (outputs, inputs) = (s[0], s[1]);
            if b.len() != outputs {
                return Err(err(format!(
                    "layer {i}: weight of shape ({outputs}, {inputs}) but {} biases",
                    b.len()
                )));
            }
            Ok(Dense {
                inputs,
                outputs,
                weight: w.as_array().iter().copied().collect(),
                bias: b.as_array().iter().copied().collect(),
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let mut p = Policy::new(
        Mlp {
            layers: dense,
            activation,
        },
        array::<OBS_DIM>("obs_mean", &obs_mean)?,
        array::<OBS_DIM>("obs_std", &obs_std)?,
        obs_clip,
        array::<ACT_DIM>("low", &low)?,
        array::<ACT_DIM>("high", &high)?,
        vehicle,
        decision_period,
    )
    .map_err(err)?;
    if let Some(t) = training_json {
        p.training = serde_json::from_str(t).map_err(|e| err(format!("training: {e}")))?;
    }
    std::fs::create_dir_all(&dir).map_err(|e| err(format!("{}: {e}", dir.display())))?;
    p.save(&dir, stem).map_err(err)
}

/// A Vehicle7 parameter set read from a parameter file (`dynamics::param_file`).
#[pyclass(name = "ParameterSet", module = "yawguard._yawguard", frozen)]
pub struct PyParameterSet {
    set: ParameterSet,
}

#[pymethods]
impl PyParameterSet {
    /// The vehicle the values belong to.
    #[getter]
    fn vehicle(&self) -> String {
        self.set.vehicle.clone()
    }

    /// Every parameter name, in the parameter table's order.
    #[getter]
    fn names(&self) -> Vec<&'static str> {
        PARAM_INFO.iter().map(|p| p.name).collect()
    }

    /// The frozen parameters (the calibration's freeze mask).
    #[getter]
    fn frozen(&self) -> Vec<&'static str> {
        PARAM_INFO
            .iter()
            .enumerate()
            .filter(|(i, _)| self.set.is_frozen(*i))
            .map(|(_, p)| p.name)
            .collect()
    }

    /// name -> value (SI / FMI units).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (i, p) in PARAM_INFO.iter().enumerate() {
            d.set_item(p.name, self.set.params().v[i])?;
        }
        Ok(d)
    }

    /// name -> (group, unit, default, min, max, description).
    #[staticmethod]
    fn info<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for p in PARAM_INFO.iter() {
            d.set_item(
                p.name,
                (
                    p.group.as_str(),
                    p.unit,
                    p.default,
                    p.min,
                    p.max,
                    p.description,
                ),
            )?;
        }
        Ok(d)
    }

    /// The parameter file text of this set.
    fn to_toml(&self) -> String {
        self.set.to_toml_string()
    }

    fn __getitem__(&self, name: &str) -> PyResult<f64> {
        self.set
            .get_by_name(name)
            .map_err(|e| pyo3::exceptions::PyKeyError::new_err(e.to_string()))
    }

    fn __contains__(&self, name: &str) -> bool {
        self.set.get_by_name(name).is_ok()
    }

    fn __len__(&self) -> usize {
        PARAM_INFO.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "ParameterSet(vehicle={:?}, {} parameters, {} frozen)",
            self.set.vehicle,
            PARAM_INFO.len(),
            self.frozen().len()
        )
    }
}

/// Reads a Vehicle7 parameter file (TOML, `dynamics::param_file`): unknown names, values out
/// of bounds and a wrong format version are errors naming the parameter.
#[pyfunction]
pub fn load_params(path: PathBuf) -> PyResult<PyParameterSet> {
    Ok(PyParameterSet {
        set: ParameterSet::load(&path).map_err(err)?,
    })
}
