//! Output destinations checked before any work: a verb that will write a directory (`report`,
//! `generate`) or a file (`simulate --csv` and `--plot`, `import px4 --out`) refuses a path it
//! cannot write before the acceptance search and the flights, naming the path as the user
//! wrote it. The writing itself is elsewhere (`generate::fsio`, atomic).

use std::path::Path;

/// Refuses a destination that cannot become a directory (a report's, or `generate`'s crate),
/// before any work: an existing file on the way (`afile/sub`), or a parent where nothing can be
/// created.
pub fn directory(dir: &Path) -> Result<(), String> {
    for ancestor in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        if ancestor.exists() {
            if !ancestor.is_dir() {
                return Err(if ancestor == dir {
                    format!("{} is a file, expected a directory", dir.display())
                } else {
                    format!(
                        "{} is a file, so {} cannot be a directory; expected a directory path",
                        ancestor.display(),
                        dir.display()
                    )
                });
            }
            break;
        }
    }
    let parent = crate::generate::fsio::containing_dir(dir);
    // The nearest existing ancestor must take a new directory.
    let Some(existing) = parent
        .ancestors()
        .find(|a| a.as_os_str().is_empty() || a.exists())
    else {
        return Ok(());
    };
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    tempfile::Builder::new()
        .prefix(".rotorgen-probe-")
        .tempdir_in(existing)
        .map(drop)
        .map_err(|e| {
            format!(
                "cannot write {}: {}",
                dir.display(),
                crate::generate::fsio::io_message(&e)
            )
        })
}

/// Whether a file can be written at `file`: nothing but a regular file may be there
/// (`generate::fsio::replaceable`, what the atomic write itself refuses), and its directory must
/// exist and be one (the file itself is written later, atomically).
pub fn file(file: &Path) -> Result<(), String> {
    crate::generate::fsio::replaceable(file)
        .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
    let dir = crate::generate::fsio::containing_dir(file);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(format!(
            "cannot write {}: {} is not a directory; expected a file path in an existing directory",
            file.display(),
            dir.display()
        )),
        Err(e) => Err(format!(
            "cannot write {}: its directory {}: {e}; expected a file path in an existing directory",
            file.display(),
            dir.display()
        )),
    }
}
