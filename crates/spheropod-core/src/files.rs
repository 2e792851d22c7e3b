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

/// Why a file could not be read or written. Every message is one line and names the file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FileError {
    /// The path has no file name (`/`, `..`).
    #[error("{}: not a file name", .path.display())]
    NotAFileName {
        /// The path.
        path: PathBuf,
    },
    /// The file could not be written.
    #[error("{}: cannot write: {problem}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why not.
        problem: FileProblem,
    },
    /// The caller's writer failed (an encoder's or renderer's error); its message names the file.
    #[error("{message}")]
    Writer {
        /// The file.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
    /// The file could not be read.
    #[error("{}: cannot read {what}: {problem}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What it was to be ("the design file", "the configuration").
        what: String,
        /// Why not.
        problem: FileProblem,
    },
}

/// What went wrong with a file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FileProblem {
    /// The operating system's error.
    #[error("{0}")]
    Io(String),
    /// The path is a directory.
    #[error("it is a directory")]
    Directory,
    /// The path is a device, FIFO or socket.
    #[error("not a regular file (a device, FIFO or socket)")]
    NotRegular,
    /// The file is longer than the limit.
    #[error("it is {bytes} bytes, more than the limit of {limit}")]
    TooLarge {
        /// Its length.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// The file grew past the limit while it was read.
    #[error("it is more than the limit of {limit} bytes")]
    GrewPastLimit {
        /// The limit.
        limit: u64,
    },
    /// The text is not UTF-8.
    #[error("not UTF-8 text (byte {valid_up_to})")]
    NotUtf8 {
        /// The length of its valid prefix.
        valid_up_to: usize,
    },
}

impl FileError {
    /// A write error on `path` from an I/O error.
    pub fn write(path: &Path, e: impl std::fmt::Display) -> Self {
        FileError::Write { path: path.to_path_buf(), problem: FileProblem::Io(e.to_string()) }
    }
}

/// Write a file by calling `write` on a temporary path beside `path` (with the same
/// extension), then syncing it and renaming it over `path`. On any failure the temporary file
/// is removed; `write`'s own error (which should name `path`) is kept as
/// [`FileError::Writer`].
pub fn write_atomic_with<E: std::fmt::Display>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), FileError> {
    replace_with(path, |tmp| write(tmp).map_err(|e| FileError::Writer { path: path.to_path_buf(), message: e.to_string() }))
}

fn replace_with(path: &Path, write: impl FnOnce(&Path) -> Result<(), FileError>) -> Result<(), FileError> {
    if path.file_name().is_none() {
        return Err(FileError::NotAFileName { path: path.to_path_buf() });
    }
    if path.is_dir() {
        return Err(FileError::Write { path: path.to_path_buf(), problem: FileProblem::Directory });
    }
    let tmp = temp_sibling(path);
    let result = write(&tmp).and_then(|()| {
        let f = std::fs::File::open(&tmp).map_err(|e| FileError::write(path, e))?;
        f.sync_all().map_err(|e| FileError::write(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| FileError::write(path, e))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Write `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    replace_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| FileError::write(path, e))?;
        f.write_all(bytes).map_err(|e| FileError::write(path, e))
    })
}

/// Check that `path` can be written (before a long run), creating nothing that stays: a
/// temporary file beside it is made and removed.
pub fn check_writable(path: &Path) -> Result<(), FileError> {
    if path.is_dir() {
        return Err(FileError::Write { path: path.to_path_buf(), problem: FileProblem::Directory });
    }
    let tmp = temp_sibling(path);
    std::fs::File::create(&tmp).map_err(|e| FileError::write(path, e))?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// Read a text input (`what`: "design file", "configuration") of at most `limit` bytes.
/// Refuses devices, FIFOs, sockets and directories without blocking on them, a longer file
/// without reading past the limit, and text that is not UTF-8. Errors name the file.
pub fn read_text_limited(path: &Path, what: &str, limit: u64) -> Result<String, FileError> {
    use std::os::unix::fs::OpenOptionsExt;
    let fail = |problem: FileProblem| FileError::Read { path: path.to_path_buf(), what: what.to_string(), problem };
    let io = |e: std::io::Error| fail(FileProblem::Io(e.to_string()));
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(fail(FileProblem::Directory));
    }
    if !meta.is_file() {
        return Err(fail(FileProblem::NotRegular));
    }
    // O_NONBLOCK: should the path be swapped for a FIFO after the check, opening it does not
    // wait for a writer; the opened file is checked again below.
    let file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(fail(FileProblem::NotRegular));
    }
    if meta.len() > limit {
        return Err(fail(FileProblem::TooLarge { bytes: meta.len(), limit }));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(fail(FileProblem::GrewPastLimit { limit }));
    }
    String::from_utf8(bytes).map_err(|e| fail(FileProblem::NotUtf8 { valid_up_to: e.utf8_error().valid_up_to() }))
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
            Err("boom")
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "boom");
        assert_eq!(std::fs::read(&p).unwrap(), b"two", "a failed write leaves the old file");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["a.txt"], "no temporary file left");
        let e = write_atomic(&dir.path().join("missing").join("b.txt"), b"x").unwrap_err().to_string();
        assert!(e.contains("missing/b.txt: cannot write"), "{e}");
    }

    #[test]
    fn limited_reads_refuse_devices_fifos_and_long_files() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_text_limited(Path::new("/dev/zero"), "design file", 100).unwrap_err().to_string();
        assert!(e.contains("/dev/zero: cannot read design file: not a regular file"), "{e}");
        let p = dir.path().join("big.json");
        std::fs::write(&p, vec![b' '; 101]).unwrap();
        let e = read_text_limited(&p, "design file", 100).unwrap_err().to_string();
        assert!(e.contains("big.json") && e.contains("101 bytes, more than the limit of 100"), "{e}");
        std::fs::write(&p, "ok").unwrap();
        assert_eq!(read_text_limited(&p, "design file", 100).unwrap(), "ok");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_text_limited(&p, "design file", 100).unwrap_err().to_string().contains("not UTF-8"));
        assert!(read_text_limited(dir.path(), "design file", 100).unwrap_err().to_string().contains("it is a directory"));
    }
}
