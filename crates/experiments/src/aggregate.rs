//! Aggregation of per-run results into figure inputs (plain numbers in, plain structs out).
//!
//! Conventions, stated once so that every figure and table agrees:
//! - Within one run, the value at a vertex is the mean of that run's samples at the vertex
//!   (at 2 m/s and 0.4 m spacing a vertex gets about two 10 Hz samples).
//! - Across runs, the spread is the **sample** standard deviation (divisor $n-1$), and 0 when only
//!   one run has the vertex.

use std::collections::BTreeMap;

use crate::error::{ExperimentError, Result};
use crate::plot::VertexStat;

/// Mean and sample standard deviation over runs of a per-vertex signal (Fig. 5).
///
/// `runs[r]` holds run `r`'s samples as `(vertex, value)` in any order, several per vertex
/// allowed. Each run is first reduced to its mean per vertex; then, for every vertex any run
/// visited, the mean and sample std over the runs that visited it. The result is sorted by
/// vertex.
///
/// # Errors
/// [`ExperimentError::FigureData`] (figure `per-vertex`) when there is no run, a run has no
/// sample, or a value is not finite (naming the run and vertex).
pub fn per_vertex_mean_std(runs: &[Vec<(u32, f64)>]) -> Result<Vec<VertexStat>> {
    let err = |message: String| ExperimentError::FigureData {
        figure: "per-vertex".into(),
        message,
    };
    if runs.is_empty() {
        return Err(err("no runs to aggregate".into()));
    }
    // vertex -> per-run means
    let mut by_vertex: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for (r, samples) in runs.iter().enumerate() {
        if samples.is_empty() {
            return Err(err(format!("run {} has no samples", r + 1)));
        }
        let mut sums: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
        for &(v, x) in samples {
            if !x.is_finite() {
                return Err(err(format!(
                    "run {} has a non-finite value at vertex {v}",
                    r + 1
                )));
            }
            let e = sums.entry(v).or_insert((0.0, 0));
            e.0 += x;
            e.1 += 1;
        }
        for (v, (s, n)) in sums {
            by_vertex.entry(v).or_default().push(s / n as f64);
        }
    }
    Ok(by_vertex
        .into_iter()
        .map(|(vertex, xs)| {
            let (mean, std) = mean_sample_std(&xs);
            VertexStat { vertex, mean, std }
        })
        .collect())
}

/// Mean and sample standard deviation (divisor $n-1$; 0 for a single value) of non-empty `xs`.
pub fn mean_sample_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, 0.0);
    }
    let ss = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>();
    (mean, (ss / (n - 1.0)).sqrt())
}

/// The $p$-quantile ($0 \le p \le 1$) of sorted, non-empty `xs` with linear interpolation
/// between order statistics (numpy's default, as `fastslow_learn::Quantiles`): with
/// $h = (n-1)p$, $x_{\lfloor h\rfloor} + (h-\lfloor h\rfloor)(x_{\lfloor h\rfloor+1}-x_{\lfloor h\rfloor})$.
/// Returns NaN for an empty slice.
pub fn percentile(xs: &[f64], p: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let h = (xs.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(xs.len() - 1);
    xs[lo] + (h - lo as f64) * (xs[hi] - xs[lo])
}

/// Root mean square of `xs`: $\sqrt{\tfrac1n\sum_i x_i^2}$.
///
/// # Errors
/// [`ExperimentError::FigureData`] (figure `rms`) for an empty slice or a non-finite value.
pub fn rms(xs: &[f64]) -> Result<f64> {
    if xs.is_empty() || xs.iter().any(|x| !x.is_finite()) {
        return Err(ExperimentError::FigureData {
            figure: "rms".into(),
            message: if xs.is_empty() {
                "no values".into()
            } else {
                "a value is not finite".into()
            },
        });
    }
    Ok((xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt())
}

/// Median of the finite values (NaN when there are none), numpy's interpolation convention.
pub fn median(mut xs: Vec<f64>) -> f64 {
    xs.retain(|x| x.is_finite());
    xs.sort_by(f64::total_cmp);
    percentile(&xs, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_vertex_averages_within_a_run_then_across_runs() {
        // Run 1 visits vertex 0 twice (values 1 and 3: mean 2) and vertex 1 once (4).
        // Run 2 visits vertex 0 once (4) and vertex 2 once (5).
        let runs = vec![vec![(0, 1.0), (1, 4.0), (0, 3.0)], vec![(2, 5.0), (0, 4.0)]];
        let s = per_vertex_mean_std(&runs).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].vertex, s[1].vertex, s[2].vertex), (0, 1, 2));
        // Vertex 0: run means 2 and 4 -> mean 3, sample std sqrt(((−1)² + 1²)/1) = sqrt(2).
        assert!((s[0].mean - 3.0).abs() < 1e-15);
        assert!((s[0].std - 2f64.sqrt()).abs() < 1e-15);
        // Vertices seen by one run only: that run's value, std 0.
        assert_eq!((s[1].mean, s[1].std), (4.0, 0.0));
        assert_eq!((s[2].mean, s[2].std), (5.0, 0.0));
    }

    #[test]
    fn per_vertex_rejects_bad_input_naming_run_and_vertex() {
        assert!(per_vertex_mean_std(&[]).is_err());
        let e = per_vertex_mean_std(&[vec![(0, 1.0)], vec![]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("run 2"), "{e}");
        let e = per_vertex_mean_std(&[vec![(7, f64::NAN)]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("run 1") && e.contains("vertex 7"), "{e}");
    }

    #[test]
    fn percentile_interpolates_like_numpy() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        // numpy.percentile([1,2,3,4], [0, 25, 50, 99, 100]) = 1, 1.75, 2.5, 3.97, 4
        for (p, want) in [
            (0.0, 1.0),
            (0.25, 1.75),
            (0.5, 2.5),
            (0.99, 3.97),
            (1.0, 4.0),
        ] {
            assert!((percentile(&xs, p) - want).abs() < 1e-12, "p = {p}");
        }
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn rms_and_std_known_values() {
        assert!((rms(&[3.0, -4.0]).unwrap() - (12.5f64).sqrt()).abs() < 1e-15);
        assert!(rms(&[]).is_err());
        assert!(rms(&[1.0, f64::INFINITY]).is_err());
        let (m, s) = mean_sample_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        // Population std is 2; sample std is 2·sqrt(8/7).
        assert!((s - 2.0 * (8.0f64 / 7.0).sqrt()).abs() < 1e-14);
    }
}
