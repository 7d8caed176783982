//! Where the workbench reads its files from and where it writes.
//!
//! *Read* (`web/`, `worlds/` with the robots, `rules/` with the hand-written rules): the
//! **checkout** when the current folder or one above it holds `worlds/`, `web/` and
//! `rules/handling/` (development: edit a page or a world and restart), else the copy
//! **embedded** in the binary ([`crate::assets`]), unpacked into the cache folder. `--world
//! PATH` and `--web DIR` override one folder each.
//!
//! *Write*:
//!
//! | what | from a checkout | elsewhere | flag |
//! |---|---|---|---|
//! | OCMEM tables | `<cache>/ocmem/` | `<cache>/ocmem/` | – |
//! | recordings, instruction logs | `recordings/` | `<data>/recordings/` | `--recordings` |
//! | learned rules | `rules/learned/` | `<data>/rules/learned/` | `--learned` |
//!
//! `<cache>` is `$XDG_CACHE_HOME/wismo` or `~/.cache/wismo`, `<data>` is
//! `$XDG_DATA_HOME/wismo` or `~/.local/share/wismo` (the XDG base directories; a relative
//! `$XDG_…` is ignored, as the specification says).
//!
//! *Architecture invariant:* a binary run outside a checkout writes nothing into the checkout
//! it was built from: no path here is derived from where it was compiled.

use anyhow::Context as _;
use std::path::{Path, PathBuf};

/// The workbench's folders, resolved once by the binary ([`Layout::init`]) and passed to each
/// command: nothing here is process-wide.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The folder holding `web/`, `worlds/` and `rules/`.
    pub root: PathBuf,
    /// Whether [`Layout::root`] is a checkout (else the unpacked embedded copy).
    pub checkout: bool,
    /// `<cache>`, if the user has a cache folder.
    pub cache: Option<PathBuf>,
    /// `<data>`, if the user has a data folder.
    pub data: Option<PathBuf>,
}

impl Layout {
    /// Resolves the folders (unpacking the embedded files if there is no checkout). The
    /// binary calls it once and passes the layout to every command; an error says what is
    /// missing.
    pub fn init() -> anyhow::Result<Layout> {
        Layout::discover()
    }

    /// Where the OCMEM tables of the worlds this layout loads are cached: `<cache>/ocmem`, so
    /// that a world's folder is only read; `None` without a cache folder (each world's
    /// `cache/`).
    pub fn tables_dir(&self) -> Option<PathBuf> {
        self.cache.as_ref().map(|c| c.join("ocmem"))
    }

    /// Loads the world at `path` (a folder or file) with its tables sent to
    /// [`Layout::tables_dir`]. The error names the file, the JSON path and the reason.
    pub fn load_world(&self, path: &Path) -> anyhow::Result<wismo_robot::World> {
        let mut world = crate::convert::load_world(path)?;
        if let Some(dir) = self.tables_dir() {
            world.set_tables_dir(dir);
        }
        Ok(world)
    }

    /// Where recordings and instruction logs go unless `--recordings` says otherwise.
    pub fn recordings_dir(&self) -> PathBuf {
        self.writable("recordings")
    }

    /// Where learned rules are read from and written to unless `--learned` says otherwise.
    pub fn learned_dir(&self) -> PathBuf {
        self.writable("rules/learned")
    }

    /// Where the user's own worlds are kept unless `--worlds` says otherwise.
    pub fn user_worlds_dir(&self) -> Option<PathBuf> {
        self.data.as_ref().map(|d| d.join("worlds"))
    }

    /// Finds the checkout from the current folder up, else unpacks the embedded files.
    pub fn discover() -> anyhow::Result<Layout> {
        let cache = xdg_dir("XDG_CACHE_HOME", ".cache");
        let data = xdg_dir("XDG_DATA_HOME", ".local/share");
        let cwd = std::env::current_dir().ok();
        if let Some(root) = cwd.as_deref().and_then(find_checkout) {
            return Ok(Layout {
                root,
                checkout: true,
                cache,
                data,
            });
        }
        let cache_dir = cache.clone().context(
            "not in a checkout, and no cache folder to unpack the workbench's files into: set \
             $HOME or $XDG_CACHE_HOME",
        )?;
        let root = crate::assets::unpack(&cache_dir.join("assets"))
            .context("unpacking the workbench's files")?;
        Ok(Layout {
            root,
            checkout: false,
            cache,
            data,
        })
    }

    /// `rel` in the checkout, else in the data folder; without a data folder (no `$HOME`, no
    /// `$XDG_DATA_HOME`), in the unpacked copy, which is never a checkout.
    fn writable(&self, rel: &str) -> PathBuf {
        match (&self.data, self.checkout) {
            (Some(data), false) => data.join(rel),
            _ => self.root.join(rel),
        }
    }
}

/// The nearest folder from `start` up that holds `worlds/`, `web/` and `rules/handling/`.
pub fn find_checkout(start: &Path) -> Option<PathBuf> {
    start
        .ancestors()
        .find(|p| {
            p.join("worlds").is_dir() && p.join("web").is_dir() && p.join("rules/handling").is_dir()
        })
        .map(Path::to_path_buf)
}

/// `$<var>/wismo` if it is an absolute path, else `$HOME/<fallback>/wismo`.
fn xdg_dir(var: &str, fallback: &str) -> Option<PathBuf> {
    let from_var = std::env::var_os(var)
        .map(PathBuf::from)
        .filter(|p| p.is_absolute());
    let base = from_var.or_else(|| {
        std::env::var_os("HOME")
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
            .map(|home| home.join(fallback))
    })?;
    Some(base.join("wismo"))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn a_checkout_is_found_from_a_folder_inside_it_and_nowhere_else() {
        let temp = tempfile::tempdir().unwrap();
        let root = temp.path().join("repo");
        for d in ["worlds", "web", "rules/handling", "server/wismo/src"] {
            std::fs::create_dir_all(root.join(d)).unwrap();
        }
        assert_eq!(find_checkout(&root), Some(root.clone()));
        assert_eq!(
            find_checkout(&root.join("server/wismo/src")),
            Some(root.clone())
        );
        assert_eq!(find_checkout(temp.path()), None);
        // A folder with only some of the three is no checkout.
        let partial = temp.path().join("partial");
        for d in ["worlds", "web"] {
            std::fs::create_dir_all(partial.join(d)).unwrap();
        }
        assert_eq!(find_checkout(&partial), None);
    }

    #[test]
    fn writable_folders_are_the_checkouts_or_the_data_folders() {
        let checkout = Layout {
            root: PathBuf::from("/repo"),
            checkout: true,
            cache: Some(PathBuf::from("/c/wismo")),
            data: Some(PathBuf::from("/d/wismo")),
        };
        assert_eq!(
            checkout.writable("recordings"),
            Path::new("/repo/recordings")
        );
        let installed = Layout {
            root: PathBuf::from("/c/wismo/assets/x"),
            checkout: false,
            ..checkout
        };
        assert_eq!(
            installed.writable("rules/learned"),
            Path::new("/d/wismo/rules/learned")
        );
    }
}
