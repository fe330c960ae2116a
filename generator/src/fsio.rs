//! The one place rotorgen writes files: staged in a temporary file (or directory) beside the
//! destination, given the usual permissions, then renamed into place, so an interrupted write
//! never leaves a partial file. The generator (`output`), the CLI's `--csv`, `--plot` and PX4
//! export, and the report all write through here.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Gives a staged file the usual `rw-r--r--` instead of the temporary file's private mode.
pub fn readable(file: &std::fs::File) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        file.set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    #[cfg(not(unix))]
    let _ = file;
    Ok(())
}

/// Gives a staged directory the usual `rwxr-xr-x` instead of the temporary directory's
/// private mode.
pub fn readable_dir(dir: &std::path::Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755))?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// An I/O error's message without the temporary path the `tempfile` crate appends (` at path
/// "/dir/.tmpXXXX"`): the user named the destination, and the message names that instead.
pub fn io_message(e: &std::io::Error) -> String {
    let text = e.to_string();
    match text.find(" at path \"") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}

/// Writes `text` to `path` through a temporary file in the same directory, so a failure leaves
/// no partial file behind; refuses to replace anything but a regular file.
pub fn write_atomically(path: &std::path::Path, text: &str) -> std::io::Result<()> {
    write_staged(path, text).map_err(|e| std::io::Error::new(e.kind(), io_message(&e)))
}

/// Refuses a `path` that exists and is not a regular file: the rename [`write_atomically`]
/// ends with would replace whatever is there, and a file must not take the place of a device,
/// FIFO or directory (as root, `--csv /dev/zero` would otherwise replace the device node).
pub fn replaceable(path: &std::path::Path) -> std::io::Result<()> {
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => Err(std::io::Error::other(
            "it exists and is not a regular file (a directory, device or FIFO); expected a file path",
        )),
        _ => Ok(()),
    }
}

/// The directory `path` is written in: its parent, or `.` for a bare file name (whose parent
/// is the empty path, which no file system call takes).
pub fn containing_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn write_staged(path: &std::path::Path, text: &str) -> std::io::Result<()> {
    replaceable(path)?;
    stage(containing_dir(path), text)?
        .persist(path)
        .map(|_| ())
        .map_err(|e| e.error)
}

/// `text` written to a new temporary file in `dir` (named `.rotorgen-*`), readable, flushed:
/// ready to be renamed over its destination in the same directory.
pub fn stage(dir: &std::path::Path, text: &str) -> std::io::Result<tempfile::NamedTempFile> {
    let mut tmp = tempfile::Builder::new()
        .prefix(".rotorgen-")
        .tempfile_in(dir)?;
    tmp.write_all(text.as_bytes())?;
    tmp.flush()?;
    readable(tmp.as_file())?;
    Ok(tmp)
}

/// An I/O failure and the path it is about, as the user knows it (the destination, never the
/// hidden staging directory beside it).
pub type PathError = (PathBuf, std::io::Error);

/// A new directory beside `dir` (in its parent, created if needed) holding `files` (relative
/// path -> content), readable: ready for [`replace_dir`].
pub fn stage_dir(
    dir: &Path,
    files: &BTreeMap<String, String>,
) -> Result<tempfile::TempDir, PathError> {
    let parent = containing_dir(dir);
    std::fs::create_dir_all(parent).map_err(|e| (parent.to_path_buf(), e))?;
    let staging = tempfile::Builder::new()
        .prefix(".rotorgen-")
        .tempdir_in(parent)
        .map_err(|e| (dir.to_path_buf(), e))?;
    for (rel, content) in files {
        let path = staging.path().join(rel);
        if let Some(p) = path.parent() {
            std::fs::create_dir_all(p).map_err(|e| (dir.join(rel), e))?;
        }
        std::fs::write(&path, content).map_err(|e| (dir.join(rel), e))?;
    }
    readable_dir(staging.path()).map_err(|e| (dir.to_path_buf(), e))?;
    Ok(staging)
}

/// Renames `staged` into `dir`'s place. An existing `dir` is moved aside first, put back if the
/// rename fails, and removed once it succeeded: `dir` is always either the old tree or the new.
pub fn replace_dir(staged: tempfile::TempDir, dir: &Path) -> Result<(), PathError> {
    let parent = staged
        .path()
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let old = if dir.exists() {
        let old = tempfile::Builder::new()
            .prefix(".rotorgen-old-")
            .tempdir_in(&parent)
            .map_err(|e| (dir.to_path_buf(), e))?
            .keep();
        std::fs::remove_dir(&old).map_err(|e| (dir.to_path_buf(), e))?;
        std::fs::rename(dir, &old).map_err(|e| (dir.to_path_buf(), e))?;
        Some(old)
    } else {
        None
    };
    let staged = staged.keep();
    if let Err(e) = std::fs::rename(&staged, dir) {
        if let Some(old) = &old {
            let _ = std::fs::rename(old, dir);
        }
        let _ = std::fs::remove_dir_all(&staged);
        return Err((dir.to_path_buf(), e));
    }
    if let Some(old) = old {
        let _ = std::fs::remove_dir_all(old);
    }
    Ok(())
}
