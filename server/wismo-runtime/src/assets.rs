//! The workbench's read-only files, embedded in the binary: `web/`, `worlds/` (the shipped
//! worlds and the robots they use) and `rules/` (the hand-written rules), as they were in the
//! checkout the binary was built from (`build.rs` lists them; OCMEM caches and learned rules
//! are not among them).
//!
//! The loaders of worlds, robots and rules read files, and a world names its robot by a
//! relative path, so the embedded tree is unpacked once into a folder of its own
//! ([`unpack`]): `<cache>/assets/<version>-<id>/`, the id a hash of every embedded path and
//! byte. A copy that differs from the embedded bytes (edited, truncated by a full disk) is
//! replaced on the next start.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;

mod generated {
    include!(concat!(env!("OUT_DIR"), "/assets.rs"));
}

pub use generated::{FILES, ID};

/// The embedded file at `path` (`/`-separated, e.g. `web/index.html`), if there is one.
pub fn get(path: &str) -> Option<&'static [u8]> {
    FILES
        .binary_search_by(|(p, _)| (*p).cmp(path))
        .ok()
        .map(|i| FILES[i].1)
}

/// The folder name of this binary's unpacked copy: the crate version and the content id.
pub fn folder_name() -> String {
    format!("{}-{ID}", env!("CARGO_PKG_VERSION"))
}

/// Unpacks the embedded files into `<parent>/<folder_name()>` unless an identical copy is
/// already there, and returns that folder.
///
/// Safe against concurrent starts: the files are written into a private temporary folder that
/// is renamed into place; the loser of a race uses the winner's copy.
pub fn unpack(parent: &Path) -> anyhow::Result<PathBuf> {
    let target = parent.join(folder_name());
    if matches_embedded(&target) {
        return Ok(target);
    }
    std::fs::create_dir_all(parent)
        .with_context(|| format!("cannot create {}", parent.display()))?;
    let temp = parent.join(format!(
        ".unpacking-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or_default()
    ));
    let written = write_all(&temp);
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&temp);
        return Err(e);
    }
    if target.exists() {
        // A differing copy (or one another start just finished): the check decides.
        if matches_embedded(&target) {
            let _ = std::fs::remove_dir_all(&temp);
            return Ok(target);
        }
        std::fs::remove_dir_all(&target)
            .with_context(|| format!("cannot replace {}", target.display()))?;
    }
    match std::fs::rename(&temp, &target) {
        Ok(()) => Ok(target),
        // Another start renamed its copy into place between our check and our rename.
        Err(_) if matches_embedded(&target) => {
            let _ = std::fs::remove_dir_all(&temp);
            Ok(target)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&temp);
            Err(e).with_context(|| format!("cannot move the files to {}", target.display()))
        }
    }
}

/// Writes every embedded file under `dir`.
fn write_all(dir: &Path) -> anyhow::Result<()> {
    for (rel, bytes) in FILES {
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        let mut file = std::fs::File::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        file.write_all(bytes)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Whether every embedded file is in `dir` with exactly the embedded bytes (a few hundred
/// kilobytes are read; extra files are not looked at).
fn matches_embedded(dir: &Path) -> bool {
    FILES
        .iter()
        .all(|(rel, bytes)| std::fs::read(dir.join(rel)).is_ok_and(|b| b == *bytes))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn the_shipped_files_are_embedded_and_derived_ones_are_not() {
        for path in [
            "web/index.html",
            "worlds/space-lab/world.json",
            "worlds/robots/manutec_r3.urdf",
            "rules/handling/pick.rules",
        ] {
            assert!(get(path).is_some_and(|b| !b.is_empty()), "{path}");
        }
        assert!(FILES.windows(2).all(|w| w[0].0 < w[1].0), "sorted, unique");
        for (path, _) in FILES {
            assert!(!path.contains("/cache/"), "{path}");
            assert!(!path.starts_with("rules/learned/"), "{path}");
        }
    }

    #[test]
    fn unpacking_writes_the_bytes_and_repairs_an_edited_copy() {
        let parent = tempfile::tempdir().unwrap();
        let dir = unpack(parent.path()).unwrap();
        assert_eq!(dir, parent.path().join(folder_name()));
        for (rel, bytes) in FILES {
            assert_eq!(&std::fs::read(dir.join(rel)).unwrap(), bytes, "{rel}");
        }
        let page = dir.join("web/index.html");
        std::fs::write(&page, "edited").unwrap();
        assert_eq!(unpack(parent.path()).unwrap(), dir);
        assert_eq!(
            std::fs::read(&page).unwrap(),
            get("web/index.html").unwrap()
        );
        // No temporary folder is left behind.
        let names: Vec<_> = std::fs::read_dir(parent.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from(folder_name())]);
    }
}
