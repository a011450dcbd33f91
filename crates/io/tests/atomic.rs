//! Atomic writes under concurrency (threads and processes writing the same file) and the
//! output-folder check.

mod common;

use std::path::Path;
use std::process::Command;

use common::TempDir;
use fastslow_io::{IoError, ensure_writable_dir, write_atomic};

/// Content of write `k` of writer `w`: large enough that a torn or mixed write would show.
fn content(w: usize, k: usize) -> Vec<u8> {
    let mut v = format!("writer {w} write {k}\n").into_bytes();
    v.resize(64 * 1024, b'0' + (w % 10) as u8);
    v
}

/// Whether `bytes` is exactly one of the contents writers `0..n_writers` wrote.
fn is_one_of(bytes: &[u8], n_writers: usize, n_writes: usize) -> bool {
    (0..n_writers).any(|w| (0..n_writes).any(|k| bytes == content(w, k)))
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn threads_writing_the_same_file_never_fail_or_tear() {
    let dir = TempDir::new("atomic-threads");
    let target = dir.path("table.csv");
    let (writers, writes) = (8, 40);
    std::thread::scope(|s| {
        for w in 0..writers {
            let target = &target;
            s.spawn(move || {
                for k in 0..writes {
                    write_atomic(target, &content(w, k)).unwrap();
                    // Every read sees one complete write, never a torn one.
                    let now = std::fs::read(target).unwrap();
                    assert!(is_one_of(&now, writers, writes), "torn content");
                }
            });
        }
    });
    assert!(is_one_of(&std::fs::read(&target).unwrap(), writers, writes));
    assert_eq!(leftovers(&dir.0), Vec::<String>::new());
}

/// The child side of [`processes_writing_the_same_file_never_fail`]: does nothing unless the
/// parent set `FASTSLOW_IO_ATOMIC_CHILD`.
#[test]
fn atomic_child_writer() {
    let (Some(path), Some(w)) = (
        std::env::var_os("FASTSLOW_IO_ATOMIC_CHILD"),
        std::env::var("FASTSLOW_IO_ATOMIC_WRITER").ok(),
    ) else {
        return;
    };
    let w: usize = w.parse().unwrap();
    for k in 0..30 {
        write_atomic(Path::new(&path), &content(w, k)).unwrap();
    }
}

#[test]
fn processes_writing_the_same_file_never_fail() {
    let dir = TempDir::new("atomic-procs");
    let target = dir.path("manifest.json");
    let exe = std::env::current_exe().unwrap();
    let writers = 4;
    let children: Vec<_> = (0..writers)
        .map(|w| {
            Command::new(&exe)
                .args(["--exact", "atomic_child_writer", "--test-threads", "1"])
                .env("FASTSLOW_IO_ATOMIC_CHILD", &target)
                .env("FASTSLOW_IO_ATOMIC_WRITER", w.to_string())
                .output_spawn()
        })
        .collect();
    for c in children {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "a writer process failed: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    assert!(is_one_of(&std::fs::read(&target).unwrap(), writers, 30));
    assert_eq!(leftovers(&dir.0), Vec::<String>::new());
}

/// `Command::spawn` with piped output.
trait SpawnPiped {
    fn output_spawn(&mut self) -> std::process::Child;
}

impl SpawnPiped for Command {
    fn output_spawn(&mut self) -> std::process::Child {
        self.stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    }
}

#[test]
fn a_failed_write_leaves_no_temporary_file_and_the_old_content() {
    let dir = TempDir::new("atomic-fail");
    // The target is a non-empty directory: the rename must fail.
    let target = dir.path("blocked.csv");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("inside"), b"x").unwrap();
    let e = write_atomic(&target, b"new").unwrap_err();
    assert!(
        matches!(&e, IoError::Io { action, .. } if action.contains("renaming")),
        "{e:?}"
    );
    assert!(e.to_string().contains("blocked.csv"), "{e}");
    assert_eq!(leftovers(&dir.0), Vec::<String>::new());
    assert_eq!(std::fs::read(target.join("inside")).unwrap(), b"x");
}

#[test]
fn ensure_writable_dir_creates_and_checks_the_folder() {
    let dir = TempDir::new("writable");
    let out = dir.path("a/b/results");
    ensure_writable_dir(&out).unwrap();
    assert!(out.is_dir());
    // The probe file is gone: the folder is as empty as before.
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
    // Twice is fine.
    ensure_writable_dir(&out).unwrap();

    let file = dir.write("plain.txt", "x");
    let e = ensure_writable_dir(&file).unwrap_err();
    assert!(matches!(e, IoError::NotADirectory { .. }), "{e:?}");
    assert!(e.to_string().contains("plain.txt"), "{e}");
    let e = ensure_writable_dir(file.join("sub")).unwrap_err();
    assert!(
        matches!(&e, IoError::Io { action, .. } if action.contains("creating")),
        "{e:?}"
    );
}

#[cfg(unix)]
#[test]
fn ensure_writable_dir_rejects_a_read_only_folder() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new("readonly");
    let out = dir.path("ro");
    std::fs::create_dir(&out).unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o555)).unwrap();
    // Root ignores permissions: then there is nothing to test here.
    let root_like = std::fs::write(out.join("probe"), b"x").is_ok();
    let result = ensure_writable_dir(&out);
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o755)).unwrap();
    if root_like {
        eprintln!("skipped: this user can write into read-only folders");
        return;
    }
    let e = result.unwrap_err();
    assert!(
        matches!(&e, IoError::Io { action, .. } if action.contains("test-writing")),
        "{e:?}"
    );
}
