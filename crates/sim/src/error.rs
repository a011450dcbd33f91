//! The one error type of `fastslow-sim`.

use fastslow_dynamics::DynamicsError;
use thiserror::Error;

/// Everything that can go wrong when building or running the simulated robot.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// Path geometry could not be built.
    #[error("path geometry: {0}")]
    Path(#[from] DynamicsError),
    /// A configuration name that is not one of the six.
    #[error(
        "unknown configuration {0:?}; expected one of nominal, loaded, understeer, oversteer, \
         loaded-understeer, loaded-oversteer"
    )]
    UnknownConfiguration(String),
    /// A terrain name that is not one of the five.
    #[error("unknown terrain {0:?}; expected one of concrete, gravel, sand, grass, ice")]
    UnknownTerrain(String),
    /// A course name that is not one of the three.
    #[error("unknown course {0:?}; expected one of fig4, circle, offroad")]
    UnknownCourse(String),
    /// A terrain patch outside the course or overlapping another.
    #[error(
        "terrain patch {index} (vertices {start}..{end}) {reason} (course has {vertices} vertices)"
    )]
    BadPatch {
        /// Index of the patch in the list.
        index: usize,
        /// First vertex of the patch.
        start: usize,
        /// One past the last vertex of the patch.
        end: usize,
        /// Number of vertices of the course.
        vertices: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A setting of the plant, follower or runner is out of range.
    #[error("invalid setting {name} = {value}: {reason}")]
    InvalidSetting {
        /// Name of the setting (e.g. `limits.v_max`).
        name: &'static str,
        /// The value given.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// A field of one entry of a list setting (`patches`, `payload_changes`, `faults`) is out
    /// of range.
    #[error("invalid setting {list}[{index}].{field} = {value}: {reason}")]
    InvalidEntry {
        /// Name of the list (e.g. `patches`).
        list: &'static str,
        /// Index of the entry in the list (0-based).
        index: usize,
        /// Name of the field (e.g. `omega_factor`).
        field: &'static str,
        /// The value given.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// A first-order fit ([`crate::identify::fit_first_order`]) failed.
    #[error("identification failed: {reason}")]
    Identification {
        /// Why.
        reason: &'static str,
    },
    /// A line of a DRIVE log could not be read ([`crate::robot::identify_drive_log`]).
    #[error("DRIVE log line {line}: {reason}")]
    BadLog {
        /// 1-based line number (1 = the header).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A command with a NaN or infinite component was sent to the plant.
    #[error("command is not finite: v_cmd = {v_cmd}, omega_cmd = {omega_cmd}")]
    NonFiniteCommand {
        /// Commanded speed.
        v_cmd: f64,
        /// Commanded turn rate.
        omega_cmd: f64,
    },
    /// A simulated run did not reach the end of the course in the allowed time.
    #[error(
        "run {run} did not reach the end of course {course} within {max_time} s (stopped at vertex {vertex})"
    )]
    DidNotFinish {
        /// Run number (1-based).
        run: u32,
        /// Course name.
        course: String,
        /// Time limit, seconds.
        max_time: f64,
        /// Vertex reached.
        vertex: usize,
    },
}
