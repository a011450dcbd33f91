//! One test per kind of bad log file, plus files that must load.

mod common;

use common::TempDir;
use fastslow_io::{IoError, Log, read_numeric_table, read_numeric_table_skip_missing};

const HEADER: &str = "run,t,v_cmd,omega_cmd,v,omega";

/// A good 10 Hz file with two runs of `n` samples each, with an optional edit of row `k`.
fn good_rows(n: usize) -> Vec<String> {
    let mut rows = Vec::new();
    for run in 0..2 {
        for i in 0..n {
            let t = i as f64 * 0.1;
            rows.push(format!(
                "{run},{t},1.0,0.5,{},{}",
                0.1 * i as f64,
                0.05 * i as f64
            ));
        }
    }
    rows
}

fn csv(header: &str, rows: &[String]) -> String {
    let mut s = String::from(header);
    s.push('\n');
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

fn err_of(path: &std::path::Path) -> (IoError, String) {
    let e = Log::read(path).expect_err("the file must be rejected");
    let msg = e.to_string();
    println!("{msg}");
    (e, msg)
}

#[test]
fn good_file_loads_with_blocks_and_period() {
    let dir = TempDir::new("good");
    let p = dir.write("good.csv", &csv(HEADER, &good_rows(5)));
    let log = Log::read(&p).unwrap();
    assert_eq!(log.len(), 10);
    assert!((log.sample_period - 0.1).abs() < 1e-12);
    let blocks: Vec<_> = log.blocks().collect();
    assert_eq!(blocks.len(), 2);
    assert_eq!(
        (blocks[1].run, blocks[1].segment, blocks[1].rows.clone()),
        (1, None, 5..10)
    );
    assert_eq!(log.runs(), vec![(0, 0..5), (1, 5..10)]);
    assert_eq!(blocks[1].slice(&log.run), &[1; 5]);
    assert_eq!(blocks[1].slice(&log.t)[4], 0.4);
    assert_eq!(log.run_rows(1), Some(5..10));
    assert_eq!(log.missing.total(), 0);
    assert_eq!(log.v[7], 0.1 * 2.0);
}

#[test]
fn missing_required_column() {
    let dir = TempDir::new("missing-col");
    let rows: Vec<String> = good_rows(3)
        .iter()
        .map(|r| r.rsplit_once(',').unwrap().0.to_owned())
        .collect();
    let p = dir.write("nomega.csv", &csv("run,t,v_cmd,omega_cmd,v", &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(e, IoError::MissingColumn { ref column, .. } if column == "omega"),
        "{e:?}"
    );
    assert!(
        msg.contains("nomega.csv") && msg.contains("`omega`"),
        "{msg}"
    );
}

#[test]
fn non_numeric_text_names_row_and_column() {
    let dir = TempDir::new("nan-text");
    let mut rows = good_rows(10);
    // Data row 17 (line 18): run 1, sample 6.
    rows[16] = "1,0.6,1.0,0.5,0.6,abc".into();
    let p = dir.write("bad.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    match e {
        IoError::NotANumber { at, text } => {
            assert_eq!(
                (at.row, at.column.as_str(), text.as_str()),
                (17, "omega", "abc")
            );
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(
        msg.contains("bad.csv: data row 17 (line 18), column `omega`: 'abc' is not a number"),
        "{msg}"
    );
}

#[test]
fn non_integer_run() {
    let dir = TempDir::new("run-float");
    let mut rows = good_rows(4);
    rows[2] = "0.5,0.2,1.0,0.5,0.2,0.1".into();
    let p = dir.write("run.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(&e, IoError::NotAnInteger { at, text } if at.row == 3 && at.column == "run" && text == "0.5"),
        "{e:?}"
    );
    assert!(msg.contains("'0.5' is not an integer"), "{msg}");
    // A textual run id is also not an integer; an integral float such as 1.0 is accepted.
    let mut rows = good_rows(4);
    rows[1] = "zero,0.1,1.0,0.5,0.1,0.05".into();
    let p = dir.write("run2.csv", &csv(HEADER, &rows));
    assert!(matches!(err_of(&p).0, IoError::NotAnInteger { at, .. } if at.row == 2));
    let rows: Vec<String> = good_rows(4)
        .iter()
        .map(|r| match r.strip_prefix("1,") {
            Some(rest) => format!("1.0,{rest}"),
            None => r.clone(),
        })
        .collect();
    let p = dir.write("run3.csv", &csv(HEADER, &rows));
    assert_eq!(Log::read(&p).unwrap().run[7], 1);
}

#[test]
fn non_uniform_period_says_run_row_and_dt() {
    let dir = TempDir::new("period");
    let mut rows = good_rows(10);
    // Run 1, sample 6 (data row 17) is 0.3 s after the previous one instead of 0.1 s; keep
    // the rest shifted so only one step is wrong.
    for (k, r) in rows.iter_mut().enumerate().skip(16).take(4) {
        let i = k - 10;
        *r = format!("1,{},1.0,0.5,0.1,0.1", i as f64 * 0.1 + 0.2);
    }
    let p = dir.write("jump.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    match e {
        IoError::NonUniformPeriod {
            run,
            segment,
            row,
            observed,
            expected,
            ..
        } => {
            assert_eq!((run, segment, row), (1, None, 17));
            assert!(
                (observed - 0.3).abs() < 1e-9 && (expected - 0.1).abs() < 1e-9,
                "{observed} {expected}"
            );
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(
        msg.contains("run 1")
            && msg.contains("data row 17")
            && msg.contains("0.3 s")
            && msg.contains("0.1 s"),
        "{msg}"
    );

    // Time going backwards within a run is reported as such.
    let mut rows = good_rows(5);
    rows[3] = "0,0.1,1.0,0.5,0.1,0.1".into();
    let p = dir.write("back.csv", &csv(HEADER, &rows));
    let (e, _) = err_of(&p);
    assert!(
        matches!(e, IoError::TimeNotIncreasing { run: 0, row: 4, .. }),
        "{e:?}"
    );
}

#[test]
fn jitter_within_tolerance_and_gaps_between_segments_pass() {
    let dir = TempDir::new("segments");
    let mut text = String::from("run,segment,t,v_cmd,omega_cmd,v,omega,terrain\n");
    // Three segments of 5 samples; segment 1 overlaps segment 0 by one sample and segment 2
    // skips two samples (like the DRIVE windows files); steps jitter by ±10 %.
    for (seg, start) in [(0, 0.0), (1, 0.4), (2, 1.1)] {
        for i in 0..5 {
            let jitter = if i % 2 == 0 { 0.01 } else { -0.01 };
            let t = start + 0.1 * i as f64 + jitter;
            text.push_str(&format!("7,{seg},{t},1,0,,0.2,sand\n"));
        }
    }
    let p = dir.write("seg.csv", &text);
    let log = Log::read(&p).unwrap();
    assert!((log.sample_period - 0.1).abs() < 0.021);
    let blocks: Vec<_> = log.blocks().collect();
    assert_eq!(blocks.len(), 3);
    assert_eq!(
        (blocks[2].run, blocks[2].segment, blocks[2].len()),
        (7, Some(2), 5)
    );
    assert_eq!(log.missing.get("v"), 15);
    assert_eq!(log.labels["terrain"][0], "sand");
}

#[test]
fn nan_and_inf_text_are_errors() {
    let dir = TempDir::new("nan");
    for (k, bad) in ["NaN", "nan", "inf", "-Infinity"].iter().enumerate() {
        let mut rows = good_rows(4);
        rows[5] = format!("1,0.1,1.0,{bad},0.1,0.05");
        let p = dir.write(&format!("nan{k}.csv"), &csv(HEADER, &rows));
        let (e, msg) = err_of(&p);
        assert!(
            matches!(&e, IoError::NotFinite { at, text } if at.row == 6 && at.column == "omega_cmd" && text == bad),
            "{e:?}"
        );
        assert!(msg.contains("leave the cell empty"), "{msg}");
    }
}

#[test]
fn empty_cells_load_as_missing_and_are_counted() {
    let dir = TempDir::new("empty");
    let mut rows = good_rows(5);
    rows[0] = "0,0,1.0,0.5,,0".into();
    rows[1] = "0,0.1,1.0,0.5,,".into();
    rows[6] = "1,0.1,,0.5,0.1,0.05".into();
    let p = dir.write("empty.csv", &csv(HEADER, &rows));
    let log = Log::read(&p).unwrap();
    assert_eq!(log.len(), 10);
    assert_eq!(
        (
            log.missing.get("v"),
            log.missing.get("omega"),
            log.missing.get("v_cmd")
        ),
        (2, 1, 1)
    );
    assert_eq!(log.missing.total(), 4);
    assert_eq!(log.missing.to_string(), "omega: 1, v: 2, v_cmd: 1");
    assert!(log.v[0].is_nan() && log.v[1].is_nan() && !log.v[2].is_nan());
    let mask = log.present_mask(&["v", "omega"]).unwrap();
    assert_eq!(mask.iter().filter(|m| !**m).count(), 2);
    assert!(log.present_mask(&["nope"]).is_err());
}

#[test]
fn empty_required_time_or_run_is_an_error() {
    let dir = TempDir::new("empty-t");
    let mut rows = good_rows(4);
    rows[2] = "0,,1.0,0.5,0.1,0.05".into();
    let p = dir.write("t.csv", &csv(HEADER, &rows));
    assert!(matches!(err_of(&p).0, IoError::EmptyCell { at } if at.row == 3 && at.column == "t"));
    let mut rows = good_rows(4);
    rows[2] = ",0.2,1.0,0.5,0.1,0.05".into();
    let p = dir.write("run.csv", &csv(HEADER, &rows));
    assert!(matches!(err_of(&p).0, IoError::EmptyCell { at } if at.row == 3 && at.column == "run"));
}

#[test]
fn non_contiguous_run_is_an_error() {
    let dir = TempDir::new("contig");
    let mut rows = good_rows(3);
    rows.push("0,0.3,1.0,0.5,0.1,0.05".into());
    let p = dir.write("again.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(e, IoError::NotContiguous { run: 0, row: 7, .. }),
        "{e:?}"
    );
    assert!(msg.contains("must be contiguous"), "{msg}");
}

#[test]
fn header_only_file_and_bad_extension() {
    let dir = TempDir::new("empty-file");
    let p = dir.write("hdr.csv", &format!("{HEADER}\n"));
    let e = Log::read(&p).unwrap_err();
    println!("{e}");
    assert!(
        matches!(e, IoError::NoRows { .. } | IoError::Format { .. }),
        "{e:?}"
    );
    let p = dir.write("log.txt", "x");
    assert!(matches!(
        Log::read(&p).unwrap_err(),
        IoError::UnsupportedExtension { .. }
    ));
    let e = Log::read(dir.path("absent.csv")).unwrap_err();
    assert!(e.to_string().contains("absent.csv"), "{e}");
}

#[test]
fn extra_columns_become_extras_or_labels() {
    let dir = TempDir::new("extras");
    let rows: Vec<String> = good_rows(3)
        .iter()
        .enumerate()
        .map(|(i, r)| format!("{r},{i},warthog,,x{i}"))
        .collect();
    let p = dir.write(
        "ex.csv",
        &csv(&format!("{HEADER},calib_step,robot,blank,mixed"), &rows),
    );
    let log = Log::read(&p).unwrap();
    assert_eq!(log.extras["calib_step"][4], 4.0);
    assert_eq!(log.labels["robot"][0], "warthog");
    assert_eq!(log.labels["mixed"][2], "x2");
    // An all-empty column has no number in it: it is kept as a label of empty strings.
    assert_eq!(log.labels["blank"][0], "");
}

#[test]
fn numeric_table_reads_columns_and_reports_empty_cells() {
    let dir = TempDir::new("numeric");
    let mut rows = good_rows(3);
    let p = dir.write("ok.csv", &csv(HEADER, &rows));
    let cols = read_numeric_table(&p, &["omega", "t"]).unwrap();
    assert_eq!(cols.len(), 2);
    assert_eq!(cols[1], vec![0.0, 0.1, 0.2, 0.0, 0.1, 0.2]);
    rows[4] = "1,0.1,1.0,0.5,,0.05".into();
    let p = dir.write("empty.csv", &csv(HEADER, &rows));
    let e = read_numeric_table(&p, &["t", "v"]).unwrap_err();
    assert!(
        matches!(&e, IoError::EmptyCell { at } if at.row == 5 && at.column == "v"),
        "{e:?}"
    );
    let (cols, dropped) = read_numeric_table_skip_missing(&p, &["t", "v"]).unwrap();
    assert_eq!((cols[0].len(), cols[1].len(), dropped), (5, 5, 1));
    let e = read_numeric_table(&p, &["weight"]).unwrap_err();
    assert!(
        e.to_string().contains("missing required column `weight`"),
        "{e}"
    );
    rows[2] = "0,0.2,1.0,0.5,zz,0.05".into();
    let p = dir.write("bad.csv", &csv(HEADER, &rows));
    assert!(
        matches!(read_numeric_table(&p, &["v"]).unwrap_err(), IoError::NotANumber { at, .. } if at.row == 3)
    );
}

#[test]
fn parquet_files_are_validated_the_same_way() {
    use fastslow_io::Table;
    let dir = TempDir::new("parquet");
    let base = || {
        Table::new()
            .with_column("run", vec![0i64, 0, 0, 1])
            .unwrap()
            .with_column("t", vec![0.0, 0.1, 0.2, 0.0])
            .unwrap()
            .with_column("v_cmd", vec![1.0; 4])
            .unwrap()
            .with_column("omega_cmd", vec![0.0; 4])
            .unwrap()
            .with_column("v", vec![0.5, 0.6, 0.7, 0.1])
            .unwrap()
    };
    // A NaN stored in Parquet is bad input, not a missing value.
    let p = dir.path("nan.parquet");
    base()
        .with_column("omega", vec![0.0, f64::NAN, 0.0, 0.0])
        .unwrap()
        .write(&p)
        .unwrap();
    let (e, msg) = err_of(&p);
    assert!(
        matches!(&e, IoError::NotFinite { at, .. } if at.row == 2 && at.column == "omega" && at.line.is_none()),
        "{e:?}"
    );
    assert!(
        msg.contains("nan.parquet: data row 2, column `omega`"),
        "{msg}"
    );
    // A float run id that is not integral.
    let p = dir.path("run.parquet");
    let mut cols = Table::new()
        .with_column("run", vec![0.0, 0.0, 0.5, 1.0])
        .unwrap();
    let good = base();
    for name in ["t", "v_cmd", "omega_cmd", "v"] {
        cols.push_column(name, good.f64(name).unwrap().to_vec())
            .unwrap();
    }
    cols.push_column("omega", vec![0.0; 4]).unwrap();
    cols.write(&p).unwrap();
    assert!(
        matches!(err_of(&p).0, IoError::NotAnInteger { at, .. } if at.row == 3 && at.column == "run")
    );
    // A string column where a number is needed.
    let p = dir.path("text.parquet");
    base()
        .with_column("omega", vec!["0", "0.1", "fast", "0"])
        .unwrap()
        .write(&p)
        .unwrap();
    assert!(
        matches!(err_of(&p).0, IoError::NotANumber { at, text } if at.row == 3 && text == "fast")
    );
    // A good file with an integer-typed command column loads.
    let p = dir.path("ok.parquet");
    base()
        .with_column("omega", vec![1i64, 2, 3, 4])
        .unwrap()
        .write(&p)
        .unwrap();
    let log = Log::read(&p).unwrap();
    assert_eq!(log.omega, vec![1.0, 2.0, 3.0, 4.0]);
    assert!((log.sample_period - 0.1).abs() < 1e-12);
}

#[test]
fn ragged_records_are_errors_with_line_numbers() {
    let dir = TempDir::new("ragged");
    let mut rows = good_rows(3);
    rows[3] = "1,0,1.0,0.5,0.1".into();
    let p = dir.write("short.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(
            e,
            IoError::RaggedLine {
                row: 4,
                line: 5,
                found: 5,
                expected: 6,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        msg.contains("short.csv: data row 4 (line 5): 5 fields, but the header has 6 columns"),
        "{msg}"
    );
    let mut rows = good_rows(3);
    rows[1] = "0,0.1,1.0,0.5,0.1,0.05,9".into();
    let p = dir.write("long.csv", &csv(HEADER, &rows));
    assert!(matches!(
        err_of(&p).0,
        IoError::RaggedLine {
            row: 2,
            found: 7,
            ..
        }
    ));
}

#[test]
fn line_numbers_follow_blank_lines_quotes_crlf_and_bom() {
    let dir = TempDir::new("lines");
    // BOM, CRLF endings, a blank line, and a quoted label spanning two lines.
    let text = "\u{feff}run,t,v_cmd,omega_cmd,v,omega,note\r\n\
                0,0,1,0,0,0,plain\r\n\
                \r\n\
                0,0.1,1,0,0,0,\"two\r\nlines, with comma\"\r\n\
                0,0.2,1,0,oops,0,x\r\n";
    let p = dir.write("odd.csv", text);
    let (e, msg) = err_of(&p);
    match e {
        IoError::NotANumber { at, text } => {
            assert_eq!((at.row, at.line, text.as_str()), (3, Some(6), "oops"));
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(msg.contains("data row 3 (line 6), column `v`"), "{msg}");
    let p = dir.write("odd_ok.csv", &text.replace("oops", "0.5"));
    let log = Log::read(&p).unwrap();
    assert_eq!(log.len(), 3);
    assert_eq!(log.v[2], 0.5);
    assert_eq!(log.labels["note"][1], "two\r\nlines, with comma");
    // Trailing blank lines are not data rows.
    let p = dir.write(
        "trailing.csv",
        &format!("{}\n\n\n", csv(HEADER, &good_rows(2))),
    );
    assert_eq!(Log::read(&p).unwrap().len(), 4);
}

#[test]
fn duplicate_csv_header_is_an_error_naming_column_and_file() {
    let dir = TempDir::new("dup");
    let rows: Vec<String> = good_rows(3).iter().map(|r| format!("{r},7")).collect();
    let p = dir.write("dup.csv", &csv(&format!("{HEADER},v"), &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(&e, IoError::DuplicateColumn { column, .. } if column == "v"),
        "{e:?}"
    );
    assert!(msg.contains("dup.csv") && msg.contains("`v`"), "{msg}");
    // Also for a column nobody asked for, and for the numeric table reader.
    let p = dir.write("dup2.csv", "a,b,a\n1,2,3\n");
    let e = read_numeric_table(&p, &["b"]).unwrap_err();
    assert!(
        matches!(&e, IoError::DuplicateColumn { column, .. } if column == "a"),
        "{e:?}"
    );
    // polars' renamed twin is no column of the file.
    let p = dir.write("dup3.csv", "a,b,a\n1,2,3\n");
    assert!(read_numeric_table(&p, &["a_duplicated_0"]).is_err());
}

#[test]
fn out_of_range_integers_are_called_out_of_range() {
    let dir = TempDir::new("range");
    let mut rows = good_rows(3);
    rows[2] = "99999999999999999999,0.2,1.0,0.5,0.2,0.1".into();
    let p = dir.write("big.csv", &csv(HEADER, &rows));
    let (e, msg) = err_of(&p);
    assert!(
        matches!(&e, IoError::IntegerOutOfRange { at, .. } if at.row == 3 && at.column == "run"),
        "{e:?}"
    );
    assert!(
        msg.contains("out of range") && !msg.contains("negative"),
        "{msg}"
    );
}

#[test]
fn implausible_sample_periods_name_the_likely_unit() {
    let dir = TempDir::new("period");
    let log_with = |name: &str, dt: f64| {
        let rows: Vec<String> = (0..6)
            .map(|i| format!("0,{},1.0,0.5,0.1,0.05", i as f64 * dt))
            .collect();
        dir.write(name, &csv(HEADER, &rows))
    };
    // A 10 Hz log with `t` in milliseconds.
    let (e, msg) = err_of(&log_with("ms.csv", 100.0));
    assert!(matches!(e, IoError::ImplausiblePeriod { .. }), "{e:?}");
    assert!(
        msg.contains("milliseconds") && msg.contains("ms.csv"),
        "{msg}"
    );
    let (_, msg) = err_of(&log_with("ns.csv", 1e8));
    assert!(msg.contains("nanoseconds"), "{msg}");
    let (_, msg) = err_of(&log_with("slow.csv", 15.0));
    assert!(msg.contains("implausible sample period 15 s"), "{msg}");
    let (_, msg) = err_of(&log_with("hours.csv", 0.05 / 3600.0));
    assert!(msg.contains("hours"), "{msg}");
    // The limits themselves are fine.
    assert!(Log::read(log_with("ok_slow.csv", 10.0)).is_ok());
    assert!(Log::read(log_with("ok_fast.csv", 0.001)).is_ok());
}

#[test]
fn a_missing_file_states_the_os_error_once() {
    let dir = TempDir::new("absent");
    for name in ["nope.csv", "nope.parquet"] {
        let e = Log::read(dir.path(name)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(name), "{msg}");
        assert_eq!(msg.matches("os error").count(), 1, "{msg}");
        // Not repeated as a source: a chain printer shows it once too.
        assert!(std::error::Error::source(&e).is_none(), "{e:?}");
    }
}

#[test]
fn skipped_columns_are_not_read_or_checked() {
    let dir = TempDir::new("skip");
    let rows: Vec<String> = good_rows(3)
        .iter()
        .map(|r| format!("{r},oops,long text"))
        .collect();
    let p = dir.write("skip.csv", &csv(&format!("{HEADER},x,source_file"), &rows));
    // `x` must be a number when read ...
    let (e, _) = err_of(&p);
    assert!(
        matches!(&e, IoError::NotANumber { at, .. } if at.column == "x"),
        "{e:?}"
    );
    // ... and is not looked at when skipped.
    let options = fastslow_io::ReadOptions {
        skip: vec!["x".into(), "source_file".into(), "run".into()],
    };
    let log = Log::read_with(&p, &options).unwrap();
    assert!(log.x.is_none() && log.labels.is_empty());
    assert_eq!(
        log.runs().len(),
        2,
        "required columns are read even if skipped"
    );
}
