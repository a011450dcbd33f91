//! Round trips: CSV → Log → Parquet → Log → CSV, and Table through Parquet and CSV.

mod common;

use std::collections::BTreeMap;

use common::TempDir;
use fastslow_io::{
    Column, ColumnType, IoError, Log, LogColumns, Table, Value, format_number, write_atomic,
};

fn sample_log() -> Log {
    let n = 12;
    let mut labels = BTreeMap::new();
    labels.insert(
        "config".to_owned(),
        (0..n)
            .map(|i| {
                if i < 6 {
                    "Nominal"
                } else {
                    "Loaded, \"6 bags\""
                }
                .to_owned()
            })
            .collect(),
    );
    let mut extras = BTreeMap::new();
    extras.insert(
        "omega_icp".to_owned(),
        (0..n)
            .map(|i| if i == 3 { f64::NAN } else { 0.1 * i as f64 })
            .collect(),
    );
    let cols = LogColumns {
        run: (0..n).map(|i| (i / 6) as i64).collect(),
        t: (0..n)
            .map(|i| (i % 6) as f64 * 0.1 + 1e-3 * (i as f64).sin())
            .collect(),
        v_cmd: (0..n).map(|i| 1.0 / (i as f64 + 3.0)).collect(),
        omega_cmd: (0..n).map(|i| -0.3 * i as f64).collect(),
        v: (0..n)
            .map(|i| {
                if i % 5 == 0 {
                    f64::NAN
                } else {
                    (i as f64).sqrt()
                }
            })
            .collect(),
        omega: (0..n)
            .map(|i| std::f64::consts::PI * i as f64 / 7.0)
            .collect(),
        segment: Some((0..n).map(|i| ((i % 6) / 3) as i64).collect()),
        vertex: Some((0..n).map(|i| 100 + i as i64).collect()),
        x: Some((0..n).map(|i| 1e-7 * i as f64).collect()),
        y: Some((0..n).map(|i| 12345.678 * i as f64).collect()),
        theta: Some(
            (0..n)
                .map(|i| if i == 2 { f64::NAN } else { -(i as f64) })
                .collect(),
        ),
        labels,
        extras,
    };
    Log::from_columns(cols).unwrap()
}

#[test]
fn log_round_trips_csv_parquet() {
    let dir = TempDir::new("rt");
    let log = sample_log();
    assert_eq!(log.missing.get("v"), 3);
    assert_eq!(log.blocks().count(), 4);
    let csv = dir.path("log.csv");
    log.write(&csv).unwrap();
    assert!(!dir.path("log.csv.tmp").exists());
    let from_csv = Log::read(&csv).unwrap();
    assert!(
        from_csv.data_eq(&log),
        "CSV round trip differs:\n{from_csv:?}\n{log:?}"
    );
    let pq = dir.path("log.parquet");
    from_csv.write(&pq).unwrap();
    let from_pq = Log::read(&pq).unwrap();
    assert!(from_pq.data_eq(&log), "Parquet round trip differs");
    assert_eq!(from_pq.sample_period, from_csv.sample_period);
    from_pq.write(dir.path("again.csv")).unwrap();
    assert_eq!(
        std::fs::read(&csv).unwrap(),
        std::fs::read(dir.path("again.csv")).unwrap()
    );
}

#[test]
fn drive_file_round_trips_through_parquet() {
    let Some(d) = common::drive_dir() else {
        println!("SKIPPED: DRIVE Warthog data not found");
        return;
    };
    let dir = TempDir::new("rt-drive");
    let log = Log::read(d.join("warthog_ice_windows.csv")).unwrap();
    let pq = dir.path("ice.parquet");
    log.write(&pq).unwrap();
    let back = Log::read(&pq).unwrap();
    assert!(back.data_eq(&log));
    println!(
        "ice windows: CSV {} bytes, Parquet {} bytes",
        std::fs::metadata(d.join("warthog_ice_windows.csv"))
            .unwrap()
            .len(),
        std::fs::metadata(&pq).unwrap().len()
    );
}

#[test]
fn invalid_in_memory_log_is_not_written() {
    let dir = TempDir::new("rt-bad");
    let mut log = sample_log();
    log.v.pop();
    let e = log.write(dir.path("bad.parquet")).unwrap_err();
    assert!(
        matches!(&e, IoError::LengthMismatch { column, .. } if column == "v"),
        "{e:?}"
    );
    assert!(!dir.path("bad.parquet").exists());
    let mut log = sample_log();
    log.t[4] = 0.45;
    let e = log.validate().unwrap_err();
    println!("{e}");
    assert!(
        matches!(e, IoError::NonUniformPeriod { run: 0, row: 5, .. }),
        "{e:?}"
    );
}

fn results() -> Table {
    Table::new()
        .with_column("learner", vec!["fast", "fastslow", "gp | exact"])
        .unwrap()
        .with_column("run", vec![1i64, 2, 3])
        .unwrap()
        .with_column("rmse", vec![0.25, 0.031_234_5, f64::NAN])
        .unwrap()
        .with_column("time_s", vec![123_456.7, 1.5e-4, 2.0])
        .unwrap()
}

#[test]
fn table_round_trips_and_stacks() {
    let dir = TempDir::new("table");
    let t = results();
    t.write_parquet(dir.path("a.parquet")).unwrap();
    let back = Table::read_parquet(dir.path("a.parquet")).unwrap();
    assert_eq!(back.names(), t.names());
    assert_eq!(back.str("learner"), t.str("learner"));
    assert_eq!(back.i64("run"), t.i64("run"));
    let (a, b) = (back.f64("rmse").unwrap(), t.f64("rmse").unwrap());
    assert!(a[..2] == b[..2] && a[2].is_nan());
    t.write(dir.path("a.csv")).unwrap();
    let text = std::fs::read_to_string(dir.path("a.csv")).unwrap();
    assert!(text.starts_with("learner,run,rmse,time_s\n"), "{text}");

    let stacked = Table::vstack(&[t.clone(), back.clone(), t.clone()]).unwrap();
    assert_eq!(stacked.n_rows(), 9);
    assert_eq!(stacked.i64("run").unwrap()[3..6], [1, 2, 3]);
    let other = Table::new().with_column("learner", vec!["x"]).unwrap();
    let e = Table::vstack(&[t.clone(), other]).unwrap_err();
    assert!(
        matches!(e, IoError::Schema { .. }) && e.to_string().contains("table 2"),
        "{e}"
    );
}

#[test]
fn table_building_checks_shape() {
    let mut t = Table::with_schema(&[
        ("name", ColumnType::Str),
        ("n", ColumnType::I64),
        ("x", ColumnType::F64),
    ])
    .unwrap();
    t.push_row(&[Value::from("a"), Value::from(3i64), Value::from(0.5)])
        .unwrap();
    t.push_row(&["b".into(), 4usize.into(), 1.5.into()])
        .unwrap();
    assert_eq!(t.n_rows(), 2);
    assert!(matches!(
        t.push_row(&[Value::from(1.0), Value::from(3i64), Value::from(0.5)]),
        Err(IoError::Schema { .. })
    ));
    assert!(matches!(
        t.push_row(&[Value::from("c")]),
        Err(IoError::Schema { .. })
    ));
    assert!(matches!(
        t.push_column("y", vec![1.0]),
        Err(IoError::LengthMismatch { .. })
    ));
    assert!(matches!(
        t.push_column("x", vec![1.0, 2.0]),
        Err(IoError::DuplicateColumn { .. })
    ));
    assert_eq!(t.column("n"), Some(&Column::I64(vec![3, 4])));
}

#[test]
fn markdown_formats_numbers() {
    let md = results().to_markdown();
    println!("{md}");
    let lines: Vec<&str> = md.lines().collect();
    assert_eq!(lines.len(), 5);
    assert_eq!(lines[0], "| learner     | run |    rmse |  time_s |");
    assert_eq!(lines[1], "| ----------- | --: | ------: | ------: |");
    assert_eq!(lines[2], "| fast        |   1 |    0.25 | 1.235e5 |");
    assert_eq!(lines[3], "| fastslow    |   2 | 0.03123 |  1.5e-4 |");
    assert_eq!(lines[4], "| gp \\| exact |   3 |     NaN |       2 |");
    for (x, s) in [
        (0.0, "0"),
        (1.0, "1"),
        (-2.5, "-2.5"),
        (1234.44, "1234"),
        (0.001, "0.001"),
        (99999.0, "99999"),
        (1e5, "1e5"),
        (f64::INFINITY, "inf"),
    ] {
        assert_eq!(format_number(x), s, "{x}");
    }
}

#[test]
fn write_atomic_replaces_whole_file() {
    let dir = TempDir::new("atomic");
    let p = dir.path("sub/dir/out.json");
    write_atomic(&p, b"{\"a\": 1}").unwrap();
    write_atomic(&p, b"{}").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"{}");
    assert!(!dir.path("sub/dir/out.json.tmp").exists());
}
