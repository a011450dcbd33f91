//! `fastslow._fastslow`: the compiled core of the Python package `fastslow` (see
//! `python/README.md`).
//!
//! This module is private: the public API is the pure-Python layer in `python/fastslow/`, which
//! turns numpy arrays into the plain lists taken here, keyword arguments into the JSON text of
//! the configuration structs, and the lists returned here back into numpy arrays.
//!
//! Rules kept by every function of this crate:
//! - every error is a Python exception carrying the Rust message ([`FastslowError`], a
//!   `ValueError`); a panic inside the library is caught ([`guard`]) and raised as
//!   `FastslowError` too, never unwound across the FFI boundary;
//! - calls that can take long (a closed-loop run, a controller step, a fit on many points, an
//!   evaluation) release the GIL (`Python::detach`);
//! - configurations are built through serde from the JSON the Python layer writes
//!   ([`config`]), so the keys are exactly those of the scenario files and unknown keys raise.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod blr;
mod config;
mod control;
mod learn;
#[cfg(feature = "scenarios")]
mod scenario;
mod sim;

create_exception!(
    _fastslow,
    FastslowError,
    PyValueError,
    "An error reported by the fastslow library (bad data, configuration or input); the message is \
     the library's."
);

/// A Python exception from any error message of the library.
pub(crate) fn err(message: impl std::fmt::Display) -> PyErr {
    FastslowError::new_err(message.to_string())
}

/// Runs `f`, turning a panic into an error message so that it never crosses the FFI boundary.
///
/// # Errors
/// The error of `f`, or `internal error: <panic message>` when `f` panicked.
pub(crate) fn guard<T>(f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(format!("internal error (please report): {what}"))
        }
    }
}

/// As [`guard`], with the GIL released while `f` runs.
///
/// # Errors
/// As [`guard`], raised as [`FastslowError`].
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, String> + Send,
) -> PyResult<T> {
    py.detach(|| guard(f)).map_err(err)
}

/// Locks an object's state without waiting: a second thread using the same object while the
/// first has released the GIL gets an error instead of a deadlock.
///
/// # Errors
/// The object is in use by another thread, or an earlier internal error poisoned it.
pub(crate) fn try_lock<'a, T>(
    m: &'a std::sync::Mutex<T>,
    what: &str,
) -> PyResult<std::sync::MutexGuard<'a, T>> {
    m.try_lock().map_err(|e| match e {
        std::sync::TryLockError::WouldBlock => err(format!(
            "{what} is in use by another thread (one object, one thread at a time)"
        )),
        std::sync::TryLockError::Poisoned(_) => err(format!(
            "{what}: state lost after an earlier internal error"
        )),
    })
}

/// The extension module.
#[pymodule]
fn _fastslow(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("FastslowError", m.py().get_type::<FastslowError>())?;
    m.add("DT", fastslow_dynamics::DT)?;
    m.add("LEARNER_NAMES", fastslow_learn::LEARNER_NAMES.to_vec())?;
    m.add("COURSE_NAMES", fastslow_sim::Course::NAMES.to_vec())?;
    blr::register(m)?;
    learn::register(m)?;
    sim::register(m)?;
    control::register(m)?;
    #[cfg(feature = "scenarios")]
    scenario::register(m)?;
    #[cfg(not(feature = "scenarios"))]
    m.add("SCENARIO_NAMES", Vec::<&str>::new())?;
    config::register(m)?;
    Ok(())
}
