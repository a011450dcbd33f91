//! The actuator learners ([`fastslow_learn::learner_by_name`]) and the multi-step predictive
//! evaluation ([`fastslow_learn::evaluate_sequence`]).
//!
//! A robot model crosses this boundary as `(v, omega)`, each `(w, w_cov, noise_var)` with `w` a
//! 2-list and `w_cov` a 2×2 nested list.

use std::sync::Mutex;

use fastslow_dynamics::{ActuatorModel, RobotModel};
use fastslow_learn::{ActuatorLearner, ActuatorSample, Axis, Block, ModelQuery, learner_by_name};
use nalgebra::{Matrix2, Vector2};
use pyo3::prelude::*;

use crate::{config, detached, err};

/// One actuator's model: `(w, w_cov, noise_var)`.
pub type ActuatorTuple = ([f64; 2], [[f64; 2]; 2], f64);
/// Both actuators: `(v, omega)`.
pub type ModelTuple = (ActuatorTuple, ActuatorTuple);

fn actuator_tuple(m: &ActuatorModel) -> ActuatorTuple {
    let c = &m.w_cov;
    (
        [m.w[0], m.w[1]],
        [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]],
        m.noise_var,
    )
}

/// The tuple form of a robot model.
pub fn model_tuple(m: &RobotModel) -> ModelTuple {
    (actuator_tuple(&m.v), actuator_tuple(&m.omega))
}

fn actuator_model(t: &ActuatorTuple, name: &str) -> Result<ActuatorModel, String> {
    let (w, c, nv) = t;
    let m = ActuatorModel {
        w: Vector2::new(w[0], w[1]),
        w_cov: Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]),
        noise_var: *nv,
    };
    if !m.is_valid() {
        return Err(format!(
            "model of `{name}`: weights, covariance and noise variance must be finite, the \
             covariance symmetric positive semi-definite and the noise variance non-negative"
        ));
    }
    Ok(m)
}

/// A checked robot model from its tuple form.
///
/// # Errors
/// Non-finite values, a covariance that is not symmetric PSD, a negative noise variance.
pub fn robot_model(t: &ModelTuple) -> Result<RobotModel, String> {
    Ok(RobotModel {
        v: actuator_model(&t.0, "v")?,
        omega: actuator_model(&t.1, "omega")?,
    })
}

/// An actuator learner by name. Low-level: use `fastslow.Learner`.
#[pyclass(name = "Learner", module = "fastslow._fastslow", frozen)]
pub struct PyLearner {
    name: String,
    inner: Mutex<Box<dyn ActuatorLearner>>,
}

impl PyLearner {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut dyn ActuatorLearner) -> Result<T, String> + Send,
    ) -> PyResult<T> {
        let mut g = crate::try_lock(&self.inner, "learner")?;
        let l: &mut dyn ActuatorLearner = g.as_mut();
        detached(py, move || f(l))
    }
}

#[pymethods]
impl PyLearner {
    /// A learner `name` with the configuration given as JSON text.
    #[new]
    fn py_new(name: String, config_json: &str) -> PyResult<Self> {
        let l = crate::guard(|| {
            let cfg = config::learner_config(config_json)?;
            learner_by_name(&name, &cfg).map_err(|e| e.to_string())
        })
        .map_err(err)?;
        Ok(Self {
            name,
            inner: Mutex::new(l),
        })
    }

    /// The learner's name.
    #[getter]
    fn name(&self) -> String {
        self.name.clone()
    }

    /// A new run starts.
    fn start_run(&self, py: Python<'_>) -> PyResult<()> {
        self.with(py, |l| {
            l.start_run();
            Ok(())
        })
    }

    /// The run is over: its data become past experience.
    fn finish_run(&self, py: Python<'_>) -> PyResult<()> {
        self.with(py, |l| {
            l.finish_run();
            Ok(())
        })
    }

    /// The newest complete sample from measurements (NaN: that actuator's sample is missing).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (v_cmd, v, v_next, omega_cmd, omega, omega_next, vertex=None, dt=fastslow_dynamics::DT))]
    fn observe(
        &self,
        py: Python<'_>,
        v_cmd: f64,
        v: f64,
        v_next: f64,
        omega_cmd: f64,
        omega: f64,
        omega_next: f64,
        vertex: Option<u32>,
        dt: f64,
    ) -> PyResult<()> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(err(format!("dt must be positive and finite, got {dt}")));
        }
        // NaN means "missing" (that actuator's sample is skipped); infinity is bad data.
        if [v_cmd, v, v_next, omega_cmd, omega, omega_next]
            .iter()
            .any(|x| x.is_infinite())
        {
            return Err(err("non-finite live sample: an input is infinite"));
        }
        let s = ActuatorSample::from_measurements(
            vertex, v_cmd, v, v_next, omega_cmd, omega, omega_next, dt,
        );
        self.with(py, move |l| l.observe(&s).map_err(|e| e.to_string()))
    }

    /// The newest complete sample given directly as regressors and rates (`None`: missing).
    #[pyo3(signature = (x_v, y_v, x_omega, y_omega, vertex=None))]
    fn observe_sample(
        &self,
        py: Python<'_>,
        x_v: Option<[f64; 2]>,
        y_v: Option<f64>,
        x_omega: Option<[f64; 2]>,
        y_omega: Option<f64>,
        vertex: Option<u32>,
    ) -> PyResult<()> {
        let pair =
            |x: Option<[f64; 2]>, y: Option<f64>| x.zip(y).map(|(x, y)| (Vector2::from(x), y));
        let s = ActuatorSample {
            vertex,
            v: pair(x_v, y_v),
            omega: pair(x_omega, y_omega),
        };
        self.with(py, move |l| l.observe(&s).map_err(|e| e.to_string()))
    }

    /// The model of both actuators for the horizon from `vertex` over `upcoming` vertices.
    #[pyo3(signature = (vertex=None, upcoming=0))]
    fn model(&self, py: Python<'_>, vertex: Option<u32>, upcoming: u32) -> PyResult<ModelTuple> {
        let q = ModelQuery { vertex, upcoming };
        self.with(py, move |l| {
            l.model(&q)
                .map(|m| model_tuple(&m))
                .map_err(|e| e.to_string())
        })
    }

    /// Accepted past runs and total weight of the latest model, per axis (long-term learners;
    /// `None` otherwise): `((n_accepted_v, weight_v), (n_accepted_omega, weight_omega))`.
    fn selection(&self, py: Python<'_>) -> PyResult<Option<SelectionSummary>> {
        self.with(py, |l| {
            Ok(l.selection().map(|s| {
                (
                    (s.v.n_accepted(), s.v.total_weight()),
                    (s.omega.n_accepted(), s.omega.total_weight()),
                )
            }))
        })
    }
}

/// Per axis `(accepted runs, total weight)`: `(v, omega)`.
type SelectionSummary = ((usize, f64), (usize, f64));

/// One evaluation row: `(run, learner, n_windows, mrmse(q25, median, q75), mrmsz(...),
/// mean_accepted, mean_total_weight)`.
type MetricsRow = (i64, String, usize, [f64; 3], [f64; 3], f64, f64);

/// A contiguous block: `(run, segment, vertex, v_cmd, omega_cmd, v, omega)`.
type BlockTuple = (
    i64,
    i64,
    Option<Vec<u32>>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
);

/// Multi-step predictive evaluation of learner `name` on the blocks (in run order).
#[pyfunction]
#[pyo3(signature = (blocks, name, axis, horizon_steps, config_json="{}", dt=fastslow_dynamics::DT))]
fn evaluate(
    py: Python<'_>,
    blocks: Vec<BlockTuple>,
    name: String,
    axis: &str,
    horizon_steps: usize,
    config_json: &str,
    dt: f64,
) -> PyResult<Vec<MetricsRow>> {
    let axis = match axis {
        "v" => Axis::V,
        "omega" => Axis::Omega,
        other => return Err(err(format!("axis must be `v` or `omega`, got `{other}`"))),
    };
    let cfg = config::learner_config(config_json).map_err(err)?;
    let blocks: Vec<Block> = blocks
        .into_iter()
        .map(|(run, segment, vertex, v_cmd, omega_cmd, v, omega)| Block {
            run,
            segment,
            vertex,
            v_cmd,
            omega_cmd,
            v,
            omega,
        })
        .collect();
    detached(py, move || {
        let rows = fastslow_learn::evaluate_sequence(&blocks, &name, &cfg, axis, horizon_steps, dt)
            .map_err(|e| e.to_string())?;
        Ok(rows
            .into_iter()
            .map(|r| {
                let q = |q: fastslow_learn::Quantiles| [q.q25, q.median, q.q75];
                (
                    r.run,
                    r.learner,
                    r.n_windows,
                    q(r.mrmse),
                    q(r.mrmsz),
                    r.mean_accepted,
                    r.mean_total_weight,
                )
            })
            .collect())
    })
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLearner>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
