//! The JSON prior file of `fastslow fit`: `{"w0": [..], "v0": [[..],..], "a0": .., "b0": ..}`.

use std::path::Path;

use serde::Deserialize;

use crate::error::{IoError, Result};

/// A normal-inverse-gamma prior as written in a JSON file, checked for shape and finiteness
/// (whether $V_0$ is positive definite and $a_0, b_0 > 0$ is for the model to check).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorSpec {
    /// Prior mean $\mathbf w_0$ ($d$ entries).
    pub w0: Vec<f64>,
    /// Prior covariance factor $V_0$ ($d \times d$, rows).
    pub v0: Vec<Vec<f64>>,
    /// Shape $a_0$.
    pub a0: f64,
    /// Scale $b_0$.
    pub b0: f64,
}

impl PriorSpec {
    /// Reads and parses the prior file `path` for `dim` regressors.
    ///
    /// # Errors
    /// [`IoError::Io`] if the file cannot be read, else as [`PriorSpec::parse`].
    pub fn read(path: impl AsRef<Path>, dim: usize) -> Result<PriorSpec> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| IoError::Io {
            path: path.to_path_buf(),
            action: "reading".into(),
            error: e,
        })?;
        Self::parse(&text, path, dim)
    }

    /// Parses prior JSON `text` (from `path`, for messages) for `dim` regressors.
    ///
    /// # Errors
    /// [`IoError::Invalid`] naming the file: not JSON, not the prior's fields (with serde's line
    /// and column), `w0` without `dim` entries or `v0` not `dim`×`dim`, or a non-finite value.
    pub fn parse(text: &str, path: &Path, dim: usize) -> Result<PriorSpec> {
        let bad = |message: String| IoError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let p: PriorSpec = serde_json::from_str(text).map_err(|e| {
            bad(format!(
                "not a prior JSON {{\"w0\": [..], \"v0\": [[..], ..], \"a0\": .., \"b0\": ..}}: {e}"
            ))
        })?;
        if p.w0.len() != dim || p.v0.len() != dim || p.v0.iter().any(|r| r.len() != dim) {
            return Err(bad(format!(
                "w0 must have {dim} entries and v0 must be {dim}x{dim} to match the {dim} regressor(s)"
            )));
        }
        let all =
            p.w0.iter()
                .map(|x| ("w0", *x))
                .chain(p.v0.iter().flatten().map(|x| ("v0", *x)))
                .chain([("a0", p.a0), ("b0", p.b0)]);
        for (name, x) in all {
            if !x.is_finite() {
                return Err(bad(format!("`{name}` holds {x}, not a finite number")));
            }
        }
        Ok(p)
    }
}
