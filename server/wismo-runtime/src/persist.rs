//! Durable files: the instruction log of a teaching session (append-only, one checksummed record
//! per line, fsynced before a step is acknowledged) and learned rule files (written atomically:
//! temporary file, fsync, rename, fsync of the folder).
//!
//! The record format and its torn-tail recovery live in `wismo_planning::{encode_record,
//! decode_log}`; this module does the IO. A crash at any point loses nothing that was
//! acknowledged: an acknowledged record was fsynced, a torn last record was never acknowledged
//! and is cut off when the log is reopened, and a rule file is always the old or the new version.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context as _, bail};
use wismo_planning::{Record, decode_log, encode_record};

/// An open instruction log, positioned at its end.
pub struct InstructionLog {
    file: File,
    path: PathBuf,
}

impl InstructionLog {
    /// Creates `<dir>/<session>.log`; never opens an existing file (an earlier recording is
    /// never overwritten).
    pub fn create(dir: &Path, session: &str) -> anyhow::Result<InstructionLog> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join(format!("{session}.log"));
        let file = OpenOptions::new()
            .append(true)
            .create_new(true)
            .open(&path)
            .with_context(|| format!("cannot create the instruction log {}", path.display()))?;
        sync_dir(dir)?;
        Ok(InstructionLog { file, path })
    }

    /// Opens an existing log to resume it: decodes every record, cuts off a torn last record
    /// (it was never acknowledged) and positions at the end for appending.
    pub fn reopen(path: &Path) -> anyhow::Result<(InstructionLog, Vec<Record>)> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let (records, tail) = decode_log(&bytes).with_context(|| format!("{}", path.display()))?;
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        if tail.torn_bytes > 0 {
            file.set_len(tail.valid_len as u64)?;
            file.sync_all()?;
        }
        drop(file);
        let file = OpenOptions::new().append(true).open(path)?;
        Ok((
            InstructionLog {
                file,
                path: path.to_path_buf(),
            },
            records,
        ))
    }

    /// Appends records and fsyncs: when this returns `Ok`, they survive a crash, and only then
    /// may the step be acknowledged.
    pub fn append(&mut self, records: &[Record]) -> anyhow::Result<()> {
        if records.is_empty() {
            return Ok(());
        }
        let mut text = String::new();
        for r in records {
            text.push_str(&encode_record(r));
        }
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.sync_data())
            .with_context(|| format!("cannot append to {}", self.path.display()))
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The logs under `dir` whose session never finished (no `finished` record): the sessions a
/// restarted server offers to resume, sorted by name.
pub fn interrupted_sessions(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "log"))
        .filter(|p| {
            std::fs::read(p)
                .ok()
                .and_then(|bytes| decode_log(&bytes).ok())
                .is_some_and(|(records, _)| {
                    !records.iter().any(|r| matches!(r, Record::Finished { .. }))
                })
        })
        .collect();
    out.sort();
    out
}

/// Writes `contents` to `path` atomically: a temporary file beside it (a name of its own per
/// writer), fsync, rename over `path`, fsync of the folder. Readers see the old or the new file,
/// never a partial one.
pub fn write_atomically(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    static WRITERS: AtomicU64 = AtomicU64::new(0);
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let n = WRITERS.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp.{}.{n}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot write {}", path.display()));
    }
    sync_dir(dir)
}

/// Saves a learned-rule library (`file name → text`, from `Library::files`) under `dir`, each
/// file atomically; a `*.rules` file of the folder that the library no longer has (every rule
/// of it deleted) is emptied the same way, so that a crash at any point leaves every file
/// whole, old or new. File names must be plain (no folders).
pub fn save_learned(dir: &Path, files: &BTreeMap<String, String>) -> anyhow::Result<()> {
    for (name, text) in files {
        if name.contains('/') || name.contains('\\') || name.starts_with('.') || name.is_empty() {
            bail!("refusing to write learned rules to `{name}`: not a plain file name");
        }
        write_atomically(&dir.join(name), text.as_bytes())?;
    }
    let stale: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rules"))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !files.contains_key(n.to_string_lossy().as_ref()))
        })
        .collect();
    for p in &stale {
        write_atomically(
            p,
            b"# Learned by demonstration: every rule of this file was deleted.\n",
        )?;
    }
    Ok(())
}

/// Appends one line to a journal file and fsyncs it (the file is created if missing).
pub fn append_line(path: &Path, line: &str) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let mut f = OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    f.write_all(format!("{line}\n").as_bytes())
        .and_then(|()| f.sync_data())
        .with_context(|| format!("cannot append to {}", path.display()))
}

fn sync_dir(dir: &Path) -> anyhow::Result<()> {
    match File::open(dir).and_then(|d| d.sync_all()) {
        Ok(()) => Ok(()),
        // Some file systems cannot fsync a folder; the rename is still atomic there.
        Err(e)
            if e.kind() == ErrorKind::InvalidInput || e.kind() == ErrorKind::PermissionDenied =>
        {
            Ok(())
        }
        Err(e) => Err(e).with_context(|| format!("cannot sync {}", dir.display())),
    }
}
