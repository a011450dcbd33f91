//! `fastslow fit`: one weighted BLR posterior from a table, printed as JSON.
//!
//! Data with all weights 0 are an error (the "posterior" would be the prior). With some weight,
//! `sigma2_mean` (the posterior mean of the noise variance, $b_N/(a_N-1)$) is `null` when
//! $a_N \le 1$, where that mean does not exist (e.g. one data point under the weak default
//! prior); `a_n` and `b_n` are printed in every case.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use fastslow_blr::{Nig, SuffStats};
use nalgebra::{SMatrix, SVector};

/// Arguments of `fastslow fit`.
#[derive(clap::Args, Debug)]
pub struct FitArgs {
    /// Table with the data (`.csv` or `.parquet`).
    #[arg(long)]
    dataset: PathBuf,
    /// Regressor columns, comma separated (1 to 4 of them).
    #[arg(long, value_delimiter = ',', required = true)]
    x: Vec<String>,
    /// Target column.
    #[arg(long)]
    y: String,
    /// Optional data-weight column, values in [0, 1], not all 0 (default: every weight 1).
    #[arg(long)]
    weight: Option<String>,
    /// Prior as JSON `{"w0": [..], "v0": [[..],..], "a0": .., "b0": ..}`. Default: the weak prior
    /// w0 = 0, V0 = 10^4·I, a0 = b0 = 0.01 (worth 0.02 data points; prior noise scale 1).
    #[arg(long)]
    prior: Option<PathBuf>,
}

/// Weak default prior: `V0 = WEAK_V0_SCALE · I`.
const WEAK_V0_SCALE: f64 = 1e4;
/// Weak default prior shape and scale.
const WEAK_A0_B0: f64 = 0.01;

pub fn run(args: &FitArgs) -> Result<()> {
    let d = args.x.len();
    let json = match d {
        1 => fit::<1>(args)?,
        2 => fit::<2>(args)?,
        3 => fit::<3>(args)?,
        4 => fit::<4>(args)?,
        _ => bail!("--x: give 1 to 4 regressor columns, got {d}"),
    };
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

fn load_prior<const D: usize>(path: &Option<PathBuf>) -> Result<Nig<D>> {
    let Some(path) = path else {
        return Ok(Nig::new(
            SVector::zeros(),
            SMatrix::identity() * WEAK_V0_SCALE,
            WEAK_A0_B0,
            WEAK_A0_B0,
        )?);
    };
    let p = fastslow_io::PriorSpec::read(path, D).context("--prior")?;
    let w0 = SVector::<f64, D>::from_iterator(p.w0.iter().copied());
    let v0 = SMatrix::<f64, D, D>::from_fn(|i, j| p.v0[i][j]);
    Nig::new(w0, v0, p.a0, p.b0)
        .with_context(|| format!("--prior {}: invalid prior", path.display()))
}

fn fit<const D: usize>(args: &FitArgs) -> Result<serde_json::Value> {
    let prior = load_prior::<D>(&args.prior)?;
    let mut names: Vec<&str> = args.x.iter().map(String::as_str).collect();
    names.push(&args.y);
    if let Some(w) = &args.weight {
        names.push(w);
    }
    let cols = fastslow_io::read_numeric_table(&args.dataset, &names)?;
    let mut stats = SuffStats::<D>::zero();
    for (i, &y) in cols[D].iter().enumerate() {
        let x = SVector::<f64, D>::from_fn(|j, _| cols[j][i]);
        let l = if args.weight.is_some() {
            cols[D + 1][i]
        } else {
            1.0
        };
        stats.add_point(&x, y, l).with_context(|| {
            format!(
                "{}: data row {}: {}",
                args.dataset.display(),
                i + 1,
                match &args.weight {
                    Some(w) if !(0.0..=1.0).contains(&l) => format!("column `{w}`"),
                    _ => "the row".into(),
                }
            )
        })?;
    }
    if stats.sum_w == 0.0 {
        // The posterior would be the prior itself: almost surely a mistake (a wrong weight
        // column), and with a weak prior its noise variance is undefined (`null`).
        bail!(
            "{}: every weight in column `{}` is 0, so the data carry no information and the posterior would be the prior; give some rows a positive weight",
            args.dataset.display(),
            args.weight.as_deref().unwrap_or("weight"),
        );
    }
    let post = prior.posterior(&stats).with_context(|| {
        format!(
            "{}: the posterior could not be formed",
            args.dataset.display()
        )
    })?;
    let v = post.cov_factor();
    Ok(serde_json::json!({
        "w_n": post.mean().iter().collect::<Vec<_>>(),
        "v_n": (0..D).map(|i| (0..D).map(|j| v[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "a_n": post.a(),
        "b_n": post.b(),
        "sigma2_mean": post.sigma2_mean(),
        "n_eff": stats.sum_w,
    }))
}
