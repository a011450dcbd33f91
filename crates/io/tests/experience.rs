//! The experience file: round trips, and corrupt, truncated or incompatible files.

mod common;

use common::TempDir;
use fastslow_io::{
    EXPERIENCE_FORMAT_VERSION, ExperienceFile, IoError, StatColumns, Table, VertexStats,
};

fn stats(seed: f64, n: usize) -> StatColumns {
    let mut s = StatColumns::default();
    for i in 0..n {
        let x = seed + i as f64;
        // Values with full mantissas, so that a lossy round trip would show.
        s.push([
            x / 3.0,
            x * x / 7.0,
            -x / 11.0,
            -x / 11.0 + 1e-17,
            x.sqrt(),
            x.sin(),
            -x.cos(),
            x.exp() / 1e3,
        ]);
    }
    s
}

fn sample() -> ExperienceFile {
    let mut f = ExperienceFile {
        store_version: 3,
        ..ExperienceFile::default()
    };
    f.runs.run = vec![0, 1, 5];
    f.runs.valid = vec![true, false, true];
    f.runs.total = stats(0.5, 3);
    f.vertices = VertexStats {
        run: vec![0, 0, 0, 5, 5],
        vertex: vec![0, 1, 2, 40, u32::MAX],
        stats: stats(2.25, 5),
    };
    f.points.run = vec![6, 6, 6, 6];
    f.points.vertex = vec![Some(3), None, Some(u32::MAX), Some(0)];
    f.points.x0 = vec![0.1, 0.2, -0.3, 1e-300];
    f.points.x1 = vec![1.0 / 3.0, 2.0, 3.0, -0.0];
    f.points.y = vec![9.0, 8.5, f64::MAX, f64::MIN_POSITIVE];
    f
}

#[test]
fn experience_round_trips_bit_for_bit() {
    let dir = TempDir::new("exp-rt");
    let p = dir.path("omega.parquet");
    let f = sample();
    f.write(&p).unwrap();
    let back = ExperienceFile::read(&p).unwrap();
    assert_eq!(back, f);
    for (a, b) in back
        .vertices
        .stats
        .columns()
        .iter()
        .zip(f.vertices.stats.columns())
    {
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    // An empty store round-trips too (the `meta` row carries the versions).
    let empty = ExperienceFile {
        store_version: 9,
        ..ExperienceFile::default()
    };
    empty.write(&p).unwrap();
    assert_eq!(ExperienceFile::read(&p).unwrap(), empty);
    // Nothing but the file is left in the folder (atomic write).
    assert_eq!(std::fs::read_dir(&dir.0).unwrap().count(), 1);
}

#[test]
fn invalid_contents_are_not_written() {
    let dir = TempDir::new("exp-invalid");
    let p = dir.path("x.parquet");
    let mut f = sample();
    f.vertices.stats.ytly[2] = f64::NAN;
    let e = f.write(&p).unwrap_err();
    assert!(
        e.to_string().contains("vertex entry 3, column `ytly`"),
        "{e}"
    );
    let mut f = sample();
    f.runs.run[2] = 0;
    assert!(
        f.validate()
            .unwrap_err()
            .to_string()
            .contains("more than once")
    );
    let mut f = sample();
    f.vertices.run[0] = 42;
    assert!(
        f.validate()
            .unwrap_err()
            .to_string()
            .contains("run 42 has no `run` record")
    );
    let mut f = sample();
    f.points.y.pop();
    assert!(
        f.validate()
            .unwrap_err()
            .to_string()
            .contains("`y` has 3 entries")
    );
    assert!(!p.exists());
}

#[test]
fn truncated_or_garbage_files_are_clear_errors() {
    let dir = TempDir::new("exp-corrupt");
    let p = dir.path("good.parquet");
    sample().write(&p).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    for (name, data) in [
        ("half.parquet", bytes[..bytes.len() / 2].to_vec()),
        ("head.parquet", bytes[..bytes.len() - 9].to_vec()),
        ("empty.parquet", Vec::new()),
        ("text.parquet", b"run,t\n1,2\n".to_vec()),
    ] {
        let q = dir.path(name);
        std::fs::write(&q, &data).unwrap();
        let e = ExperienceFile::read(&q).unwrap_err();
        assert!(matches!(e, IoError::Format { .. }), "{name}: {e:?}");
        assert!(e.to_string().contains(name), "{e}");
    }
    let e = ExperienceFile::read(dir.path("absent.parquet")).unwrap_err();
    assert!(matches!(e, IoError::Io { .. }), "{e:?}");
}

#[test]
fn another_version_or_a_missing_column_is_refused() {
    let dir = TempDir::new("exp-version");
    let p = dir.path("v2.parquet");
    Table::new()
        .with_column("kind", vec!["meta"])
        .unwrap()
        .with_column("format_version", vec![EXPERIENCE_FORMAT_VERSION + 1])
        .unwrap()
        .write_parquet(&p)
        .unwrap();
    let e = ExperienceFile::read(&p).unwrap_err();
    assert!(
        matches!(e, IoError::WrongVersion { found, expected, .. } if found == expected + 1),
        "{e:?}"
    );
    assert!(e.to_string().contains("format version 2"), "{e}");

    let p = dir.path("short.parquet");
    Table::new()
        .with_column("kind", vec!["meta"])
        .unwrap()
        .with_column("format_version", vec![EXPERIENCE_FORMAT_VERSION])
        .unwrap()
        .with_column("store_version", vec![1i64])
        .unwrap()
        .write_parquet(&p)
        .unwrap();
    let e = ExperienceFile::read(&p).unwrap_err();
    assert!(
        matches!(&e, IoError::MissingColumn { column, .. } if column == "run"),
        "{e:?}"
    );

    // A log is not an experience file.
    let p = dir.path("log.parquet");
    Table::new()
        .with_column("run", vec![1i64])
        .unwrap()
        .write_parquet(&p)
        .unwrap();
    let e = ExperienceFile::read(&p).unwrap_err();
    assert!(e.to_string().contains("not an experience file"), "{e}");

    // A column of the wrong type.
    let p = dir.path("type.parquet");
    Table::new()
        .with_column("kind", vec!["meta"])
        .unwrap()
        .with_column("format_version", vec![EXPERIENCE_FORMAT_VERSION])
        .unwrap()
        .with_column("store_version", vec!["three"])
        .unwrap()
        .write_parquet(&p)
        .unwrap();
    let e = ExperienceFile::read(&p).unwrap_err();
    assert!(
        matches!(&e, IoError::WrongType { column, .. } if column == "store_version"),
        "{e:?}"
    );
}
