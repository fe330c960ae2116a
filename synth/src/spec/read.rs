//! Reading a user's file with its size limit applied while reading, not after.
//!
//! `std::fs::read` on `/dev/zero` or a FIFO never ends (or grows without bound); a size check on
//! the metadata alone says 0 bytes for both. Every file rotorgen reads from a user comes
//! through [`read_bounded`].

use std::io::Read as _;
use std::path::Path;

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The operating system refused (missing file, permissions, ...).
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The path names a directory, device, FIFO or socket.
    #[error("it is {0}, expected a regular file")]
    NotAFile(&'static str),
    /// More than the limit arrived.
    #[error("it is larger than {limit} bytes, expected at most {limit} ({what})")]
    TooLarge {
        /// The limit, bytes.
        limit: u64,
        /// What the limit is for, e.g. "1 MiB".
        what: &'static str,
    },
}

/// What kind of non-regular file `metadata` describes.
fn kind(metadata: &std::fs::Metadata) -> &'static str {
    let t = metadata.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Reads at most `limit` bytes of the regular file at `path`; refuses anything else, and stops
/// reading (with [`ReadError::TooLarge`]) as soon as byte `limit + 1` arrives.
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let metadata = std::fs::metadata(path)?;
    if !metadata.is_file() {
        return Err(ReadError::NotAFile(kind(&metadata)));
    }
    if metadata.len() > limit {
        return Err(ReadError::TooLarge { limit, what });
    }
    let file = std::fs::File::open(path)?;
    // The file may have changed between the two calls; re-check what was opened.
    let opened = file.metadata()?;
    if !opened.is_file() {
        return Err(ReadError::NotAFile(kind(&opened)));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(metadata.len()).unwrap_or(0));
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { limit, what });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        let zero = read_bounded(Path::new("/dev/zero"), 1024, "1 KiB");
        assert!(
            matches!(zero, Err(ReadError::NotAFile("a device"))),
            "{zero:?}"
        );
        let dir = read_bounded(Path::new("/"), 1024, "1 KiB");
        assert!(
            matches!(dir, Err(ReadError::NotAFile("a directory"))),
            "{dir:?}"
        );
    }

    #[test]
    fn the_limit_holds_and_files_within_it_are_read_whole() {
        let dir = std::env::temp_dir().join(format!("rotorgen-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("f.txt");
        std::fs::write(&path, vec![b'x'; 2048]).expect("write");
        assert!(matches!(
            read_bounded(&path, 2047, "test"),
            Err(ReadError::TooLarge { limit: 2047, .. })
        ));
        assert_eq!(read_bounded(&path, 2048, "test").expect("fits").len(), 2048);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
