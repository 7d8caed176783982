//! A world's history on disk: every change written atomically and appended to `log.jsonl`,
//! the last versions kept for undo (older ones pruned), and the history read back.

use super::*;

/// Copies the files of folder `from` into `to` (one level: parts are files).
pub(super) fn copy_dir(from: &Path, to: &Path) -> Result<(), WorldsError> {
    std::fs::create_dir_all(to)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", to.display()))?;
    for entry in std::fs::read_dir(from)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", from.display()))?
        .flatten()
    {
        let path = entry.path();
        if path.is_file() {
            let bytes = std::fs::read(&path)
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
            write_atomic(&to.join(entry.file_name()), &bytes)?;
        }
    }
    Ok(())
}

/// Writes `bytes` to `file` atomically: a temporary file beside it, synced, renamed over it,
/// the folder synced.
pub fn write_atomic(file: &Path, bytes: &[u8]) -> Result<(), WorldsError> {
    let dir = file.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        file.file_name().and_then(|n| n.to_str()).unwrap_or("file"),
        std::process::id()
    ));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, file)?;
        std::fs::File::open(dir)?.sync_all()
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        WorldsError::Io(anyhow::anyhow!("cannot write {}: {e}", file.display()))
    })
}

pub(super) fn append_log(
    dir: &Path,
    seq: u64,
    change: &str,
    undoable: bool,
) -> Result<(), WorldsError> {
    let entry = WorldChange {
        seq,
        unix_time_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        change: change.to_owned(),
        undoable,
    };
    let line = serde_json::to_string(&entry).map_err(|e| anyhow::anyhow!("{e}"))? + "\n";
    let file = dir.join("history").join("log.jsonl");
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&file)
        .map_err(|e| anyhow::anyhow!("cannot open {}: {e}", file.display()))?;
    f.write_all(line.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", file.display()))?;
    Ok(())
}

/// The change log; a torn last line (a crash while appending) is left out.
pub(super) fn read_log(dir: &Path) -> Vec<WorldChange> {
    std::fs::read_to_string(dir.join("history").join("log.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The kept documents before changes: (change number, file), oldest first.
pub(super) fn kept_versions(history: &Path) -> Vec<(u64, PathBuf)> {
    let mut out: Vec<(u64, PathBuf)> = std::fs::read_dir(history)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_str()?.to_owned();
            let seq = name.strip_suffix(".json")?.parse().ok()?;
            Some((seq, e.path()))
        })
        .collect();
    out.sort();
    out
}

pub(super) fn prune_history(history: &Path) {
    let kept = kept_versions(history);
    if kept.len() > UNDO_DEPTH {
        for (_, f) in &kept[..kept.len() - UNDO_DEPTH] {
            let _ = std::fs::remove_file(f);
        }
    }
}

impl WorldStore {
    /// Puts back the document before the last change still kept.
    pub fn undo(&self, name: &str, by: Option<&str>) -> Result<StoredWorld, WorldsError> {
        let _guard = self.write.lock().unwrap_or_else(PoisonError::into_inner);
        let stored = self.writable(name)?;
        self.check_editor(name, by)?;
        let dir = stored.dir();
        let kept = kept_versions(&dir.join("history"));
        let Some((seq, file)) = kept.last().cloned() else {
            return Err(WorldsError::NothingToUndo(format!(
                "world `{name}`: no change left to undo (the last {UNDO_DEPTH} are kept)"
            )));
        };
        let old = std::fs::read(&file)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", file.display()))?;
        write_atomic(&stored.file, &old)?;
        std::fs::remove_file(&file)
            .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", file.display()))?;
        append_log(&dir, stored.changes + 1, &format!("undo of {seq}"), false)?;
        // The document put back was accepted once; its warnings are the loader's now.
        let warnings = World::load(&stored.file)
            .map(|w| w.warnings().to_vec())
            .unwrap_or_default();
        Ok(StoredWorld {
            warnings,
            ..self.read(name)?
        })
    }

    /// The changes of the user's world `name`, oldest first.
    pub fn history(&self, name: &str) -> Result<Vec<WorldChange>, WorldsError> {
        let stored = self.read(name)?;
        if stored.source == WorldSource::Shipped {
            return Ok(Vec::new());
        }
        let dir = stored.dir();
        let kept: Vec<u64> = kept_versions(&dir.join("history"))
            .into_iter()
            .map(|(s, _)| s)
            .collect();
        Ok(read_log(&dir)
            .into_iter()
            .map(|mut c| {
                c.undoable = kept.contains(&c.seq);
                c
            })
            .collect())
    }
}
