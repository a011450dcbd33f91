//! The paper's claims, each checked against what was reproduced, with numbers.
//!
//! Every verdict is computed from the results of the run at hand (nothing is hard-coded), so
//! `reproduce all` regenerates REPRODUCTION.md honestly whatever the numbers show.

use std::collections::BTreeMap;

use fastslow_experiments::Manifest;
use fastslow_experiments::Scenario;
use fastslow_experiments::aggregate::percentile;
use fastslow_experiments::closed_loop::ClosedLoopUnit;
use fastslow_experiments::predictive::PredictiveRun;

use crate::reproduce::Outcome;

/// How a claim fared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Reproduced,
    Partly,
    NotReproduced,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Partly => "partly reproduced",
            Verdict::NotReproduced => "not reproduced",
        }
    }

    fn from_counts(holds: usize, of: usize) -> Self {
        if of > 0 && holds == of {
            Verdict::Reproduced
        } else if holds > 0 {
            Verdict::Partly
        } else {
            Verdict::NotReproduced
        }
    }
}

/// One claim of the paper beside our number.
#[derive(Debug, Clone)]
pub struct Claim {
    pub paper: String,
    pub ours: String,
    pub verdict: Verdict,
}

fn f3(x: f64) -> String {
    fastslow_io::format_number(x)
}

/// Median of the finite values (NaN when there are none), numpy's interpolation convention.
pub fn median(mut xs: Vec<f64>) -> f64 {
    xs.retain(|x| x.is_finite());
    xs.sort_by(f64::total_cmp);
    percentile(&xs, 0.5)
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

fn rms(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs {
        s += x * x;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// Fig. 4 (VI-B): claims (1) M-RMSZ < 1, (2) M-RMSE below the GP's, (3) long-term learners
/// improve over a configuration's runs.
pub fn fig4(results: &[Vec<PredictiveRun>]) -> Vec<Claim> {
    let by_learner: BTreeMap<&str, &Vec<PredictiveRun>> = results
        .iter()
        .filter(|r| !r.is_empty())
        .map(|r| (r[0].learner.as_str(), r))
        .collect();
    let mut configs: Vec<&str> = Vec::new();
    for r in results.iter().flatten() {
        if !configs.contains(&r.config.as_str()) {
            configs.push(&r.config);
        }
    }
    let per_config = |learner: &str, pick: fn(&PredictiveRun) -> f64| -> BTreeMap<String, f64> {
        let mut m = BTreeMap::new();
        if let Some(runs) = by_learner.get(learner) {
            for c in &configs {
                m.insert(
                    c.to_string(),
                    median(runs.iter().filter(|r| r.config == *c).map(pick).collect()),
                );
            }
        }
        m
    };
    let blr = ["fast", "longterm", "fastslow"];
    let mut claims = Vec::new();
    // (1)
    let (mut holds, mut of, mut worst) = (0, 0, Vec::new());
    for l in blr.iter().filter(|l| by_learner.contains_key(*l)) {
        let z = per_config(l, |r| r.mrmsz[1]);
        let max = z.values().copied().fold(f64::NAN, f64::max);
        of += z.len();
        holds += z.values().filter(|v| **v < 1.0).count();
        worst.push(format!(
            "{l} {}–{}",
            f3(z.values().copied().fold(f64::NAN, f64::min)),
            f3(max)
        ));
    }
    if of > 0 {
        claims.push(Claim {
            paper: "(1) `fast`, `longterm`, `fastslow` M-RMSZ < 1.0 in all five configurations"
                .into(),
            ours: format!(
                "{holds} of {of} (learner, configuration) medians below 1.0; range per learner: {}",
                worst.join(", ")
            ),
            verdict: Verdict::from_counts(holds, of),
        });
    }
    // (2)
    if by_learner.contains_key("gp") {
        let gp = per_config("gp", |r| r.mrmse[1]);
        let (mut holds, mut of, mut detail) = (0, 0, Vec::new());
        for l in blr.iter().filter(|l| by_learner.contains_key(*l)) {
            let e = per_config(l, |r| r.mrmse[1]);
            let h = e
                .iter()
                .filter(|(c, v)| gp.get(*c).is_some_and(|g| *v < g))
                .count();
            holds += h;
            of += e.len();
            detail.push(format!("{l} {h}/{}", e.len()));
        }
        claims.push(Claim {
            paper: "(2) their M-RMSE is below the GP's".into(),
            ours: format!(
                "{holds} of {of} (learner, configuration) medians below the GP's ({}); GP M-RMSE {}–{} rad/s",
                detail.join(", "),
                f3(gp.values().copied().fold(f64::NAN, f64::min)),
                f3(gp.values().copied().fold(f64::NAN, f64::max))
            ),
            verdict: Verdict::from_counts(holds, of),
        });
    }
    // (3): first run of each configuration block against the mean of its later runs.
    let (mut holds, mut of, mut detail) = (0, 0, Vec::new());
    for l in ["longterm", "fastslow"] {
        let Some(runs) = by_learner.get(l) else {
            continue;
        };
        let mut blocks: Vec<Vec<f64>> = Vec::new();
        let mut last: Option<&str> = None;
        for r in runs.iter() {
            if last != Some(r.config.as_str()) {
                blocks.push(Vec::new());
                last = Some(&r.config);
            }
            blocks.last_mut().expect("pushed above").push(r.mrmse[1]);
        }
        let (mut h, mut n) = (0, 0);
        for b in blocks.iter().filter(|b| b.len() >= 2) {
            n += 1;
            h += usize::from(mean(&b[1..]) < b[0]);
        }
        holds += h;
        of += n;
        detail.push(format!("{l} {h}/{n}"));
    }
    if of > 0 {
        claims.push(Claim {
            paper: "(3) within a configuration the long-term learners improve over its runs".into(),
            ours: format!(
                "later runs' mean M-RMSE below the configuration's first run in {holds} of {of} blocks ({})",
                detail.join(", ")
            ),
            verdict: Verdict::from_counts(holds, of),
        });
    }
    claims
}

/// Per learner: RMS lateral error before / after the disturbance vertex, per run.
fn split_rms(unit: &ClosedLoopUnit, from: u32) -> (Vec<f64>, Vec<f64>) {
    unit.runs
        .iter()
        .map(|r| {
            let pairs = || r.vertex.iter().zip(&r.lateral_error);
            (
                rms(pairs().filter(|(v, _)| **v < from).map(|(_, e)| *e)),
                rms(pairs().filter(|(v, _)| **v >= from).map(|(_, e)| *e)),
            )
        })
        .unzip()
}

/// Figs. 5-6 (VI-C).
pub fn fig56(scenario: &Scenario, units: &[ClosedLoopUnit]) -> Vec<Claim> {
    let Some(d) = scenario.disturbance else {
        return Vec::new();
    };
    let stats: BTreeMap<&str, (Vec<f64>, Vec<f64>)> = units
        .iter()
        .map(|u| (u.learner.as_str(), split_rms(u, d.from_vertex)))
        .collect();
    let mut claims = Vec::new();
    let pre: Vec<(&str, f64)> = stats.iter().map(|(l, (p, _))| (*l, mean(p))).collect();
    let post: Vec<(&str, f64)> = stats.iter().map(|(l, (_, q))| (*l, mean(q))).collect();
    let list = |xs: &[(&str, f64)]| {
        xs.iter()
            .map(|(l, v)| format!("{l} {}", f3(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (pmin, pmax) = pre.iter().fold((f64::INFINITY, 0.0f64), |(a, b), (_, v)| {
        (a.min(*v), b.max(*v))
    });
    claims.push(Claim {
        paper: "before the disturbance all learners are alike".into(),
        ours: format!(
            "RMS lateral error before vertex {} (m, mean over runs): {}; max/min = {}",
            d.from_vertex,
            list(&pre),
            f3(pmax / pmin)
        ),
        verdict: if pmax / pmin <= 1.5 {
            Verdict::Reproduced
        } else {
            Verdict::NotReproduced
        },
    });
    let worst = post.iter().fold(
        ("", f64::NEG_INFINITY),
        |a, (l, v)| if *v > a.1 { (l, *v) } else { a },
    );
    claims.push(Claim {
        paper: "after it `static` has the largest error".into(),
        ours: format!(
            "RMS lateral error from vertex {} on (m, mean over runs): {}",
            d.from_vertex,
            list(&post)
        ),
        verdict: if worst.0 == "static" {
            Verdict::Reproduced
        } else {
            Verdict::NotReproduced
        },
    });
    if let Some((_, q)) = stats.get("longterm").filter(|(_, q)| q.len() >= 2) {
        let later = mean(&q[1..]);
        let st = stats.get("static").map(|(_, q)| q[0]);
        let bad_first = st.is_none_or(|s| q[0] >= 0.8 * s);
        let improves = later < q[0];
        claims.push(Claim {
            paper: "`longterm` is bad on run 1 and improves over runs".into(),
            ours: format!(
                "longterm run 1 {} m{}, later runs mean {} m (last {} m)",
                f3(q[0]),
                st.map_or(String::new(), |s| format!(" (static run 1: {} m)", f3(s))),
                f3(later),
                f3(*q.last().expect("len >= 2"))
            ),
            verdict: match (bad_first, improves) {
                (true, true) => Verdict::Reproduced,
                (false, false) => Verdict::NotReproduced,
                _ => Verdict::Partly,
            },
        });
    }
    if let (Some((_, f)), Some((_, s))) = (stats.get("fast"), stats.get("static")) {
        claims.push(Claim {
            paper: "`fast` adapts within the run".into(),
            ours: format!(
                "run 1 after the disturbance: fast {} m vs static {} m",
                f3(f[0]),
                f3(s[0])
            ),
            verdict: if f[0] < s[0] {
                Verdict::Reproduced
            } else {
                Verdict::NotReproduced
            },
        });
    }
    if let Some((_, fs)) = stats.get("fastslow") {
        let best = post.iter().fold(
            ("", f64::INFINITY),
            |a, (l, v)| if *v < a.1 { (l, *v) } else { a },
        );
        // Convergence: the first run whose post-disturbance RMS is within 10 % of the learner's
        // own best run.
        let converged = |q: &[f64]| {
            let b = q.iter().copied().fold(f64::INFINITY, f64::min);
            q.iter()
                .position(|v| *v <= 1.1 * b)
                .map_or(q.len(), |i| i + 1)
        };
        let conv: Vec<String> = stats
            .iter()
            .map(|(l, (_, q))| format!("{l} run {}", converged(q)))
            .collect();
        let fs_conv = converged(fs);
        let fastest = stats.values().all(|(_, q)| converged(q) >= fs_conv);
        claims.push(Claim {
            paper: "`fastslow` has the lowest error and the fastest convergence".into(),
            ours: format!("lowest mean error after the disturbance: {} ({} m); within 10 % of own best by: {}", best.0, f3(best.1), conv.join(", ")),
            verdict: match (best.0 == "fastslow", fastest) {
                (true, true) => Verdict::Reproduced,
                (false, false) => Verdict::NotReproduced,
                _ => Verdict::Partly,
            },
        });
    }
    claims
}

/// Fig. 7 (VI-D).
pub fn fig7(unit: &ClosedLoopUnit) -> Vec<Claim> {
    let Ok(s) = unit.summaries() else {
        return Vec::new();
    };
    let rms_all = rms(unit
        .runs
        .iter()
        .flat_map(|r| r.lateral_error.iter().copied()));
    let max = s.iter().map(|r| r.max_lateral).fold(0.0, f64::max);
    let speed = mean(&s.iter().map(|r| r.mean_speed).collect::<Vec<_>>());
    let top = s.iter().map(|r| r.top_speed).fold(0.0, f64::max);
    let finished = s.iter().filter(|r| r.finished).count();
    vec![Claim {
        paper: "RMS lateral error near 0.25 m (max near 0.7 m) at an average speed near 1.6 m/s (top 2.7 m/s) with 3 m/s desired, or better".into(),
        ours: format!(
            "RMS lateral error {} m, max {} m, average speed {} m/s, top speed {} m/s over {} traverses ({finished} finished)",
            f3(rms_all),
            f3(max),
            f3(speed),
            f3(top),
            s.len()
        ),
        verdict: if rms_all <= 0.3 && speed >= 1.3 && finished == s.len() { Verdict::Reproduced } else { Verdict::NotReproduced },
    }]
}

/// Timing (VI-A).
pub fn timing(units: &[ClosedLoopUnit]) -> Vec<Claim> {
    let mut rows = Vec::new();
    let mut worst: f64 = 0.0;
    for u in units {
        let times: Vec<f64> = u
            .runs
            .iter()
            .flat_map(|r| r.step_time.iter().map(|t| t * 1e3))
            .collect();
        let mut sorted = times;
        sorted.sort_by(f64::total_cmp);
        let (m, p99) = (percentile(&sorted, 0.5), percentile(&sorted, 0.99));
        worst = worst.max(m);
        rows.push(format!(
            "{}/{}/{} {} ms (p99 {})",
            u.backend,
            u.learner,
            u.propagator,
            f3(m),
            f3(p99)
        ));
    }
    vec![Claim {
        paper: "70 ms per control step (3 SQP iterations, 30 steps) on an i7 laptop".into(),
        ours: format!(
            "median control step (backend/learner/propagator): {}",
            rows.join("; ")
        ),
        verdict: if worst < 70.0 {
            Verdict::Reproduced
        } else {
            Verdict::NotReproduced
        },
    }]
}

/// The claims as Markdown notes for an experiment's summary.
pub fn notes(claims: &[Claim], complete: bool, manifest: &Manifest) -> String {
    if !complete {
        return format!(
            "Shard {} of a sharded sweep: merge every shard with `fastslow merge` for the figures and the claims.",
            manifest.shard
        );
    }
    if claims.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## The paper's claims\n\n| claim (paper) | ours | verdict |\n|---|---|---|\n",
    );
    for c in claims {
        md.push_str(&format!(
            "| {} | {} | **{}** |\n",
            c.paper,
            c.ours,
            c.verdict.text()
        ));
    }
    md
}

/// REPRODUCTION.md / the top-level summary of `reproduce all`.
/// Figure links are `link_prefix` + `<experiment>/<figure>.png`.
pub fn top_summary(outcomes: &[Outcome], quick: bool, seconds: f64, link_prefix: &str) -> String {
    let mut md =
        String::from("# Reproduction of \"Learn Fast, Forget Slow\" on the simulated Grizzly\n\n");
    md.push_str(
        "Generated by `cargo run --release -- reproduce all`; every number below is computed from that run \
         (see each experiment's `summary.md`, tables and figures). The robot is the simulated Grizzly of \
         `crates/sim` (not the paper's 900 kg robot): where a claim does not reproduce, the reason is discussed \
         in README.md.\n\n",
    );
    if quick {
        md.push_str("> **Quick mode** (`--quick`): reduced runs and learners; these are not the paper's experiments.\n\n");
    }
    if seconds > 0.0 {
        md.push_str(&format!("Wall-clock time of this run: {seconds:.0} s.\n\n"));
    }
    md.push_str(
        "| experiment | claim (paper) | ours | verdict | figure |\n|---|---|---|---|---|\n",
    );
    for o in outcomes {
        let figs: Vec<String> = ["fig4", "fig5", "fig6", "fig7"]
            .iter()
            .filter(|f| o.dir.join(format!("{f}.png")).is_file())
            .map(|f| format!("[{f}]({link_prefix}{}/{f}.png)", o.name))
            .collect();
        if o.claims.is_empty() {
            md.push_str(&format!(
                "| {} | — | {} | — | {} |\n",
                o.name,
                if o.complete {
                    "no claim checked"
                } else {
                    "shard only"
                },
                figs.join(" ")
            ));
        }
        for c in &o.claims {
            md.push_str(&format!(
                "| {} | {} | {} | **{}** | {} |\n",
                o.name,
                c.paper,
                c.ours,
                c.verdict.text(),
                figs.join(" ")
            ));
        }
    }
    md
}
