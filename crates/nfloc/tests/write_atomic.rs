//! `nfloc::design::write_atomic`: what an output path may be, and what is left behind.

use std::path::{Path, PathBuf};

use nfloc::design::write_atomic;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-write-atomic-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A new file has the content and the mode `std::fs::write` gives (0666 less the umask); an
/// existing one is replaced whole; no temporary file stays.
#[test]
fn writes_and_replaces_regular_files() {
    let d = scratch("regular");
    let p = d.join("out.json");
    write_atomic(&p, "first\n").unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "first\n");
    write_atomic(&p, "second\n").unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "second\n");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::write(d.join("plain"), "x").unwrap();
        let mode = |q: &Path| std::fs::metadata(q).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&p), mode(&d.join("plain")));
    }
    assert_eq!(names(&d), ["out.json", "plain"]);
}

/// A symbolic link is followed: the target gets the text and the link stays a link.
#[cfg(unix)]
#[test]
fn a_symbolic_link_is_followed_and_kept() {
    let d = scratch("link");
    std::fs::write(d.join("target.json"), "old\n").unwrap();
    std::os::unix::fs::symlink("target.json", d.join("link.json")).unwrap();
    write_atomic(&d.join("link.json"), "new\n").unwrap();
    assert!(std::fs::symlink_metadata(d.join("link.json")).unwrap().file_type().is_symlink());
    assert_eq!(std::fs::read_to_string(d.join("target.json")).unwrap(), "new\n");
    // A dangling link: its target is created.
    std::os::unix::fs::symlink("made.json", d.join("dangling.json")).unwrap();
    write_atomic(&d.join("dangling.json"), "made\n").unwrap();
    assert_eq!(std::fs::read_to_string(d.join("made.json")).unwrap(), "made\n");
    assert_eq!(names(&d), ["dangling.json", "link.json", "made.json", "target.json"]);
}

/// A FIFO or a directory at the path is refused with the reason and left as it was (a rename
/// would have replaced it by a regular file); no temporary file stays.
#[cfg(unix)]
#[test]
fn a_fifo_or_a_directory_is_refused_and_left_alone() {
    use std::os::unix::fs::FileTypeExt;
    let d = scratch("special");
    let fifo = d.join("fifo");
    let ok = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(ok.success());
    let e = write_atomic(&fifo, "x").unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    std::fs::create_dir(d.join("sub")).unwrap();
    let e = write_atomic(&d.join("sub"), "x").unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    assert!(d.join("sub").is_dir());
    // A missing folder: an error naming the path, nothing created.
    let e = write_atomic(&d.join("missing/out.json"), "x").unwrap_err();
    assert!(e.to_string().contains("missing/out.json"), "{e}");
    assert_eq!(names(&d), ["fifo", "sub"]);
}
