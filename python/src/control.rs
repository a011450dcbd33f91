//! The tube MPCC controller ([`fastslow_mpc::MpcController`]) on a built-in course's path or a
//! user's polyline.

use std::sync::Mutex;

use fastslow_dynamics::{DEFAULT_VERTEX_SPACING, Input, State, path::Path};
use fastslow_mpc::MpcController;
use fastslow_sim::Course;
use nalgebra::Vector2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::learn::{ModelTuple, robot_model};
use crate::{config, detached, err};

/// The controller. Low-level: use `fastslow.Controller`.
#[pyclass(name = "Controller", module = "fastslow._fastslow", frozen)]
pub struct PyController {
    inner: Mutex<MpcController>,
}

#[pymethods]
impl PyController {
    /// A controller on the path of the built-in course `course`, or on the polyline `path`
    /// (resampled every `spacing` m), with the configuration given as JSON text.
    #[new]
    #[pyo3(signature = (config_json, course=None, path=None, spacing=DEFAULT_VERTEX_SPACING))]
    fn py_new(
        py: Python<'_>,
        config_json: &str,
        course: Option<&str>,
        path: Option<Vec<[f64; 2]>>,
        spacing: f64,
    ) -> PyResult<Self> {
        let path = match (course, path) {
            (Some(c), None) => Course::by_name(c).map_err(err)?.path().clone(),
            (None, Some(p)) => {
                let pts: Vec<Vector2<f64>> = p.iter().map(|q| Vector2::new(q[0], q[1])).collect();
                Path::from_polyline(&pts, spacing).map_err(err)?
            }
            _ => return Err(err("give exactly one of `course` and `path`")),
        };
        let cfg = config::mpc_config(config_json).map_err(err)?;
        let mpc = detached(py, move || {
            MpcController::new(cfg, path).map_err(|e| e.to_string())
        })?;
        Ok(Self {
            inner: Mutex::new(mpc),
        })
    }

    /// Forget the previous plan, progress and last command (a new run).
    fn reset(&self) -> PyResult<()> {
        let mut g = crate::try_lock(&self.inner, "controller")?;
        crate::guard(|| {
            g.reset();
            Ok(())
        })
        .map_err(err)
    }

    /// Tell the controller the command applied last (the first rate constraint uses it).
    fn set_last_command(&self, v_cmd: f64, omega_cmd: f64) -> PyResult<()> {
        if !(v_cmd.is_finite() && omega_cmd.is_finite()) {
            return Err(err("last command must be finite"));
        }
        let mut g = crate::try_lock(&self.inner, "controller")?;
        g.set_last_command(&Input::new(v_cmd, omega_cmd));
        Ok(())
    }

    /// Set the solver up and make an initial plan from the robot at rest at `start` before the
    /// first measurement of a run (as `fastslow run` does after each reset).
    fn warm_up(&self, py: Python<'_>, start: [f64; 5], model: ModelTuple) -> PyResult<()> {
        let model = robot_model(&model).map_err(err)?;
        let s = State::from_column_slice(&start);
        let mut g = crate::try_lock(&self.inner, "controller")?;
        let mpc: &mut MpcController = &mut g;
        detached(py, move || {
            mpc.warm_up(&s, &model).map_err(|e| e.to_string())
        })
    }

    /// The preparation phase of the next step (real-time iteration, `rti = true`), before the
    /// measurement arrives; `step` then does the feedback phase.
    fn prepare(&self, py: Python<'_>, model: ModelTuple) -> PyResult<()> {
        let model = robot_model(&model).map_err(err)?;
        let mut g = crate::try_lock(&self.inner, "controller")?;
        let mpc: &mut MpcController = &mut g;
        detached(py, move || mpc.prepare(&model).map_err(|e| e.to_string()))
    }

    /// Whether the controller runs as a real-time iteration (`rti`).
    #[getter]
    fn rti(&self) -> PyResult<bool> {
        Ok(crate::try_lock(&self.inner, "controller")?.config().rti)
    }

    /// Horizon length N (steps).
    #[getter]
    fn horizon(&self) -> PyResult<usize> {
        Ok(crate::try_lock(&self.inner, "controller")?.config().horizon)
    }

    /// Counters since construction or reset: `(steps, fallbacks, failed_solves, qp_errors,
    /// slack_steps, propagation_failures)`.
    fn stats(&self) -> PyResult<(u64, u64, u64, u64, u64, u64)> {
        let s = crate::try_lock(&self.inner, "controller")?.stats();
        Ok((
            s.steps,
            s.fallbacks,
            s.failed_solves,
            s.qp_errors,
            s.slack_steps,
            s.propagation_failures,
        ))
    }

    /// One control step from the measured state `[x, y, theta, v, omega]` with `model`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        measurement: [f64; 5],
        model: ModelTuple,
    ) -> PyResult<Bound<'py, PyDict>> {
        let model = robot_model(&model).map_err(err)?;
        let s = State::from_column_slice(&measurement);
        let mut g = crate::try_lock(&self.inner, "controller")?;
        let mpc: &mut MpcController = &mut g;
        let out = detached(py, move || mpc.step(&s, &model).map_err(|e| e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("command", [out.command[0], out.command[1]])?;
        d.set_item("status", out.status.name())?;
        d.set_item(
            "statuses",
            out.statuses.iter().map(|s| s.name()).collect::<Vec<_>>(),
        )?;
        d.set_item("iterations", out.iterations.clone())?;
        d.set_item("slack", out.slack_used)?;
        d.set_item("tightening_relaxed", out.tightening_relaxed)?;
        d.set_item("sigma_ec", out.sigma_ec)?;
        d.set_item("sigma_ec_max", out.sigma_ec_max)?;
        d.set_item("e_c", out.e_c)?;
        d.set_item("e_lag", out.e_lag)?;
        d.set_item("e_heading", out.e_heading)?;
        d.set_item("progress", out.progress)?;
        d.set_item("finished", out.finished)?;
        d.set_item("fallback", out.fallback)?;
        d.set_item(
            "plan",
            out.plan
                .iter()
                .map(|s| [s[0], s[1], s[2], s[3], s[4]])
                .collect::<Vec<_>>(),
        )?;
        d.set_item(
            "plan_inputs",
            out.plan_inputs
                .iter()
                .map(|u| [u[0], u[1]])
                .collect::<Vec<_>>(),
        )?;
        d.set_item("plan_progress", out.plan_progress.clone())?;
        d.set_item("step_time", out.timing.total.as_secs_f64())?;
        Ok(d)
    }
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    Ok(())
}
