//! Wall time of the multi-step evaluation ([`fastslow_learn::evaluate_with`], `fastslow eval`)
//! of `fastslow` over many runs of the learn bench's data (30 s runs at 10 Hz, yaw gain 1.3
//! or 0.7 alternating, 50 vertices): `cargo run --release --example eval_scale -p
//! fastslow-learn -- RUNS`.

use fastslow_learn::{Axis, Block, LearnerConfig, evaluate_sequence};
use std::time::Instant;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn block(run: i64, rng: &mut Lcg) -> Block {
    let gain = if run.rem_euclid(2) == 0 { 1.3 } else { 0.7 };
    let (a_v, a_w) = ((-0.1f64 / 0.5).exp(), (-0.1f64 / 0.3).exp());
    let (mut v, mut w) = (0.0, 0.0);
    let mut b = Block {
        run,
        segment: 0,
        vertex: Some(Vec::new()),
        ..Block::default()
    };
    for k in 0..300u32 {
        let t = f64::from(k) * 0.1;
        let (vc, wc) = (
            1.5 + 0.3 * (0.2 * t).sin(),
            0.3 * (0.3 * t).sin() + 0.1 * (1.3 * t).sin(),
        );
        if let Some(x) = b.vertex.as_mut() {
            x.push(k / 6);
        }
        b.v_cmd.push(vc);
        b.omega_cmd.push(wc);
        b.v.push(v + 0.005 * rng.next());
        b.omega.push(w + 0.005 * rng.next());
        v = a_v * v + (1.0 - a_v) * 0.98 * vc;
        w = a_w * w + (1.0 - a_w) * gain * wc;
    }
    b
}

fn main() {
    let n: i64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(400);
    let mut rng = Lcg(3);
    let blocks: Vec<Block> = (0..n).map(|r| block(r, &mut rng)).collect();
    let t = Instant::now();
    let m = evaluate_sequence(
        &blocks,
        "fastslow",
        &LearnerConfig::default(),
        Axis::Omega,
        30,
        0.1,
    )
    .unwrap();
    let last = m.last().unwrap();
    println!(
        "{n} runs: eval {:.1} s; last run mean accepted {:.0}, M-RMSE {:.4}",
        t.elapsed().as_secs_f64(),
        last.mean_accepted,
        last.mrmse.median
    );
}
