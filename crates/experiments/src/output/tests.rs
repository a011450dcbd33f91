use super::*;
use crate::scenario::{Scenario, UnitSpec};
use crate::testutil::scratch_dir;
use crate::{Shard, run_units};

/// A result row per unit: (unit, learner, metric) with a metric derived from the seed.
fn table_of(units: &[UnitSpec]) -> Table {
    Table::new()
        .with_column(
            UNIT_COLUMN,
            units.iter().map(|u| u.id.clone()).collect::<Vec<_>>(),
        )
        .unwrap()
        .with_column(
            "learner",
            units.iter().map(|u| u.learner.clone()).collect::<Vec<_>>(),
        )
        .unwrap()
        .with_column(
            "metric",
            units
                .iter()
                .map(|u| (u.seed % 1000) as f64 / 10.0)
                .collect::<Vec<_>>(),
        )
        .unwrap()
}

/// Runs `shard` of `s` into `root/<name>/` as the command would: unit files, table, manifest.
fn run_shard(s: &Scenario, shard: Shard, root: &Path) {
    let dir = root.join(&s.name);
    let mine = shard.select(s.units());
    run_units(
        &mine,
        2,
        &dir,
        |u: &UnitSpec| -> std::result::Result<u64, String> { Ok(u.seed) },
    )
    .unwrap();
    let m = Manifest::new(s, shard, &mine);
    write_experiment(&dir, &table_of(&mine), &[], &m, "").unwrap();
}

#[test]
fn merged_shards_equal_the_unsharded_run() {
    let s = Scenario::builtin("timing").unwrap().quick().unwrap();
    let root = scratch_dir("merge-ok");
    let shard_dirs: Vec<PathBuf> = (1..=3).map(|k| root.join(format!("shards/{k}"))).collect();
    for (k, d) in shard_dirs.iter().enumerate() {
        run_shard(
            &s,
            Shard {
                index: k + 1,
                count: 3,
            },
            d,
        );
    }
    let out = root.join("merged");
    let merged = merge(&shard_dirs, &out, false).unwrap();
    assert_eq!(merged.len(), 1);
    let m = &merged[0];
    assert_eq!(m.name, "timing");
    assert_eq!(m.units, s.units().len());
    assert_eq!(m.manifest.shard, "1/1");
    // Same table as one unsharded run, row order included.
    assert_eq!(m.table, table_of(&s.units()));
    assert_eq!(
        Table::read_parquet(out.join("timing/table.parquet")).unwrap(),
        m.table
    );
    assert!(out.join("timing/table.csv").is_file());
    assert_eq!(Manifest::read(&out.join("timing")).unwrap(), m.manifest);
    // Every unit file was copied and reads back.
    for u in s.units() {
        assert_eq!(
            crate::harness::read_unit::<u64>(&m.dir, &u.id, &u.fingerprint),
            Some(u.seed)
        );
    }
    // Merging experiment folders directly (not shard roots) gives the same.
    let direct: Vec<PathBuf> = shard_dirs.iter().map(|d| d.join("timing")).collect();
    let again = merge(&direct, &root.join("merged2"), false).unwrap();
    assert_eq!(again[0].table, m.table);
}

#[test]
fn a_missing_shard_is_named() {
    let s = Scenario::builtin("timing").unwrap().quick().unwrap();
    let root = scratch_dir("merge-missing");
    let dirs: Vec<PathBuf> = (1..=2).map(|k| root.join(format!("s{k}"))).collect();
    run_shard(&s, Shard { index: 1, count: 2 }, &dirs[0]);
    let e = merge(&dirs[..1], &root.join("out"), false)
        .unwrap_err()
        .to_string();
    let second = Shard { index: 2, count: 2 }.select(s.units());
    assert!(e.contains("incomplete") && e.contains(&second[0].id), "{e}");
}

#[test]
fn conflicting_units_and_scenarios_are_refused() {
    let s = Scenario::builtin("timing").unwrap().quick().unwrap();
    let root = scratch_dir("merge-conflict");
    let (a, b) = (root.join("a"), root.join("b"));
    run_shard(&s, Shard::ALL, &a);
    run_shard(&s, Shard::ALL, &b);
    let (id, fp) = (&s.units()[0].id, &s.units()[0].fingerprint);
    std::fs::write(
        crate::harness::unit_path(&b.join("timing"), id),
        format!("{{\"unit\":\"{id}\",\"fingerprint\":\"{fp}\",\"result\":1}}"),
    )
    .unwrap();
    let e = merge(&[a.clone(), b.clone()], &root.join("out"), false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(id.as_str()) && e.contains("different results"),
        "{e}"
    );

    let other = s
        .with_overrides(&crate::scenario::Overrides {
            seed: Some(99),
            ..s.overrides.clone()
        })
        .unwrap();
    let c = root.join("c");
    run_shard(&other, Shard::ALL, &c);
    let e = merge(&[a.clone(), c], &root.join("out2"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("different versions of scenario `timing`"), "{e}");

    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = merge(&[empty], &root.join("out3"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no experiment results"), "{e}");

    // A stale unit (made under other settings) is refused, and nothing is written.
    std::fs::write(
        crate::harness::unit_path(&b.join("timing"), id),
        format!("{{\"unit\":\"{id}\",\"fingerprint\":\"0\",\"result\":1}}"),
    )
    .unwrap();
    let out4 = root.join("out4");
    let e = merge(&[b], &out4, false).unwrap_err().to_string();
    assert!(e.contains("other settings"), "{e}");
    assert!(!out4.join("timing").exists(), "a refused merge wrote files");
    // A merge over a folder that holds results needs `force`.
    let out5 = root.join("out5");
    merge(std::slice::from_ref(&a), &out5, false).unwrap();
    let e = merge(std::slice::from_ref(&a), &out5, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--force"), "{e}");
    merge(&[a], &out5, true).unwrap();
}

#[test]
fn summary_embeds_figures_and_the_table() {
    let s = Scenario::builtin("fig6").unwrap();
    let dir = scratch_dir("summary");
    let figs =
        crate::plot::fig6_rms_per_run(&dir, "fig6", &crate::plot::tests::fig6_data()).unwrap();
    let m = Manifest::new(&s, Shard::ALL, &s.units());
    let files = write_experiment(
        &dir,
        &table_of(&s.units()),
        &[figs],
        &m,
        "Claim (3): holds.",
    )
    .unwrap();
    let md = std::fs::read_to_string(&files.summary).unwrap();
    assert!(md.starts_with("# fig6: RMS lateral error per run"), "{md}");
    assert!(
        md.contains("![fig6](fig6.png)") && md.contains("[SVG](fig6.svg)"),
        "{md}"
    );
    assert!(md.contains("Claim (3): holds."));
    assert!(
        md.contains("| unit ") && md.contains("fig6-fastslow-ekf-osqp-r0"),
        "{md}"
    );
    assert!(md.contains("fastslow reproduce fig6"));
    assert!(!md.contains("Quick mode"));
    assert!(files.parquet.is_file() && files.csv.is_file() && files.manifest.is_file());
}
