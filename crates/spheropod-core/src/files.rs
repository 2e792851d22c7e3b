//! Reading inputs with a size limit and writing outputs atomically.
//!
//! Every file spheropod writes (figures, pages, tables, GIFs, `--out` and `--trajectory` files)
//! goes through [`write_atomic`] or [`write_atomic_with`]: the content goes to a temporary file
//! beside the target, which is synced and then renamed over it, so a reader or a crash sees the
//! old file or the whole new one, never a partial file that looks whole. Every error names the
//! file it failed on.
//!
//! Every file spheropod reads as text (design files, study configurations) goes through
//! [`read_text_limited`]: a device, FIFO or directory is refused without being opened for
//! reading, and a file longer than the limit is refused without reading it all.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The largest design file or study configuration read: 16 MiB (a design file of 100 000
/// designs is about 30 MB of JSON at most as written by tools, but the CLI's are tiny).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// A temporary name beside `path`, hidden and unique to this process and call, keeping the
/// extension (plotters picks the image format from it).
fn temp_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    // Keep the temporary name within the 255-byte limit whatever the target's length.
    let short: String = name.chars().take(64).collect();
    let mut tmp = format!(".{short}.tmp-{}-{n}", std::process::id());
    if let Some(ext) = path.extension().and_then(|e| e.to_str()) {
        tmp.push('.');
        tmp.push_str(ext);
    }
    path.with_file_name(tmp)
}

/// Write a file by calling `write` on a temporary path beside `path` (with the same
/// extension), then syncing it and renaming it over `path`. On any failure the temporary file
/// is removed and the error names `path`.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), String> {
    if path.file_name().is_none() {
        return Err(format!("{}: not a file name", path.display()));
    }
    if path.is_dir() {
        return Err(format!("{}: cannot write: it is a directory", path.display()));
    }
    let tmp = temp_sibling(path);
    let result = write(&tmp).and_then(|()| {
        let f = std::fs::File::open(&tmp).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        f.sync_all().map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Write `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_atomic_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        f.write_all(bytes).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    })
}

/// Check that `path` can be written (before a long run), creating nothing that stays: a
/// temporary file beside it is made and removed.
pub fn check_writable(path: &Path) -> Result<(), String> {
    if path.is_dir() {
        return Err(format!("{}: cannot write: it is a directory", path.display()));
    }
    let tmp = temp_sibling(path);
    std::fs::File::create(&tmp).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// Read a text input (`what`: "design file", "configuration") of at most `limit` bytes.
/// Refuses devices, FIFOs, sockets and directories without blocking on them, a longer file
/// without reading past the limit, and text that is not UTF-8. Errors name the file.
pub fn read_text_limited(path: &Path, what: &str, limit: u64) -> Result<String, String> {
    use std::os::unix::fs::OpenOptionsExt;
    let fail = |detail: String| format!("{}: cannot read {what}: {detail}", path.display());
    let meta = std::fs::metadata(path).map_err(|e| fail(e.to_string()))?;
    if meta.is_dir() {
        return Err(fail("it is a directory".into()));
    }
    if !meta.is_file() {
        return Err(fail("not a regular file (a device, FIFO or socket)".into()));
    }
    // O_NONBLOCK: should the path be swapped for a FIFO after the check, opening it does not
    // wait for a writer; the opened file is checked again below.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| fail(e.to_string()))?;
    let meta = file.metadata().map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("not a regular file (a device, FIFO or socket)".into()));
    }
    if meta.len() > limit {
        return Err(fail(format!("it is {} bytes, more than the limit of {limit}", meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > limit {
        return Err(fail(format!("it is more than the limit of {limit} bytes")));
    }
    String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_whole_and_leave_nothing_on_failure() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let e = write_atomic_with(&p, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err("boom".into())
        })
        .unwrap_err();
        assert_eq!(e, "boom");
        assert_eq!(std::fs::read(&p).unwrap(), b"two", "a failed write leaves the old file");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["a.txt"], "no temporary file left");
        let e = write_atomic(&dir.path().join("missing").join("b.txt"), b"x").unwrap_err();
        assert!(e.contains("missing/b.txt: cannot write"), "{e}");
    }

    #[test]
    fn limited_reads_refuse_devices_fifos_and_long_files() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_text_limited(Path::new("/dev/zero"), "design file", 100).unwrap_err();
        assert!(e.contains("/dev/zero: cannot read design file: not a regular file"), "{e}");
        let p = dir.path().join("big.json");
        std::fs::write(&p, vec![b' '; 101]).unwrap();
        let e = read_text_limited(&p, "design file", 100).unwrap_err();
        assert!(e.contains("big.json") && e.contains("101 bytes, more than the limit of 100"), "{e}");
        std::fs::write(&p, "ok").unwrap();
        assert_eq!(read_text_limited(&p, "design file", 100).unwrap(), "ok");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_text_limited(&p, "design file", 100).unwrap_err().contains("not UTF-8"));
        assert!(read_text_limited(dir.path(), "design file", 100).unwrap_err().contains("it is a directory"));
    }
}
