//! Golden fingerprints of the default plant: the paper's figures depend on the plant's exact
//! random stream, so the default settings (and the legacy `Disturbance`, latency, every
//! configuration) must stay bit-identical as new features are added. The pinned numbers were
//! computed with the plant before disturbance patches, payload changes and faults existed.

use fastslow_dynamics::Input;
use fastslow_sim::{
    Configuration, Course, Disturbance, Plant, PlantConfig, PurePursuit, simulate_runs,
};

/// FNV-1a over the bits of every logged field and the true state of a hand-driven run.
fn fnv(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn follower_fingerprint(course: &Course, base: &PlantConfig) -> u64 {
    let configs = [Configuration::Nominal, Configuration::LoadedOversteer];
    let samples = simulate_runs(course, &configs, base, &PurePursuit::new(2.0), 300.0).unwrap();
    fnv(samples.iter().flat_map(|s| {
        [s.t, s.v_cmd, s.omega_cmd, s.v, s.omega, s.x, s.y, s.theta]
            .map(f64::to_bits)
            .into_iter()
            .chain([s.vertex as u64, u64::from(s.run)])
    }))
}

fn stepped_fingerprint(course: &Course, cfg: PlantConfig) -> u64 {
    let mut plant = Plant::new(course, cfg).unwrap();
    let mut words = Vec::new();
    for k in 0..400 {
        let cmd = Input::new(1.5 + (k as f64 * 0.05).sin(), 0.8 * (k as f64 * 0.13).cos());
        let info = plant.step(cmd).unwrap();
        words.extend(info.applied.iter().map(|x| x.to_bits()));
        words.push(info.omega_factor.to_bits());
        words.push(info.vertex as u64);
        words.extend(plant.true_state().iter().map(|x| x.to_bits()));
        words.extend(plant.measure().iter().map(|x| x.to_bits()));
    }
    fnv(words)
}

#[test]
fn default_plant_is_bit_identical_to_the_pinned_runs() {
    let circle = Course::circle();
    let fig4 = Course::fig4();
    let got = [
        follower_fingerprint(
            &fig4,
            &PlantConfig {
                seed: 7,
                ..PlantConfig::default()
            },
        ),
        follower_fingerprint(
            &circle,
            &PlantConfig {
                seed: 8,
                disturbance: Some(Disturbance::ice_patch()),
                ..PlantConfig::default()
            },
        ),
        stepped_fingerprint(&circle, PlantConfig::default()),
        stepped_fingerprint(
            &circle,
            PlantConfig {
                latency: true,
                configuration: Configuration::LoadedUndersteer,
                disturbance: Some(Disturbance {
                    from_vertex: 20,
                    omega_factor: 0.7,
                }),
                seed: 99,
                ..PlantConfig::default()
            },
        ),
    ];
    let pinned: [u64; 4] = [
        0x4542_1539_b2b3_bcd9,
        0x3a50_8e3c_4096_69a2,
        0xdd81_e23c_b293_f5db,
        0xd423_bc75_6c1f_3011,
    ];
    assert_eq!(got, pinned);
}
