//! The worlds a server knows: the shipped ones (read-only, `worlds/` of the checkout or the
//! unpacked copy) and the user's, each a folder `<name>/world.json` in the user's worlds folder
//! (`--worlds DIR`, default `<data>/worlds`, never inside the checkout unless asked).
//!
//! Every change of a user's world goes through the world loader ([`World::from_str`]) before it
//! is stored: a document the loader refuses leaves the stored world byte-identical, and the
//! error names the JSON path. A save is atomic (a temporary file in the same folder, synced,
//! renamed over the old one, the folder synced): after a crash the file is the old or the new
//! document, never a torn one. Before each change the old document is kept in
//! `<name>/history/` (the last [`UNDO_DEPTH`]), and `<name>/history/log.jsonl` lists every
//! change; [`WorldStore::undo`] puts the last kept document back.
//!
//! A document's `robot.urdf` that names a shipped robot the way the shipped worlds do
//! (`../robots/manutec_r3.urdf`) resolves to it: the store copies the shipped robot's files
//! into the user's worlds folder (`robots/`, once), so that a saved world loads on its own
//! (`wismo run --world DIR/<name>`).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use serde_json::Value;
use wismo_robot::{Problem, World, WorldError};

use crate::error::AppError;

mod history;

use history::*;

/// Changes kept for [`WorldStore::undo`], per world.
pub const UNDO_DEPTH: usize = 20;

/// The largest world document stored, bytes of JSON.
pub const MAX_DOCUMENT_BYTES: usize = 1 << 20;

/// Where a world comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldSource {
    /// Shipped with the workbench: read-only (copy it to change it).
    Shipped,
    /// The user's, in the worlds folder.
    User,
}

/// One world as stored.
#[derive(Clone, Debug)]
pub struct StoredWorld {
    /// Its name (the folder's).
    pub name: String,
    /// Shipped or the user's.
    pub source: WorldSource,
    /// Its `world.json`.
    pub file: PathBuf,
    /// The document.
    pub document: Value,
    /// Changes made through the store so far (0 for a shipped world).
    pub changes: u64,
    /// What the loader accepted with a warning when this change was made (a typed position
    /// out of the arm's reach, an open mesh hulled), each with its JSON path; empty on a read,
    /// which does not run the loader.
    pub warnings: Vec<Problem>,
}

impl StoredWorld {
    /// The world's folder.
    pub fn dir(&self) -> PathBuf {
        self.file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
    }
}

/// One logged change of a user's world (a line of `history/log.jsonl`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct WorldChange {
    /// Its number (1 = the world's creation).
    pub seq: u64,
    /// When, seconds since the Unix epoch.
    pub unix_time_s: u64,
    /// What changed, in words (`PUT objects/probe_1`, `undo of 4`).
    pub change: String,
    /// Whether the document before it is still kept (it can be undone).
    #[serde(default)]
    pub undoable: bool,
}

/// What a new world starts from.
pub enum NewWorld {
    /// A whole document.
    Document(Value),
    /// A copy of another world (shipped or the user's).
    CopyOf(String),
    /// An empty cell for a shipped robot (its URDF file name, `manutec_r3.urdf`, or stem).
    EmptyFor(String),
}

/// The worlds of one server (no process-wide state: the server holds it in its app state).
pub struct WorldStore {
    shipped: PathBuf,
    user: Option<PathBuf>,
    /// Where the loaded worlds' tables are cached (`None`: each world's `cache/`).
    tables_dir: Option<PathBuf>,
    /// Serialises changes (reads need no lock: files are replaced atomically).
    write: Mutex<()>,
    /// Who edits each user's world (the one-controller rule of sessions): while someone
    /// controls a world, only they change it.
    editors: Mutex<std::collections::BTreeMap<String, String>>,
    /// The latest uploads of CAD parts, by world and file: how far each import is.
    uploads: Mutex<Vec<((String, String), PartUpload)>>,
}

/// Uploads whose progress is kept at most (the oldest goes first).
const MAX_UPLOADS: usize = 64;

/// How the upload of a CAD part goes ([`WorldStore::put_part`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PartUpload {
    /// `processing`, `stored` or `refused`.
    pub state: &'static str,
    /// What the import does now, in words (`reading`, `checking the surface`, `covering the
    /// solid`, `done`).
    pub stage: String,
    /// How much of the import is done, 0 to 1.
    pub fraction: f64,
    /// The file's size, bytes.
    pub bytes: usize,
    /// Its triangles, once read.
    pub triangles: Option<usize>,
    /// What was accepted with a warning.
    pub warnings: Vec<String>,
    /// Why it was refused.
    pub error: Option<String>,
}

/// Why a worlds request failed.
#[derive(Debug, thiserror::Error)]
pub enum WorldsError {
    /// No world of that name.
    #[error("{0}")]
    NotFound(String),
    /// A shipped world cannot be changed.
    #[error("{0}")]
    ReadOnly(String),
    /// The name is taken.
    #[error("{0}")]
    Exists(String),
    /// The request is wrong in `field` (a JSON path of the request body or the document).
    #[error("{reason}")]
    Invalid {
        /// The JSON path.
        field: String,
        /// What is wrong, every problem the loader found.
        reason: String,
    },
    /// Nothing to undo.
    #[error("{0}")]
    NothingToUndo(String),
    /// Another operator controls the world's editing.
    #[error("`{controller}` is editing world `{world}`; they must release it first")]
    NotEditor {
        /// The world.
        world: String,
        /// Who controls it.
        controller: String,
    },
    /// The server has no folder for the user's worlds.
    #[error(
        "this server has no folder for your worlds (no data folder: set $HOME or \
         $XDG_DATA_HOME, or start it with --worlds DIR)"
    )]
    NoFolder,
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] anyhow::Error),
}

impl From<WorldsError> for AppError {
    fn from(e: WorldsError) -> AppError {
        match e {
            WorldsError::NotFound(m) => AppError::NotFound(m),
            WorldsError::ReadOnly(m) => AppError::Conflict(m),
            WorldsError::Exists(m) => AppError::Conflict(m),
            WorldsError::NothingToUndo(m) => AppError::Conflict(m),
            WorldsError::NotEditor { world, controller } => {
                let mut detail = serde_json::Map::new();
                detail.insert("controller".into(), Value::String(controller.clone()));
                AppError::ConflictWith {
                    message: WorldsError::NotEditor { world, controller }.to_string(),
                    detail,
                }
            }
            WorldsError::Invalid { field, reason } => AppError::BadField {
                field,
                message: reason,
            },
            e @ WorldsError::NoFolder => AppError::Unavailable(e.to_string()),
            WorldsError::Io(e) => AppError::Internal(e),
        }
    }
}

/// Whether `name` can name a world: 1–64 of `a-z`, `0-9`, `_`, `-`, starting with a letter or
/// digit.
pub fn check_name(name: &str) -> Result<(), WorldsError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
        && name
            .bytes()
            .next()
            .is_some_and(|b| b.is_ascii_lowercase() || b.is_ascii_digit());
    if ok {
        Ok(())
    } else {
        Err(WorldsError::Invalid {
            field: "name".into(),
            reason: format!(
                "`{name}` cannot name a world: use 1–64 lower-case letters, digits, `_` and `-`, \
                 starting with a letter or digit"
            ),
        })
    }
}

impl WorldStore {
    /// The shipped worlds in `shipped` (a `worlds/` folder, robots in `shipped/robots`) and the
    /// user's in `user`; the tables of the worlds it loads are cached in `tables_dir` (`None`:
    /// each world's `cache/` folder).
    pub fn new(shipped: PathBuf, user: Option<PathBuf>, tables_dir: Option<PathBuf>) -> WorldStore {
        WorldStore {
            shipped,
            user,
            tables_dir,
            write: Mutex::new(()),
            editors: Mutex::new(std::collections::BTreeMap::new()),
            uploads: Mutex::new(Vec::new()),
        }
    }

    /// How the latest upload of part `file` of world `name` goes, or went; a part stored
    /// before (by an earlier server) is `stored` with its size only.
    pub fn part_upload(&self, name: &str, file: &str) -> Result<PartUpload, WorldsError> {
        let key = (name.to_owned(), file.to_owned());
        if let Some((_, u)) = self.lock_uploads().iter().find(|(k, _)| *k == key) {
            return Ok(u.clone());
        }
        let stored = self.read(name)?;
        let path = stored.dir().join("parts").join(file);
        match std::fs::metadata(&path) {
            Ok(m) if m.is_file() && !file.starts_with('.') && !file.contains('/') => {
                Ok(PartUpload {
                    state: "stored",
                    stage: "done".into(),
                    fraction: 1.0,
                    bytes: usize::try_from(m.len()).unwrap_or(usize::MAX),
                    triangles: None,
                    warnings: Vec::new(),
                    error: None,
                })
            }
            _ => Err(WorldsError::NotFound(format!(
                "world `{name}` has no part `{file}` and no upload of it"
            ))),
        }
    }

    pub(super) fn lock_uploads(
        &self,
    ) -> std::sync::MutexGuard<'_, Vec<((String, String), PartUpload)>> {
        // Whole values are replaced under the lock; a poisoned one still holds consistent data.
        self.uploads.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Records how the upload of `file` to `name` goes.
    pub(super) fn set_upload(&self, name: &str, file: &str, upload: PartUpload) {
        let key = (name.to_owned(), file.to_owned());
        let mut uploads = self.lock_uploads();
        uploads.retain(|(k, _)| *k != key);
        if uploads.len() >= MAX_UPLOADS {
            uploads.remove(0);
        }
        uploads.push((key, upload));
    }

    /// The user's worlds folder.
    pub fn user_dir(&self) -> Option<&Path> {
        self.user.as_deref()
    }

    /// The shipped robots (URDF file names), sorted.
    pub fn shipped_robots(&self) -> Vec<String> {
        let mut out: Vec<String> = std::fs::read_dir(self.shipped.join("robots"))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().to_str().map(str::to_owned))
            .filter(|n| n.ends_with(".urdf"))
            .collect();
        out.sort();
        out
    }

    /// Every world, shipped first, each sorted by name. A user's world that no longer loads is
    /// listed too (its summary says why).
    pub fn list(&self) -> Vec<StoredWorld> {
        let mut out = Vec::new();
        for (source, dir) in self.folders() {
            for name in World::list(dir) {
                if source == WorldSource::User && out.iter().any(|w: &StoredWorld| w.name == name) {
                    continue;
                }
                if let Ok(w) = self.read_in(source, dir, &name) {
                    out.push(w);
                }
            }
        }
        out
    }

    pub(super) fn folders(&self) -> Vec<(WorldSource, &Path)> {
        let mut out = vec![(WorldSource::Shipped, self.shipped.as_path())];
        if let Some(u) = &self.user {
            out.push((WorldSource::User, u.as_path()));
        }
        out
    }

    pub(super) fn read_in(
        &self,
        source: WorldSource,
        dir: &Path,
        name: &str,
    ) -> Result<StoredWorld, WorldsError> {
        let file = dir.join(name).join("world.json");
        let text = std::fs::read_to_string(&file)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", file.display()))?;
        let document: Value = serde_json::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", file.display()))?;
        let changes = match source {
            WorldSource::Shipped => 0,
            WorldSource::User => read_log(&dir.join(name)).last().map_or(0, |c| c.seq),
        };
        Ok(StoredWorld {
            name: name.to_owned(),
            source,
            file,
            document,
            changes,
            warnings: Vec::new(),
        })
    }

    /// The world `name` as stored (the shipped one where both have the name: shipped names
    /// cannot be taken).
    pub fn read(&self, name: &str) -> Result<StoredWorld, WorldsError> {
        check_name(name).map_err(|_| self.not_found(name))?;
        for (source, dir) in self.folders() {
            if dir.join(name).join("world.json").is_file() {
                return self.read_in(source, dir, name);
            }
        }
        Err(self.not_found(name))
    }

    pub(super) fn not_found(&self, name: &str) -> WorldsError {
        let known: Vec<String> = self.list().into_iter().map(|w| w.name).collect();
        WorldsError::NotFound(format!(
            "no world named `{name}`; known worlds: {}",
            known.join(", ")
        ))
    }

    /// The world model of `name`, loaded from its file.
    pub fn load(&self, name: &str) -> Result<World, WorldsError> {
        let stored = self.read(name)?;
        let mut world = crate::convert::load_world(&stored.file)
            .map_err(|e| WorldsError::Io(anyhow::anyhow!("world `{name}` does not load: {e:#}")))?;
        if let Some(dir) = &self.tables_dir {
            world.set_tables_dir(dir.clone());
        }
        Ok(world)
    }

    /// Creates the user's world `name`.
    pub fn create(&self, name: &str, from: NewWorld) -> Result<StoredWorld, WorldsError> {
        check_name(name)?;
        let user = self.user.clone().ok_or(WorldsError::NoFolder)?;
        let _guard = self.write.lock().unwrap_or_else(PoisonError::into_inner);
        if self.read(name).is_ok() {
            return Err(WorldsError::Exists(format!(
                "a world named `{name}` exists; choose another name (a shipped world is \
                 changed by copying it: `{{\"name\": \"my-{name}\", \"from\": \"{name}\"}}`)"
            )));
        }
        let mut copied_parts = None;
        let (mut document, prefix, change) = match from {
            NewWorld::Document(d) => (d, "document.", "created from a document".to_owned()),
            NewWorld::CopyOf(other) => {
                let src = self.read(&other).map_err(|e| match e {
                    WorldsError::NotFound(m) => WorldsError::Invalid {
                        field: "from".into(),
                        reason: m,
                    },
                    e => e,
                })?;
                copied_parts = Some(src.dir().join("parts"));
                let mut d = src.document;
                rebase_robot(&mut d, &src.file, &self.shipped);
                (d, "", format!("copied from `{other}`"))
            }
            NewWorld::EmptyFor(robot) => (
                self.empty_document(&robot)?,
                "",
                format!("an empty cell for {robot}"),
            ),
        };
        if let Some(obj) = document.as_object_mut() {
            obj.insert("name".into(), Value::String(name.to_owned()));
        }
        let dir = user.join(name);
        // The folder first: the loader resolves `../robots/…` through it.
        std::fs::create_dir_all(dir.join("history"))
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
        // A copy brings its CAD parts (files its document names under `parts/`).
        if let Some(src) = &copied_parts
            && src.is_dir()
        {
            copy_dir(src, &dir.join("parts"))?;
        }
        let (text, warnings) = match self.validate(&dir, &document, prefix) {
            Ok(t) => t,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                return Err(e);
            }
        };
        write_atomic(&dir.join("world.json"), text.as_bytes())?;
        append_log(&dir, 1, &change, false)?;
        Ok(StoredWorld {
            warnings,
            ..self.read(name)?
        })
    }

    /// An empty cell (no classes but `object`, no objects, the robot at its zero pose) for the
    /// shipped robot `robot`.
    pub(super) fn empty_document(&self, robot: &str) -> Result<Value, WorldsError> {
        let file = if robot.ends_with(".urdf") {
            robot.to_owned()
        } else {
            format!("{robot}.urdf")
        };
        let robots = self.shipped_robots();
        if !robots.contains(&file) {
            return Err(WorldsError::Invalid {
                field: "robot".into(),
                reason: format!(
                    "no shipped robot `{robot}`; shipped robots: {}",
                    robots.join(", ")
                ),
            });
        }
        // The home pose of a shipped world with that robot, else the zero pose.
        let home = self
            .list()
            .into_iter()
            .filter(|w| w.source == WorldSource::Shipped)
            .find(|w| w.document["robot"]["urdf"].as_str() == Some(&format!("../robots/{file}")))
            .map(|w| w.document["robot"]["home_joints_rad"].clone())
            .unwrap_or_else(|| serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        Ok(serde_json::json!({
            "name": "",
            "description": "",
            "robot": {"urdf": format!("../robots/{file}"), "home_joints_rad": home},
            "classes": [{"name": "object"}],
            "objects": [],
            "initial_state": {},
            "plans": []
        }))
    }

    /// Changes the user's world `name` by `f` on its document (`by`: the operator, who must
    /// control its editing if anyone does), validated and stored atomically with the old
    /// document kept for undo; `f`'s error or the loader's leaves it unchanged.
    pub fn edit(
        &self,
        name: &str,
        by: Option<&str>,
        change: &str,
        f: impl FnOnce(&mut Value) -> Result<(), WorldsError>,
    ) -> Result<StoredWorld, WorldsError> {
        let _guard = self.write.lock().unwrap_or_else(PoisonError::into_inner);
        let stored = self.writable(name)?;
        self.check_editor(name, by)?;
        let change = by.map_or_else(|| change.to_owned(), |b| format!("{change} (by {b})"));
        let dir = stored.dir();
        let mut document = stored.document.clone();
        f(&mut document)?;
        if let Some(obj) = document.as_object_mut() {
            obj.insert("name".into(), Value::String(name.to_owned()));
        }
        let (text, warnings) = self.validate(&dir, &document, "")?;
        let seq = stored.changes + 1;
        // The document before the change, for undo; then the change itself.
        let old = std::fs::read(&stored.file)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", stored.file.display()))?;
        write_atomic(&dir.join("history").join(format!("{seq:06}.json")), &old)?;
        write_atomic(&stored.file, text.as_bytes())?;
        append_log(&dir, seq, &change, true)?;
        prune_history(&dir.join("history"));
        Ok(StoredWorld {
            warnings,
            ..self.read(name)?
        })
    }

    /// Stores a CAD part (STL or OBJ) for the user's world `name` as `parts/<file>`, after
    /// reading it as the world loader will (format from the extension, limits, degenerate and
    /// open surfaces); a document object then names it (`{"mesh": {"file": "parts/<file>"}}`).
    /// Returns the stored file's path in the document's terms and the mesh's triangle count and
    /// warnings. Replacing a part that a document uses takes effect at the next change or load.
    pub fn put_part(
        &self,
        name: &str,
        by: Option<&str>,
        file: &str,
        bytes: &[u8],
    ) -> Result<(String, usize, Vec<String>), WorldsError> {
        let ok_name = !file.is_empty()
            && file.len() <= 128
            && !file.starts_with('.')
            && file
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
        if !ok_name {
            return Err(WorldsError::Invalid {
                field: "file".into(),
                reason: format!(
                    "`{file}` cannot name a part: 1–128 letters, digits, `_`, `-` and `.`, \
                     ending in .stl or .obj"
                ),
            });
        }
        // Refused before the import when it could not be stored anyway (checked again below).
        self.writable(name)?;
        self.check_editor(name, by)?;
        let upload = |state, stage: &str, fraction| PartUpload {
            state,
            stage: stage.to_owned(),
            fraction,
            bytes: bytes.len(),
            triangles: None,
            warnings: Vec::new(),
            error: None,
        };
        self.set_upload(name, file, upload("processing", "reading", 0.0));
        let imported = wismo_robot::MeshFormat::from_name(file)
            .ok_or_else(|| wismo_robot::MeshError::UnknownFormat {
                file: file.to_owned(),
            })
            .and_then(|format| {
                wismo_robot::Mesh::import_bytes_reporting(
                    file,
                    bytes,
                    format,
                    &wismo_robot::MeshOptions::default(),
                    &|stage, fraction| {
                        self.set_upload(name, file, upload("processing", stage, fraction));
                    },
                )
            });
        let mesh = match imported {
            Ok(mesh) => mesh,
            Err(e) => {
                let mut refused = upload("refused", "done", 1.0);
                refused.error = Some(e.to_string());
                self.set_upload(name, file, refused);
                return Err(WorldsError::Invalid {
                    field: "body".into(),
                    reason: e.to_string(),
                });
            }
        };
        let mut stored_upload = upload("stored", "done", 1.0);
        stored_upload.triangles = Some(mesh.triangles().len());
        stored_upload.warnings = mesh.warnings().to_vec();
        let _guard = self.write.lock().unwrap_or_else(PoisonError::into_inner);
        let stored = self.writable(name)?;
        self.check_editor(name, by)?;
        let dir = stored.dir();
        let parts = dir.join("parts");
        std::fs::create_dir_all(&parts)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", parts.display()))?;
        write_atomic(&parts.join(file), bytes)?;
        let change = format!("PUT parts/{file}");
        let change = by.map_or_else(|| change.clone(), |b| format!("{change} (by {b})"));
        append_log(&dir, stored.changes + 1, &change, false)?;
        self.set_upload(name, file, stored_upload);
        Ok((
            format!("parts/{file}"),
            mesh.triangles().len(),
            mesh.warnings().to_vec(),
        ))
    }

    /// Who controls the editing of `name`, if anyone.
    pub fn editor(&self, name: &str) -> Option<String> {
        self.editors
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .get(name)
            .cloned()
    }

    /// `operator` takes control of editing the user's world `name` (refused while another
    /// holds it; taking it again is a no-op).
    pub fn take_control(&self, name: &str, operator: &str) -> Result<(), WorldsError> {
        self.writable(name)?;
        self.set_editor(name, operator, Some(operator))
    }

    /// `operator` gives the control of `name` back (refused if another holds it).
    pub fn release_control(&self, name: &str, operator: &str) -> Result<(), WorldsError> {
        self.set_editor(name, operator, None)
    }

    /// Makes `to` the editor of `name` if `operator` may: nobody or `operator` holds it now.
    pub(super) fn set_editor(
        &self,
        name: &str,
        operator: &str,
        to: Option<&str>,
    ) -> Result<(), WorldsError> {
        let mut editors = self.editors.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(c) = editors.get(name).filter(|c| *c != operator) {
            return Err(WorldsError::NotEditor {
                world: name.to_owned(),
                controller: c.clone(),
            });
        }
        match to {
            Some(op) => editors.insert(name.to_owned(), op.to_owned()),
            None => editors.remove(name),
        };
        Ok(())
    }

    /// Whether `operator` (`None`: a client that names nobody) may change `name` now: anyone
    /// while nobody controls it, else only its controller.
    pub fn check_editor(&self, name: &str, operator: Option<&str>) -> Result<(), WorldsError> {
        match self.editor(name) {
            Some(c) if Some(c.as_str()) != operator => Err(WorldsError::NotEditor {
                world: name.to_owned(),
                controller: c,
            }),
            _ => Ok(()),
        }
    }

    /// Deletes the user's world `name` (its folder).
    pub fn delete(&self, name: &str, by: Option<&str>) -> Result<(), WorldsError> {
        let _guard = self.write.lock().unwrap_or_else(PoisonError::into_inner);
        let stored = self.writable(name)?;
        self.check_editor(name, by)?;
        let dir = stored.dir();
        std::fs::remove_dir_all(&dir)
            .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", dir.display()))?;
        self.editors
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .remove(name);
        Ok(())
    }

    pub(super) fn writable(&self, name: &str) -> Result<StoredWorld, WorldsError> {
        let stored = self.read(name)?;
        if stored.source == WorldSource::Shipped {
            return Err(WorldsError::ReadOnly(format!(
                "`{name}` is a shipped world and read-only; copy it to change it: POST \
                 /api/worlds {{\"name\": \"my-{name}\", \"from\": \"{name}\"}}"
            )));
        }
        Ok(stored)
    }

    /// Checks `document` with the world loader as the file `dir/world.json`, after making the
    /// shipped robot it names available beside the user's worlds; the text to store and the
    /// loader's warnings. Problems and warnings name their JSON path with `prefix` before it.
    pub(super) fn validate(
        &self,
        dir: &Path,
        document: &Value,
        prefix: &str,
    ) -> Result<(String, Vec<Problem>), WorldsError> {
        let text = serde_json::to_string_pretty(document)
            .map_err(|e| anyhow::anyhow!("cannot write the document: {e}"))?;
        if text.len() > MAX_DOCUMENT_BYTES {
            return Err(WorldsError::Invalid {
                field: prefix.trim_end_matches('.').to_owned(),
                reason: format!(
                    "the document has {} bytes; a world holds at most {MAX_DOCUMENT_BYTES}",
                    text.len()
                ),
            });
        }
        if let Some(parent) = dir.parent() {
            self.provide_robot(parent, document);
        }
        match World::from_str(&text, &dir.join("world.json")) {
            Ok(world) => {
                let warnings = world
                    .warnings()
                    .iter()
                    .map(|p| Problem {
                        json_path: format!("{prefix}{}", p.json_path),
                        reason: p.reason.clone(),
                    })
                    .collect();
                Ok((text + "\n", warnings))
            }
            Err(e) => Err(invalid(&e, prefix)),
        }
    }

    /// Copies the shipped robot that `document`'s `robot.urdf` names (`../robots/<file>`) into
    /// `user/robots/`, with its joint-limits file, unless a file of that name is there.
    pub(super) fn provide_robot(&self, user: &Path, document: &Value) {
        let Some(file) = document["robot"]["urdf"]
            .as_str()
            .and_then(|u| u.strip_prefix("../robots/"))
            .filter(|f| !f.contains('/') && !f.contains('\\') && f.ends_with(".urdf"))
        else {
            return;
        };
        let shipped = self.shipped.join("robots");
        let target = user.join("robots");
        if target.join(file).exists() || !shipped.join(file).is_file() {
            return;
        }
        let stem = file.trim_end_matches(".urdf");
        let _ = std::fs::create_dir_all(&target);
        for f in [file.to_owned(), format!("{stem}.joint_limits.json")] {
            if shipped.join(&f).is_file()
                && !target.join(&f).exists()
                && let Ok(bytes) = std::fs::read(shipped.join(&f))
            {
                let _ = write_atomic(&target.join(&f), &bytes);
            }
        }
    }
}

/// A copied document's `robot.urdf`, relative to its old file, made to name the same robot the
/// way shipped worlds do when it is a shipped robot.
fn rebase_robot(document: &mut Value, from_file: &Path, shipped: &Path) {
    let Some(urdf) = document["robot"]["urdf"].as_str() else {
        return;
    };
    let dir = from_file.parent().unwrap_or(Path::new("."));
    let resolved = dir.join(urdf);
    let shipped_robots = shipped.join("robots");
    if let (Ok(a), Ok(b)) = (resolved.canonicalize(), shipped_robots.canonicalize())
        && a.parent() == Some(b.as_path())
        && let Some(name) = a.file_name().and_then(|n| n.to_str())
    {
        document["robot"]["urdf"] = Value::String(format!("../robots/{name}"));
    }
}

/// The loader's problems as one error: the first problem's path (after `prefix`) as the field,
/// every problem in the reason.
fn invalid(e: &WorldError, prefix: &str) -> WorldsError {
    let field = e
        .problems
        .first()
        .map(|p| format!("{prefix}{}", p.json_path))
        .unwrap_or_default();
    let reason = e
        .problems
        .iter()
        .map(|p| {
            if p.json_path.is_empty() {
                p.reason.clone()
            } else {
                format!("at `{prefix}{}`: {}", p.json_path, p.reason)
            }
        })
        .collect::<Vec<_>>()
        .join("; ");
    WorldsError::Invalid {
        field: field.trim_end_matches('.').to_owned(),
        reason,
    }
}

#[cfg(test)]
mod tests;
