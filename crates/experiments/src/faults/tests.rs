//! One closed-loop run per fault kind of the shipped `faults` scenario (quick: one replicate),
//! and the scenario names of the plant's event lists.

use super::*;
use crate::closed_loop::ClosedLoopRun;
use crate::drive::run_closed_loop_unit;
use crate::scenario::Scenario;

/// Largest |lateral error| a run may keep from [`crate::closed_loop::RECOVERY_S`] after its
/// last faulty step for the robot to count as recovered (m): the fault-free run on this course
/// stays below a tenth of it.
const RECOVERED_M: f64 = 0.3;

/// Run 1 of replicate 0 of the `faults` setting whose faults are `kind` (`none`: no fault).
fn run(kind: &str) -> ClosedLoopRun {
    let s = Scenario::builtin("faults").unwrap().quick().unwrap();
    let id = format!("faults={kind}");
    let u = s
        .units()
        .into_iter()
        .find(|u| s.setting(u).id == id)
        .unwrap_or_else(|| panic!("no setting {id}"));
    let mut unit = run_closed_loop_unit(&s, &u).unwrap();
    let r = unit.runs.remove(0);
    let sum = crate::closed_loop::ClosedLoopUnit {
        runs: vec![r.clone()],
        ..Default::default()
    }
    .summaries()
    .unwrap()
    .remove(0);
    eprintln!("{kind}: {sum:?}, faults {:?}", r.fault_steps);
    r
}

/// What every run must show: commands finite and within limits, the log as long as the run.
fn common(r: &ClosedLoopRun) {
    assert!(r.commands_ok(), "commands out of limits or not finite");
    assert_eq!(r.steps.faults.len(), r.vertex.len());
    assert!(r.command_limits.iter().all(|l| *l > 0.0));
}

/// The robot recovered: back on the path after the fault, and the path completed.
fn recovered(r: &ClosedLoopRun) {
    let e = r.recovery_max_lateral();
    assert!(e < RECOVERED_M, "not recovered: {e} m after the fault");
    assert!(r.finished, "did not finish the path");
}

fn steps_of(r: &ClosedLoopRun, kind: &str) -> usize {
    r.fault_steps.get(kind).copied().unwrap_or(0)
}

#[test]
fn no_fault_baseline() {
    let r = run("none");
    common(&r);
    assert!(r.fault_steps.is_empty() && r.steps.faults.iter().all(String::is_empty));
    assert_eq!((r.predicted_steps, r.stops, r.learner_fallbacks), (0, 0, 0));
    recovered(&r);
    // The bound of `recovered` is loose for this course: the fault-free run stays well inside.
    assert!(r.recovery_max_lateral() < RECOVERED_M / 3.0);
}

#[test]
fn nan_measurements_are_bridged_by_the_prediction() {
    let r = run("nan-measurement");
    common(&r);
    // 20 steps in the window, each NaN with probability 0.5.
    let n = steps_of(&r, "nan-measurement");
    assert!((3..=17).contains(&n), "{n} NaN measurements");
    assert!(r.predicted_steps >= 1 && r.predicted_steps <= n);
    recovered(&r);
}

#[test]
fn missing_measurements_stop_the_robot_then_it_recovers() {
    let r = run("missing-measurement");
    common(&r);
    assert_eq!(steps_of(&r, "missing-measurement"), 20);
    // Every missing measurement replaced; five steps bridged by the prediction
    // (`max_predicted_steps`), then stops until the measurements return.
    assert_eq!(r.predicted_steps, 20);
    assert_eq!(r.stops, 15);
    recovered(&r);
}

#[test]
fn dropouts_are_counted_and_survived() {
    let r = run("dropout");
    common(&r);
    assert_eq!(steps_of(&r, "dropout"), 10);
    recovered(&r);
}

#[test]
fn a_localisation_jump_of_one_metre_is_recovered_from() {
    let r = run("localisation-jump");
    common(&r);
    assert_eq!(steps_of(&r, "localisation-jump"), 30);
    recovered(&r);
}

#[test]
fn a_stuck_actuator_is_recovered_from() {
    let r = run("actuator-stuck");
    common(&r);
    assert_eq!(steps_of(&r, "actuator-stuck"), 10);
    recovered(&r);
}

#[test]
fn a_saturated_actuator_is_recovered_from() {
    let r = run("actuator-saturation");
    common(&r);
    assert_eq!(steps_of(&r, "actuator-saturation"), 40);
    recovered(&r);
}

#[test]
fn a_sudden_payload_change_is_counted_once() {
    let r = run("payload-change");
    common(&r);
    assert_eq!(steps_of(&r, "payload-change"), 1);
    let k = r
        .steps
        .faults
        .iter()
        .position(|f| f == "payload-change")
        .unwrap();
    assert_eq!(k, 80, "the change at 8 s is on step 80");
    recovered(&r);
}

#[test]
fn qp_time_outs_fall_back_and_flag_the_run() {
    let r = run("qp-time-limit");
    common(&r);
    assert!(r.qp_status.contains_key("time_limit"), "{:?}", r.qp_status);
    // The solver never delivers: the robot stays at rest (stopped safely), flagged in the
    // summary (and failing `run` unless the scenario expects it).
    assert!(!r.finished && r.speed.iter().all(|v| v.abs() < 0.05));
    assert!(r.fallbacks as f64 / r.vertex.len() as f64 > crate::report::FALLBACK_FLAG_FRACTION);
}

#[test]
fn qp_iteration_limits_fall_back_and_flag_the_run() {
    let r = run("qp-iteration-limit");
    common(&r);
    assert!(
        r.qp_status.contains_key("max_iterations"),
        "{:?}",
        r.qp_status
    );
    // The solver never delivers: the robot stays at rest (stopped safely), flagged in the
    // summary (and failing `run` unless the scenario expects it).
    assert!(!r.finished && r.speed.iter().all(|v| v.abs() < 0.05));
    assert!(r.fallbacks as f64 / r.vertex.len() as f64 > crate::report::FALLBACK_FLAG_FRACTION);
}

#[test]
fn a_learner_error_falls_back_to_the_static_prior() {
    let r = run("learner-error");
    common(&r);
    assert_eq!(steps_of(&r, "learner-error"), 40);
    assert_eq!(r.learner_fallbacks, 40);
    recovered(&r);
}

fn doc(text: &str) -> toml::Table {
    toml::from_str(text).unwrap()
}

#[test]
fn faults_and_patches_go_where_they_act() {
    let f = std::path::Path::new("s.toml");
    let (d, learner) = normalise(
        f,
        &doc(r#"
[[faults]]
kind = "dropout"
at_s = 1.0
duration_s = 2.0
[[faults]]
kind = "learner-error"
at_s = 3.0
duration_s = 1.0
[[faults]]
kind = "qp-iteration-limit"
max_iter = 7
[[faults]]
kind = "payload-change"
at_s = 4.0
configuration = "loaded"
[disturbance]
factor = 0.5
from_vertex = 10
[[disturbance.patches]]
from = 3
to = 9
omega_factor = 0.5
"#),
    )
    .unwrap();
    assert_eq!(
        learner,
        vec![LearnerFault {
            at_s: 3.0,
            duration_s: 1.0
        }]
    );
    assert!(!d.contains_key("faults"));
    let plant = d["plant"].as_table().unwrap();
    assert_eq!(plant["faults"].as_array().unwrap().len(), 1);
    assert_eq!(plant["payload_changes"].as_array().unwrap().len(), 1);
    assert_eq!(plant["patches"].as_array().unwrap().len(), 1);
    assert_eq!(d["controller"]["qp"]["max_iter"].as_integer(), Some(7));
    assert!(d["disturbance"].as_table().unwrap().contains_key("factor"));
    // Both names of one list, unknown fields, a missing kind: one clear error each.
    for (text, expect) in [
        (
            r#"
[[faults]]
kind = "dropout"
at_s = 1.0
duration_s = 1.0
[[plant.faults]]
kind = "dropout"
at_s = 1.0
duration_s = 1.0"#,
            "give them once",
        ),
        (
            "[[disturbance.patches]]\nfrom = 1\nto = 2\n[[plant.patches]]\nfrom = 1\nto = 2",
            "two names",
        ),
        ("[[faults]]\nat_s = 1.0", "`faults[0].kind`"),
        (
            r#"
[[faults]]
kind = "learner-error"
at_s = 1.0
duration_s = 1.0
factor = 2"#,
            "`faults[0].factor` is not a field",
        ),
        (
            r#"
[[faults]]
kind = "learner-error"
at_s = 1.0
duration_s = 0"#,
            "`faults[0].duration_s`",
        ),
        (
            "[[faults]]\nkind = \"qp-iteration-limit\"\nmax_iter = 0",
            "max_iter",
        ),
        ("faults = 3", "list of tables"),
    ] {
        let e = normalise(f, &doc(text)).unwrap_err().to_string();
        assert!(e.contains(expect), "{text}: {e}");
    }
}

#[test]
fn a_scenario_with_faults_checks_them_and_keeps_the_old_names() {
    let base = Scenario::builtin_text("faults").unwrap();
    let s = Scenario::from_toml_str(base, std::path::Path::new("faults.toml")).unwrap();
    assert_eq!(s.settings.len(), 11);
    let ids: Vec<&str> = s.settings.iter().map(|x| x.id.as_str()).collect();
    assert!(
        ids.contains(&"faults=none") && ids.contains(&"faults=learner-error"),
        "{ids:?}"
    );
    let qp = s
        .settings
        .iter()
        .find(|x| x.id == "faults=qp-iteration-limit")
        .unwrap();
    assert_eq!(qp.controller.qp.max_iter, 2);
    // A bad fault in one setting is named before anything runs.
    let bad = base.replace("max_iter = 2", "max_iter = -2");
    let e = Scenario::from_toml_str(&bad, std::path::Path::new("faults.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("faults[0].max_iter"), "{e}");
    // The older `[[plant.faults]]` still works.
    let old = Scenario::builtin_text("fig5").unwrap().replace(
        "[controller]",
        "[[plant.faults]]\nkind = \"dropout\"\nat_s = 1.0\nduration_s = 1.0\n\n[controller]",
    );
    let s = Scenario::from_toml_str(&old, std::path::Path::new("old.toml")).unwrap();
    assert_eq!(s.base_setting().plant.faults.len(), 1);
    // `[[disturbance.patches]]` next to `[disturbance]`, and the older `[[plant.patches]]`.
    let patch = "from = 25\nto = 40\nomega_factor = 0.5\n";
    let fig5 = Scenario::builtin_text("fig5").unwrap();
    for (text, name) in [
        (
            fig5.replace(
                "[controller]",
                &format!("[[disturbance.patches]]\n{patch}\n[controller]"),
            ),
            "new.toml",
        ),
        (
            fig5.replace(
                "[controller]",
                &format!("[[plant.patches]]\n{patch}\n[controller]"),
            ),
            "old.toml",
        ),
    ] {
        let s = Scenario::from_toml_str(&text, std::path::Path::new(name)).unwrap();
        assert_eq!(s.base_setting().plant.patches.len(), 1, "{name}");
        assert_eq!(s.disturbance().unwrap().factor, 0.5, "{name}");
    }
}
