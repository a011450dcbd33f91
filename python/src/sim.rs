//! The simulated Grizzly ([`fastslow_sim::Plant`]) on a built-in [`fastslow_sim::Course`].

use std::sync::Mutex;

use fastslow_dynamics::{Input, wrap_angle};
use fastslow_sim::{Course, Plant};
use nalgebra::Vector2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{config, err};

/// The simulated robot on a course. Low-level: use `fastslow.Simulator`.
#[pyclass(name = "Simulator", module = "fastslow._fastslow", frozen)]
pub struct PySimulator {
    inner: Mutex<Plant>,
}

impl PySimulator {
    fn with<T>(&self, f: impl FnOnce(&mut Plant) -> Result<T, String>) -> PyResult<T> {
        let mut g = crate::try_lock(&self.inner, "simulator")?;
        crate::guard(|| f(&mut g)).map_err(err)
    }
}

/// `(e_c, e_heading)` of a pose against the path at arc length near `d`.
fn errors_at(plant: &Plant, x: f64, y: f64, theta: f64, d_guess: f64) -> (f64, f64, f64) {
    let path = plant.course().path();
    let p = Vector2::new(x, y);
    let d = path.project(&p, d_guess);
    let pt = path.point(d);
    let e_c = path.lag_contouring(&p, d).e_c;
    (e_c, wrap_angle(theta - pt.heading), d)
}

#[pymethods]
impl PySimulator {
    /// A plant on the built-in course `course` with the configuration given as JSON text.
    #[new]
    fn py_new(course: &str, config_json: &str) -> PyResult<Self> {
        let plant = crate::guard(|| {
            let course = Course::by_name(course).map_err(|e| e.to_string())?;
            let cfg = config::plant_config(config_json)?;
            Plant::new(&course, cfg).map_err(|e| e.to_string())
        })
        .map_err(err)?;
        Ok(Self {
            inner: Mutex::new(plant),
        })
    }

    /// Back to the start at rest, the random stream re-seeded from the seed.
    fn reset(&self) -> PyResult<()> {
        self.with(|p| {
            p.reset_to_start();
            Ok(())
        })
    }

    /// New seed, then reset.
    fn reseed(&self, seed: u64) -> PyResult<()> {
        self.with(|p| {
            p.reseed(seed);
            Ok(())
        })
    }

    /// One period with the command `(v_cmd, omega_cmd)`; returns what happened.
    fn step<'py>(
        &self,
        py: Python<'py>,
        v_cmd: f64,
        omega_cmd: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let info = self.with(|p| {
            p.step(Input::new(v_cmd, omega_cmd))
                .map_err(|e| e.to_string())
        })?;
        let d = PyDict::new(py);
        d.set_item("commanded", [info.commanded[0], info.commanded[1]])?;
        d.set_item("applied", [info.applied[0], info.applied[1]])?;
        d.set_item("omega_factor", info.omega_factor)?;
        d.set_item("terrain", info.terrain.name())?;
        d.set_item("vertex", info.vertex)?;
        d.set_item("t", info.t)?;
        Ok(d)
    }

    /// The measurement `[x, y, theta, v, omega]`.
    fn measure(&self) -> PyResult<[f64; 5]> {
        self.with(|p| {
            let m = p.measure();
            Ok([m[0], m[1], m[2], m[3], m[4]])
        })
    }

    /// The true state `[x, y, theta, v, omega]`.
    fn true_state(&self) -> PyResult<[f64; 5]> {
        self.with(|p| {
            let s = p.true_state();
            Ok([s[0], s[1], s[2], s[3], s[4]])
        })
    }

    /// True lateral error (m, left positive).
    #[getter]
    fn lateral_error(&self) -> PyResult<f64> {
        self.with(|p| Ok(p.lateral_error()))
    }

    /// Current vertex.
    #[getter]
    fn vertex(&self) -> PyResult<usize> {
        self.with(|p| Ok(p.current_vertex()))
    }

    /// End of the course reached.
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        self.with(|p| Ok(p.finished()))
    }

    /// Time since the reset (s).
    #[getter]
    fn time(&self) -> PyResult<f64> {
        self.with(|p| Ok(p.time()))
    }

    /// True arc-length progress (m).
    #[getter]
    fn progress(&self) -> PyResult<f64> {
        self.with(|p| Ok(p.progress()))
    }

    /// Terrain under the robot.
    #[getter]
    fn terrain(&self) -> PyResult<String> {
        self.with(|p| Ok(p.current_terrain().name().to_string()))
    }

    /// Seed of the random stream.
    #[getter]
    fn seed(&self) -> PyResult<u64> {
        self.with(|p| Ok(p.config().seed))
    }

    /// Course name.
    #[getter]
    fn course(&self) -> PyResult<String> {
        self.with(|p| Ok(p.course().name().to_string()))
    }

    /// Path length (m).
    #[getter]
    fn path_length(&self) -> PyResult<f64> {
        self.with(|p| Ok(p.course().path().length()))
    }

    /// Mean vertex spacing (m).
    #[getter]
    fn vertex_spacing(&self) -> PyResult<f64> {
        self.with(|p| Ok(p.course().path().mean_spacing()))
    }

    /// Path vertices as `[(x, y), ...]`.
    fn path_vertices(&self) -> PyResult<Vec<[f64; 2]>> {
        self.with(|p| {
            Ok(p.course()
                .path()
                .vertices()
                .iter()
                .map(|v| [v.x, v.y])
                .collect())
        })
    }

    /// Actuator limits `(v_max, omega_max, v_rate_max, omega_rate_max)` of the command
    /// interface.
    fn limits(&self) -> PyResult<(f64, f64, f64, f64)> {
        self.with(|p| {
            let l = p.config().limits;
            Ok((l.v_max, l.omega_max, l.v_rate_max, l.omega_rate_max))
        })
    }

    /// `(e_c, e_heading, d)` of the true pose, at the true progress.
    fn true_errors(&self) -> PyResult<(f64, f64, f64)> {
        self.with(|p| {
            let s = p.true_state();
            Ok(errors_at(p, s[0], s[1], s[2], p.progress()))
        })
    }

    /// `(e_c, e_heading, d)` of the measured pose, projected near the true progress.
    fn measured_errors(&self) -> PyResult<(f64, f64, f64)> {
        self.with(|p| {
            let m = p.measure();
            Ok(errors_at(p, m[0], m[1], m[2], p.progress()))
        })
    }

    /// Path heading, curvature and speed reference at arc length `d`.
    fn path_point(&self, d: f64) -> PyResult<(f64, f64, f64)> {
        if !d.is_finite() {
            return Err(err(format!("d must be finite, got {d}")));
        }
        self.with(|p| {
            let pt = p.course().path().point(d);
            Ok((pt.heading, pt.curvature, pt.speed))
        })
    }
}

/// The derived seed of the plant for `run` (1-based) from a base seed
/// (`fastslow_sim::run_seed`), as scenarios use it for replicate 0.
#[pyfunction]
fn run_seed(base: u64, run: u32) -> u64 {
    fastslow_sim::run_seed(base, run)
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulator>()?;
    m.add_function(wrap_pyfunction!(run_seed, m)?)?;
    Ok(())
}
