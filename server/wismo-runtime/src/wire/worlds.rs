//! The worlds store on the wire: the list, one world's document, its change log, a new world.

use serde::{Deserialize, Serialize};

use crate::worlds::{StoredWorld, WorldChange, WorldSource};

/// `GET /api/worlds`.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldsDto {
    /// The world the server runs by default (`--world`): what the routes without `"world"`
    /// use.
    pub default: String,
    /// The folder of the user's worlds (`--worlds`), if the server has one.
    pub user_folder: Option<String>,
    /// The shipped robots an empty cell can start from (URDF file names).
    pub robots: Vec<String>,
    /// Every world: shipped first, each sorted by name.
    pub worlds: Vec<WorldSummaryDto>,
}

/// One world of the list.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldSummaryDto {
    /// Its name.
    pub name: String,
    /// `shipped` (read-only) or `user`.
    pub source: String,
    /// Whether it can be changed (the user's).
    pub writable: bool,
    /// Its description.
    pub description: String,
    /// Its robot's URDF file name.
    pub robot: String,
    /// How many objects it has.
    pub objects: usize,
    /// Changes made through the store.
    pub changes: u64,
}

impl WorldSummaryDto {
    /// The summary of a stored world.
    pub fn from_stored(w: &StoredWorld) -> WorldSummaryDto {
        let d = &w.document;
        WorldSummaryDto {
            name: w.name.clone(),
            source: source_name(w.source).to_owned(),
            writable: w.source == WorldSource::User,
            description: d["description"].as_str().unwrap_or_default().to_owned(),
            robot: d["robot"]["urdf"]
                .as_str()
                .and_then(|u| u.rsplit('/').next())
                .unwrap_or_default()
                .to_owned(),
            objects: d["objects"].as_array().map_or(0, Vec::len),
            changes: w.changes,
        }
    }
}

fn source_name(s: WorldSource) -> &'static str {
    match s {
        WorldSource::Shipped => "shipped",
        WorldSource::User => "user",
    }
}

/// One world with its whole document (`GET`, `PUT /api/worlds/{name}` and every edit).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldDocumentDto {
    /// Its name.
    pub name: String,
    /// `shipped` (read-only) or `user`.
    pub source: String,
    /// Whether it can be changed.
    pub writable: bool,
    /// Changes made through the store (the number of the last).
    pub changes: u64,
    /// Who controls its editing (`POST /api/worlds/{name}/control`), if anyone: only they
    /// change it then.
    pub editor: Option<String>,
    /// The document, as `world.json` holds it.
    #[schema(value_type = Object)]
    pub document: serde_json::Value,
    /// What the world loader accepted with a warning at this change (create, replace, an edit,
    /// undo): a typed position or slot out of the arm's reach, an open mesh hulled, degenerate
    /// triangles dropped. Empty on a read and on control changes, which do not run the loader.
    pub warnings: Vec<WorldWarningDto>,
}

/// One warning of the world loader.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldWarningDto {
    /// Where, as the JSON path of the document (`objects[3].positions.pre`).
    pub field: String,
    /// What the author should know, naming the object and why.
    pub message: String,
}

impl WorldDocumentDto {
    /// The wire form of a stored world, `editor` controlling it.
    pub fn from_stored(w: StoredWorld, editor: Option<String>) -> WorldDocumentDto {
        WorldDocumentDto {
            editor,
            source: source_name(w.source).to_owned(),
            writable: w.source == WorldSource::User,
            name: w.name,
            changes: w.changes,
            document: w.document,
            warnings: w
                .warnings
                .into_iter()
                .map(|p| WorldWarningDto {
                    field: p.json_path,
                    message: p.reason,
                })
                .collect(),
        }
    }
}

/// `POST /api/worlds`: a name and exactly one of `document`, `from`, `robot`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateWorldDto {
    /// The new world's name (1–64 of `a-z`, `0-9`, `_`, `-`).
    pub name: String,
    /// A whole world document (its `name` is replaced by `name`). A `robot.urdf` of
    /// `../robots/<file>` names a shipped robot.
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub document: Option<serde_json::Value>,
    /// Copy this world (shipped or the user's).
    #[serde(default)]
    pub from: Option<String>,
    /// An empty cell for this shipped robot (`manutec_r3` or `manutec_r3.urdf`).
    #[serde(default)]
    pub robot: Option<String>,
}

/// `GET /api/worlds/{name}/parts/{file}`: how the latest upload of a CAD part goes (the
/// import runs while its `PUT` waits; poll this meanwhile for its progress).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PartUploadDto {
    /// The part's path as a document names it (`parts/<file>`).
    pub file: String,
    /// `processing`, `stored` or `refused`.
    pub state: &'static str,
    /// What the import does now, in words (`reading`, `checking the surface`, `covering the
    /// solid`, `done`).
    pub stage: String,
    /// How much of the import is done, 0 to 1.
    pub fraction: f64,
    /// The file's size, bytes.
    pub bytes: usize,
    /// Its triangles once read (`null` for a part stored by an earlier server).
    pub triangles: Option<usize>,
    /// What was accepted with a warning.
    pub warnings: Vec<String>,
    /// Why it was refused.
    pub error: Option<String>,
}

impl PartUploadDto {
    /// The wire form of upload `u` of `file`.
    pub fn from_upload(file: &str, u: crate::worlds::PartUpload) -> PartUploadDto {
        PartUploadDto {
            file: format!("parts/{file}"),
            state: u.state,
            stage: u.stage,
            fraction: u.fraction,
            bytes: u.bytes,
            triangles: u.triangles,
            warnings: u.warnings,
            error: u.error,
        }
    }
}

/// `GET /api/worlds/{name}/history`.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldHistoryDto {
    /// The world.
    pub name: String,
    /// Every change, oldest first.
    pub changes: Vec<WorldChangeDto>,
}

/// One change of a user's world.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct WorldChangeDto {
    /// Its number (1 = the world's creation).
    pub seq: u64,
    /// When, seconds since the Unix epoch.
    pub unix_time_s: u64,
    /// What changed, in words.
    pub change: String,
    /// Whether `POST /api/worlds/{name}/undo` can still undo it (the last 20 changes).
    pub undoable: bool,
}

impl From<WorldChange> for WorldChangeDto {
    fn from(c: WorldChange) -> WorldChangeDto {
        WorldChangeDto {
            seq: c.seq,
            unix_time_s: c.unix_time_s,
            change: c.change,
            undoable: c.undoable,
        }
    }
}

/// `?operator=` of a change of a world: who makes it (required while someone controls the
/// world's editing; then it must be them).
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct EditorQuery {
    /// The operator (1–64 letters, digits, `_`, `-`).
    pub operator: Option<String>,
}

/// `?world=` of `GET /api/world`.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct WorldQuery {
    /// A world of `GET /api/worlds` (default the server's).
    pub world: Option<String>,
}

/// `PUT /api/worlds/{name}/parts/{file}`: the stored part.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StoredPartDto {
    /// Its path as a document names it (`parts/<file>`).
    pub file: String,
    /// Its triangles after welding and dropping degenerate ones.
    pub triangles: usize,
    /// What was accepted with a warning (an open surface hulled, degenerate triangles dropped).
    pub warnings: Vec<String>,
}
