//! Property tests that feed the readers mutated and arbitrary bytes: never a panic, only `Ok`
//! or an error whose message names the file. Cases are few and inputs small (CI time).

mod common;

use std::path::Path;

use common::TempDir;
use fastslow_io::{ExperienceFile, Log, PriorSpec, read_numeric_table};
use proptest::prelude::*;

const CSV: &str = "run,segment,t,v_cmd,omega_cmd,v,omega,vertex,terrain\n\
0,0,0,1,0.5,0.9,0.4,0,sand\n\
0,0,0.1,1,0.5,,0.45,1,sand\n\
0,0,0.2,1,0.5,0.95,0.5,1,\"gr,avel\"\n\
1,0,0,1,0.5,0.9,0.4,0,sand\n\
1,0,0.1,1,0.5,0.92,0.41,2,sand\n";

/// Byte edits: overwrite, insert, delete, truncate.
#[derive(Clone, Debug)]
enum Edit {
    Set(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
}

/// Interesting bytes for CSV (separators, quotes, line ends, signs, digits, letters, UTF-8).
fn byte() -> impl Strategy<Value = u8> {
    prop_oneof![
        prop::sample::select(b",\"\n\r-+.eE0123456789 nNaIif\xef\xbb\xbf\xff\x00".to_vec()),
        any::<u8>(),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), byte()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<usize>(), byte()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let n = bytes.len();
        match *e {
            Edit::Set(i, b) if n > 0 => bytes[i % n] = b,
            Edit::Insert(i, b) => bytes.insert(i % (n + 1), b),
            Edit::Delete(i) if n > 0 => {
                bytes.remove(i % n);
            }
            Edit::Truncate(i) => bytes.truncate(i % (n + 1)),
            _ => {}
        }
    }
    bytes
}

/// Reads `bytes` as `name` with every reader; an error must name the file.
fn read_all(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), TestCaseError> {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    for result in [
        Log::read(&p).map(|_| ()),
        read_numeric_table(&p, &["t", "omega"]).map(|_| ()),
        ExperienceFile::read(&p).map(|_| ()),
    ] {
        if let Err(e) = result {
            let msg = e.to_string();
            prop_assert!(msg.contains(name), "no file name in: {}", msg);
            prop_assert_eq!(msg.lines().count(), 1, "not one line: {}", msg);
        }
    }
    Ok(())
}

fn parquet_bytes() -> Vec<u8> {
    let dir = TempDir::new("fuzz-seed");
    let csv = dir.write("seed.csv", CSV);
    let log = Log::read(&csv).unwrap();
    let p = dir.path("seed.parquet");
    log.write(&p).unwrap();
    std::fs::read(&p).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mutated_csv_never_panics(edits in prop::collection::vec(edit(), 1..6)) {
        let dir = TempDir::new("fuzz-csv");
        let bytes = apply(CSV.as_bytes().to_vec(), &edits);
        read_all(&dir.0, "m.csv", &bytes)?;
    }

    #[test]
    fn arbitrary_csv_bytes_never_panic(bytes in prop::collection::vec(byte(), 0..200)) {
        let dir = TempDir::new("fuzz-csv-any");
        let mut text = b"run,t,v_cmd,omega_cmd,v,omega\n".to_vec();
        text.extend(bytes);
        read_all(&dir.0, "a.csv", &text)?;
    }
}

proptest! {
    // Parquet decoding is slower: fewer cases.
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn mutated_parquet_never_panics(edits in prop::collection::vec(edit(), 1..4)) {
        thread_local!(static SEED: Vec<u8> = parquet_bytes());
        let dir = TempDir::new("fuzz-pq");
        let bytes = apply(SEED.with(Clone::clone), &edits);
        read_all(&dir.0, "m.parquet", &bytes)?;
    }
}

/// JSON-ish text: brackets, numbers, the prior's keys, and noise.
fn json_token() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "{",
            "}",
            "[",
            "]",
            ",",
            ":",
            "\"w0\"",
            "\"v0\"",
            "\"a0\"",
            "\"b0\"",
            "\"x\"",
            "1",
            "-0.5",
            "1e400",
            "1e-400",
            "0",
            "null",
            "true",
            "\"",
            " ",
            "[[1,0],[0,1]]",
            "[1,2]",
            "NaN",
            "\\u0000",
        ])
        .prop_map(str::to_owned),
        "[ -~]{0,4}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn prior_reader_never_panics(tokens in prop::collection::vec(json_token(), 0..24), dim in 0usize..5) {
        let text: String = tokens.concat();
        match PriorSpec::parse(&text, Path::new("p.json"), dim) {
            Ok(p) => {
                prop_assert_eq!(p.w0.len(), dim);
                prop_assert!(p.v0.iter().all(|r| r.len() == dim) && p.v0.len() == dim);
                prop_assert!(p.a0.is_finite() && p.b0.is_finite());
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with("p.json: "), "{}", msg);
                prop_assert_eq!(msg.lines().count(), 1);
            }
        }
    }

    #[test]
    fn mutated_prior_never_panics(edits in prop::collection::vec(edit(), 1..5)) {
        let good = br#"{"w0": [1.0, -1.0], "v0": [[1.0, 0.0], [0.0, 1.0]], "a0": 5.0, "b0": 0.0125}"#;
        let bytes = apply(good.to_vec(), &edits);
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = PriorSpec::parse(&text, Path::new("p.json"), 2) {
            prop_assert!(e.to_string().starts_with("p.json: "));
        }
    }
}

#[test]
fn the_seed_files_are_valid() {
    // So that the mutations start from files that load (otherwise the fuzzing is shallow).
    let dir = TempDir::new("fuzz-valid");
    let p = dir.write("seed.csv", CSV);
    let log = Log::read(&p).unwrap();
    assert_eq!((log.len(), log.missing.get("v")), (5, 1));
    assert_eq!(log.labels["terrain"][2], "gr,avel");
    assert!(!parquet_bytes().is_empty());
    let prior = r#"{"w0": [1.0, -1.0], "v0": [[1.0, 0.0], [0.0, 1.0]], "a0": 5.0, "b0": 0.0125}"#;
    assert!(PriorSpec::parse(prior, Path::new("p.json"), 2).is_ok());
}

#[test]
fn a_corrupt_parquet_column_shorter_than_the_table_is_an_error() {
    // Found by `mutated_parquet_never_panics` in CI: one byte of the seed file set to `,` left
    // the `run` column empty while the table had rows; the log check then indexed past it.
    let dir = TempDir::new("fuzz-pq-short");
    let bytes = apply(parquet_bytes(), &[Edit::Set(9230149309061977609, 44)]);
    read_all(&dir.0, "m.parquet", &bytes).unwrap();
    let err = Log::read(dir.0.join("m.parquet")).unwrap_err().to_string();
    assert!(err.contains("corrupt"), "{err}");
}

#[test]
fn every_one_byte_edit_of_a_parquet_log_is_read_or_refused() {
    // Exhaustive where the property tests sample: each byte of the seed file set to a few
    // values, deleted, or preceded by a thrift field header. Before the page-header check, 18 of
    // these aborted the process (a negative value count in a data page header made polars
    // reserve 2^61 bytes), which no `catch_unwind` can stop. ~3,000 bytes x 6 edits.
    let seed = parquet_bytes();
    let dir = TempDir::new("fuzz-pq-sweep");
    for i in 0..seed.len() {
        let edits = [
            Edit::Set(i, 0x00),
            Edit::Set(i, 0x01),
            Edit::Set(i, 0x07),
            Edit::Set(i, 0xff),
            Edit::Delete(i),
            Edit::Insert(i, 0x15),
        ];
        for e in edits {
            let bytes = apply(seed.clone(), std::slice::from_ref(&e));
            if let Err(err) = read_all(&dir.0, "m.parquet", &bytes) {
                panic!("{e:?}: {err}");
            }
        }
    }
}
