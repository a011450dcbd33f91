//! Prior windup on a long low-excitation straight, with and without `prior_floor`
//! (`Nig::adapt_with_floor`): the weight standard deviations of the rotational model handed to
//! the controller after 40 s.

use fastslow_learn::{
    ActuatorLearner, ActuatorSample, BlrKind, BlrLearner, LearnerConfig, ModelQuery,
};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.1;

/// A 40 s straight at 10 Hz: turn-rate commands of ±0.005 rad/s (steering corrections), the
/// true yaw a first-order lag (gain 0.8, τ 0.3 s), a gyro with 0.01 rad/s noise, rates from
/// differenced measurements.
fn straight(seed: u64) -> Vec<ActuatorSample> {
    let mut rng = StdRng::seed_from_u64(seed);
    let gyro = Normal::new(0.0, 0.01).unwrap();
    let a = (-DT / 0.3f64).exp();
    let mut omega = 0.0;
    let mut meas = gyro.sample(&mut rng);
    (0..400)
        .map(|k| {
            let t = k as f64 * DT;
            let cmd = 0.005 * (0.5 * t).sin();
            omega = a * omega + (1.0 - a) * 0.8 * cmd;
            let next = omega + gyro.sample(&mut rng);
            let s = ActuatorSample {
                vertex: None,
                v: None,
                omega: Some((Vector2::new(cmd, meas), (next - meas) / DT)),
            };
            meas = next;
            s
        })
        .collect()
}

fn sigma_w(l: &mut BlrLearner) -> (f64, f64) {
    let m = l.model(&ModelQuery::default()).unwrap().omega;
    (m.w_cov[(0, 0)].sqrt(), m.w_cov[(1, 1)].sqrt())
}

/// Without a floor the weight standard deviations grow several-fold over 40 s; with
/// `prior_floor` φ they stay within the bound $\sigma_{w,i}^2 \le (b/a)(V_0)_{ii}/\phi$ and the
/// model is the paper's until $c^t < \phi$.
#[test]
fn prior_floor_stops_windup_on_a_straight() {
    let data = straight(4);
    let mut rows = Vec::new();
    for floor in [0.0, 0.1, 0.25, 0.5] {
        let cfg = LearnerConfig {
            prior_floor: floor,
            ..Default::default()
        };
        let mut l = BlrLearner::new(BlrKind::Fast, &cfg).unwrap();
        l.start_run();
        let s0 = sigma_w(&mut l);
        let mut at = Vec::new();
        for (k, s) in data.iter().enumerate() {
            l.observe(s).unwrap();
            if (k + 1) % 100 == 0 {
                at.push(sigma_w(&mut l));
            }
        }
        rows.push((
            floor,
            s0,
            at,
            l.model(&ModelQuery::default()).unwrap().omega,
        ));
    }
    for (floor, s0, at, _) in &rows {
        let fmt: Vec<String> = at
            .iter()
            .map(|(a, b)| format!("({a:.3}, {b:.3})"))
            .collect();
        println!(
            "prior_floor {floor}: σ_w at 0 s ({:.3}, {:.3}); at 10/20/30/40 s {}",
            s0.0,
            s0.1,
            fmt.join(" ")
        );
    }
    let cfg = LearnerConfig::default();
    let v0 = cfg.prior(fastslow_learn::Axis::Omega).unwrap();
    let (s0, paper_end) = (rows[0].1, rows[0].2[3]);
    assert!(
        paper_end.0 > 2.0 * s0.0,
        "no windup in this sequence: {paper_end:?}"
    );
    for (floor, _, at, m) in &rows[1..] {
        let end = at[3];
        assert!(
            end.0 < paper_end.0 && end.1 < paper_end.1,
            "{floor}: {end:?}"
        );
        let bound = |i: usize| (m.noise_var * v0.cov_factor()[(i, i)] / floor).sqrt();
        assert!(
            end.0 <= bound(0) * 1.0001 && end.1 <= bound(1) * 1.0001,
            "{floor}: {end:?}"
        );
    }
    // At 10 s c^t = 0.37 is above every floor tried but 0.5: those models are the paper's.
    assert_eq!(rows[1].2[0], rows[0].2[0]);
    assert_eq!(rows[2].2[0], rows[0].2[0]);
    assert_ne!(rows[3].2[0], rows[0].2[0]);
}
