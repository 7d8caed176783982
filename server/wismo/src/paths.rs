//! Where the workbench finds its folders (`worlds/`, `web/`, `recordings/`).

use std::path::{Path, PathBuf};

/// The folder that holds `worlds/` and `web/`: the current directory if it has both (running
/// from a checkout or an unpacked release), else the checkout this binary was built from (so
/// `cargo run` works from any subdirectory).
pub fn project_root() -> PathBuf {
    let has_both = |p: &Path| p.join("worlds").is_dir() && p.join("web").is_dir();
    if let Ok(cwd) = std::env::current_dir()
        && has_both(&cwd)
    {
        return cwd;
    }
    let built_from = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    if has_both(&built_from) {
        return built_from.canonicalize().unwrap_or(built_from);
    }
    PathBuf::from(".")
}
