//! The one rule library of a server: the hand-written rule files (`rules/handling/`) plus the
//! learned folder, loaded once and replaced atomically when rules are accepted, disabled,
//! enabled or deleted. Every new session and every running session (at its next action) uses
//! the current library; a session may run on a named subset of it (its *rule set*).
//!
//! On the wire a rule set is a list of names: a hand-written file (`rules/handling/pick.rules`),
//! the hand-written folder (`rules/handling`), or the learned folder, which is always called
//! `rules/learned` whatever folder the server keeps it in.
//!
//! Learned rules are written atomically (temporary file, fsync, rename, fsync of the folder);
//! every change is appended to the folder's journal `changes.log` (one JSON line, fsynced), so
//! what was taught, disabled or deleted, and when, stays on record (the library's own
//! `history.rules` keeps what each accept replaced, so that the last one can be undone).
//!
//! *Architecture invariant:* knows nothing of HTTP; the library changes only through
//! [`RuleLibrary::change`], under one lock, so two accepts never lose each other's rules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, RwLock};

use wismo_planning::{Library, Operator, Operators};

use crate::error::AppError;

pub use crate::rulebase::LEARNED;
/// The wire name of the hand-written folder.
pub const HANDWRITTEN: &str = "rules/handling";
/// The rule set teaching starts from: classification and model updates only, so every action
/// is the operator's — plus what was learned.
pub const TEACHING_RULES: &[&str] = &["rules/handling/classify.rules", LEARNED];

/// The library as it is at one moment; cheap to share.
#[derive(Clone, Debug)]
pub struct LibraryVersion {
    /// Bumped by every change.
    pub version: u64,
    /// The hand-written files: wire name (`rules/handling/pick.rules`) and text, sorted.
    pub handwritten: Vec<(String, String)>,
    /// The learned rules (disabled ones included; see [`Library`]).
    pub learned: Library,
    /// The declared operators: the shipped ones (`rules/operators/`), then those declared
    /// over REST (the learned folder's `operators/`). Every rule set has them all.
    pub operators: Operators,
    /// Hand-written rules switched off for this library (they stay in their files; no session
    /// loads them), kept in the learned folder's [`DISABLED_HANDWRITTEN`].
    pub disabled: BTreeSet<String>,
}

/// The learned folder's list of the hand-written rules switched off, one name per line.
pub const DISABLED_HANDWRITTEN: &str = "disabled-handwritten.txt";

/// Which parts of the library a session runs on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RuleSet {
    /// The names as given (or the default), for the wire.
    pub names: Vec<String>,
    /// The hand-written files it includes (wire names).
    pub files: Vec<String>,
    /// Whether the learned folder is included.
    pub learned: bool,
}

impl RuleSet {
    /// The hand-written sources of this set in `v`.
    pub fn base(&self, v: &LibraryVersion) -> Vec<(String, String)> {
        v.handwritten
            .iter()
            .filter(|(n, _)| self.files.contains(n))
            .map(|(n, t)| (n.clone(), without_rules(n, t, &v.disabled)))
            .collect()
    }

    /// The learned rules of this set in `v` (none when the folder is not included).
    pub fn learned(&self, v: &LibraryVersion) -> Library {
        if self.learned {
            v.learned.clone()
        } else {
            Library::new()
        }
    }
}

/// One change of the learned rules, as journalled.
#[derive(Clone, Debug)]
pub struct Change {
    /// What happened (`accepted`, `disabled`, `enabled`, `deleted`, `deleted_demonstration`,
    /// `undo_accept`).
    pub kind: String,
    /// Who (an operator, or `api`).
    pub by: String,
    /// The rules concerned.
    pub rules: Vec<String>,
    /// Extra detail (the demonstration).
    pub detail: Option<String>,
}

impl Change {
    /// A change of `kind` by `by` of `rules`.
    pub fn new(kind: &str, by: &str, rules: Vec<String>, detail: Option<String>) -> Change {
        Change {
            kind: kind.to_owned(),
            by: by.to_owned(),
            rules,
            detail,
        }
    }
}

/// Why a reload kept the old library: every problem, `file:line:col: …` each.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReloadError(pub Vec<String>);

/// The library's files as read: the hand-written files (wire name and text, sorted), the
/// declared operators, the learned rules.
type LibraryFiles = (Vec<(String, String)>, Operators, Library, BTreeSet<String>);

/// The library's files as they are on disk, or every problem found.
fn read_library(handwritten_dir: &Path, learned_dir: &Path) -> Result<LibraryFiles, Vec<String>> {
    let shipped_operators = handwritten_dir
        .parent()
        .unwrap_or(Path::new("."))
        .join("operators");
    let operators = crate::rulebase::load_operators(&shipped_operators, learned_dir)?;
    let files = crate::rulebase::rule_files(&[handwritten_dir.to_path_buf()])
        .map_err(|e| vec![e.to_string()])?;
    let mut handwritten = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f)
            .map_err(|e| vec![format!("cannot read {}: {e}", f.display())])?;
        let rel = f
            .strip_prefix(handwritten_dir)
            .map(|r| r.to_string_lossy().replace('\\', "/"))
            .unwrap_or_else(|_| f.display().to_string());
        handwritten.push((format!("{HANDWRITTEN}/{rel}"), text));
    }
    let sources: Vec<(&str, &str)> = handwritten
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = wismo_knowledge::load(&sources);
    if !loaded.diagnostics.is_empty() {
        return Err(loaded.diagnostics.iter().map(ToString::to_string).collect());
    }
    let learned = read_learned(learned_dir).map_err(|e| vec![e.to_string()])?;
    let disabled = read_disabled(learned_dir).map_err(|e| vec![e])?;
    Ok((handwritten, operators, learned, disabled))
}

/// The hand-written rules switched off, from the learned folder (missing: none).
fn read_disabled(learned_dir: &Path) -> Result<BTreeSet<String>, String> {
    let path = learned_dir.join(DISABLED_HANDWRITTEN);
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok(text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .map(str::to_owned)
            .collect()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(BTreeSet::new()),
        Err(e) => Err(format!("cannot read {}: {e}", path.display())),
    }
}

/// `text` of hand-written file `file` with the rules named in `off` commented out (each from
/// its `rule` line to the next top-level item), so that no loader loads them.
pub fn without_rules(file: &str, text: &str, off: &BTreeSet<String>) -> String {
    if off.is_empty() {
        return text.to_owned();
    }
    let (ast, _) = wismo_knowledge::parse(file, text);
    let starts: Vec<(u32, bool)> = ast
        .items
        .iter()
        .filter_map(|item| match item {
            wismo_knowledge::Item::Rule(r) => Some((r.name.span.line, off.contains(&r.name.text))),
            _ => None,
        })
        .collect();
    if !starts.iter().any(|(_, o)| *o) {
        return text.to_owned();
    }
    const ITEMS: [&str; 7] = [
        "rule", "template", "function", "facts", "class", "instance", "operator",
    ];
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::with_capacity(text.len() + 64);
    let mut skipping = false;
    for (i, line) in lines.iter().enumerate() {
        let no = i as u32 + 1;
        let first = line.split_whitespace().next().unwrap_or("");
        if let Some((_, off)) = starts.iter().find(|(l, _)| *l == no) {
            skipping = *off;
        } else if !line.starts_with(char::is_whitespace) && ITEMS.contains(&first) {
            skipping = false;
        }
        if skipping {
            out.push_str("# (switched off) ");
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The server's rule library.
pub struct RuleLibrary {
    handwritten_dir: PathBuf,
    learned_dir: PathBuf,
    current: RwLock<Arc<LibraryVersion>>,
    /// Held while a change is computed and written.
    writer: Mutex<()>,
}

impl RuleLibrary {
    /// Loads the hand-written files under `handwritten_dir`, the operator declarations in the
    /// `operators/` folder beside it (`rules/operators/`) and the learned folder (its rules,
    /// and the operators declared over REST in its `operators/`). Every problem (a parse error
    /// in any file, an operator declared twice) fails the load with `file:line:col`
    /// diagnostics.
    pub fn load(handwritten_dir: &Path, learned_dir: &Path) -> Result<RuleLibrary, AppError> {
        let (handwritten, operators, learned, disabled) =
            read_library(handwritten_dir, learned_dir)
                .map_err(|d| AppError::internal(format!("rule base: {}", d.join("; "))))?;
        Ok(RuleLibrary {
            handwritten_dir: handwritten_dir.to_path_buf(),
            learned_dir: learned_dir.to_path_buf(),
            current: RwLock::new(Arc::new(LibraryVersion {
                version: 1,
                handwritten,
                learned,
                operators,
                disabled,
            })),
            writer: Mutex::new(()),
        })
    }

    /// Reads every rule file again from disk — the hand-written files, the operator
    /// declarations and the learned folder — and, if all of them load, replaces the library
    /// at once (every new session, and every running one at its next action, uses it). If any
    /// does not, the library stays as it was and the answer is every problem as
    /// `file:line:col: …`. Returns the library and what changed (hand-written files by wire
    /// name, `rules/learned`, `rules/operators`); nothing changed leaves the version as it is.
    pub fn reload(&self) -> Result<(Arc<LibraryVersion>, Vec<String>), ReloadError> {
        let _writer = self.lock_writer();
        let (handwritten, operators, learned, disabled) =
            read_library(&self.handwritten_dir, &self.learned_dir).map_err(ReloadError)?;
        let now = self.current();
        let mut changed: Vec<String> = handwritten
            .iter()
            .filter(|f| !now.handwritten.contains(f))
            .chain(now.handwritten.iter().filter(|f| !handwritten.contains(f)))
            .map(|(n, _)| n.clone())
            .collect();
        if learned.files() != now.learned.files() {
            changed.push(LEARNED.to_owned());
        }
        if format!("{operators:?}") != format!("{:?}", now.operators) {
            changed.push("rules/operators".to_owned());
        }
        if disabled != now.disabled {
            changed.push(format!("{LEARNED}/{DISABLED_HANDWRITTEN}"));
        }
        changed.sort();
        changed.dedup();
        if changed.is_empty() {
            return Ok((now, changed));
        }
        let next = Arc::new(LibraryVersion {
            version: now.version + 1,
            handwritten,
            learned,
            operators,
            disabled,
        });
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = next.clone();
        Ok((next, changed))
    }

    /// Switches hand-written rule `name` off (`enabled` false) or on again for this library:
    /// the list in the learned folder written atomically and journalled
    /// (`disabled_handwritten`, `enabled_handwritten`), the library replaced. 404 for no
    /// hand-written rule of that name.
    pub fn set_handwritten_enabled(
        &self,
        name: &str,
        enabled: bool,
        by: &str,
    ) -> Result<Arc<LibraryVersion>, AppError> {
        let _writer = self.lock_writer();
        let now = self.current();
        if !Self::handwritten_rule_names(&now).contains_key(name) {
            return Err(AppError::NotFound(format!(
                "no rule `{name}` in the library"
            )));
        }
        let mut disabled = now.disabled.clone();
        if enabled {
            disabled.remove(name);
        } else {
            disabled.insert(name.to_owned());
        }
        let mut text = String::from(
            "# Hand-written rules switched off for this library (POST /api/rules/{name}/enable \
             switches one on again).\n",
        );
        for n in &disabled {
            text.push_str(n);
            text.push('\n');
        }
        std::fs::create_dir_all(&self.learned_dir).map_err(|e| {
            AppError::internal(format!("cannot create {}: {e}", self.learned_dir.display()))
        })?;
        crate::persist::write_atomically(
            &self.learned_dir.join(DISABLED_HANDWRITTEN),
            text.as_bytes(),
        )
        .map_err(AppError::Internal)?;
        let kind = if enabled {
            "enabled_handwritten"
        } else {
            "disabled_handwritten"
        };
        self.journal(&Change::new(kind, by, vec![name.to_owned()], None))?;
        let next = Arc::new(LibraryVersion {
            version: now.version + 1,
            handwritten: now.handwritten.clone(),
            learned: now.learned.clone(),
            operators: now.operators.clone(),
            disabled,
        });
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = next.clone();
        Ok(next)
    }

    /// The hand-written rule files' folder.
    pub fn handwritten_dir(&self) -> &Path {
        &self.handwritten_dir
    }

    /// The library now.
    pub fn current(&self) -> Arc<LibraryVersion> {
        self.current
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// The folder learned rules are kept in.
    pub fn learned_dir(&self) -> &Path {
        &self.learned_dir
    }

    /// The rule set named by `names` (`None`: the whole library). Unknown names are refused,
    /// naming the entry.
    pub fn rule_set(&self, names: Option<&[String]>) -> Result<RuleSet, AppError> {
        let v = self.current();
        let all: Vec<String> = v.handwritten.iter().map(|(n, _)| n.clone()).collect();
        let Some(names) = names else {
            return Ok(RuleSet {
                names: vec![HANDWRITTEN.to_owned(), LEARNED.to_owned()],
                files: all,
                learned: true,
            });
        };
        if names.is_empty() {
            return Err(AppError::BadField {
                field: "rules".into(),
                message: "at `rules`: the rule set is empty".into(),
            });
        }
        let mut files = Vec::new();
        let mut learned = false;
        for (i, n) in names.iter().enumerate() {
            let n = n.trim_end_matches('/');
            if n == LEARNED {
                learned = true;
            } else if n == HANDWRITTEN {
                files.extend(all.iter().cloned());
            } else if all.iter().any(|f| f == n) {
                files.push(n.to_owned());
            } else if all.iter().any(|f| in_folder(f, n)) {
                files.extend(all.iter().filter(|f| in_folder(f, n)).cloned());
            } else {
                return Err(AppError::BadField {
                    field: format!("rules[{i}]"),
                    message: format!(
                        "at `rules[{i}]`: no rule file or folder `{n}` (the library has {}, \
                         {HANDWRITTEN} and {LEARNED})",
                        all.join(", ")
                    ),
                });
            }
        }
        files.sort();
        files.dedup();
        Ok(RuleSet {
            names: names.to_vec(),
            files,
            learned,
        })
    }

    /// Changes the learned rules: `f` gets the current learned library and returns the new one
    /// with what it did (or refuses). The new rules are written atomically and journalled before
    /// the library is replaced; the whole change holds the library's write lock, so concurrent
    /// changes are applied one after the other on each other's results.
    pub fn change<T>(
        &self,
        f: impl FnOnce(&Library) -> Result<(Library, Change, T), AppError>,
    ) -> Result<(Arc<LibraryVersion>, T), AppError> {
        let _writer = self.lock_writer();
        let now = self.current();
        let (learned, change, out) = f(&now.learned)?;
        crate::persist::save_learned(&self.learned_dir, &learned.files())?;
        self.journal(&change)?;
        let next = Arc::new(LibraryVersion {
            version: now.version + 1,
            handwritten: now.handwritten.clone(),
            learned,
            operators: now.operators.clone(),
            disabled: now.disabled.clone(),
        });
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = next.clone();
        Ok((next, out))
    }

    /// Declares a new operator from the text of one `operator` declaration (nothing else):
    /// checked as a rule file is (diagnostics as `text:line:col: error: …`, 400), its name new
    /// (409 naming where it is declared), then saved atomically as the learned folder's
    /// `operators/<name>.rules`, journalled (`declared_operator`), and in the library at once,
    /// so the next plan may use it.
    pub fn declare_operator(
        &self,
        text: &str,
        by: &str,
    ) -> Result<(Arc<LibraryVersion>, Operator), AppError> {
        let loaded = wismo_knowledge::load(&[("text", text)]);
        if !loaded.diagnostics.is_empty() {
            let lines: Vec<String> = loaded.diagnostics.iter().map(ToString::to_string).collect();
            let mut detail = serde_json::Map::new();
            detail.insert("field".into(), "text".into());
            detail.insert("diagnostics".into(), lines.clone().into());
            return Err(AppError::BadRequestWith {
                message: format!("at `text`: {}", lines.join("; ")),
                detail,
            });
        }
        let (ast, _) = wismo_knowledge::parse("text", text);
        let declared = loaded.rules.operators();
        let [op] = declared else {
            return Err(AppError::BadField {
                field: "text".into(),
                message: format!(
                    "at `text`: expected exactly one `operator` declaration, found {}",
                    declared.len()
                ),
            });
        };
        if ast.items.len() != 1 {
            return Err(AppError::BadField {
                field: "text".into(),
                message: "at `text`: expected the `operator` declaration alone, found other \
                          items beside it (rules belong to the rule files)"
                    .into(),
            });
        }
        let _writer = self.lock_writer();
        let now = self.current();
        let file = format!(
            "{LEARNED}/{}/{}.rules",
            crate::rulebase::DECLARED_OPERATORS,
            op.name
        );
        // The file holds the canonical declaration alone, so it starts at its first line.
        let mut op = op.clone();
        op.origin = format!("{file}:1");
        let operators = now
            .operators
            .with(std::slice::from_ref(&op))
            .map_err(|e| AppError::Conflict(format!("{e}: choose another name")))?;
        let path = self
            .learned_dir
            .join(crate::rulebase::DECLARED_OPERATORS)
            .join(format!("{}.rules", op.name));
        crate::persist::write_atomically(&path, op.text.as_bytes())?;
        self.journal(&Change::new(
            "declared_operator",
            by,
            Vec::new(),
            Some(op.name.clone()),
        ))?;
        let next = Arc::new(LibraryVersion {
            version: now.version + 1,
            handwritten: now.handwritten.clone(),
            learned: now.learned.clone(),
            operators,
            disabled: now.disabled.clone(),
        });
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = next.clone();
        Ok((next, op))
    }

    fn lock_writer(&self) -> MutexGuard<'_, ()> {
        // The guard protects no data of its own: a panic while holding it leaves nothing
        // half-done that the next writer could see.
        self.writer.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Appends one change to the learned folder's journal (fsynced).
    fn journal(&self, change: &Change) -> Result<(), AppError> {
        let line = serde_json::json!({
            "at": crate::session_id::utc_now_text(),
            "change": change.kind,
            "by": change.by,
            "rules": change.rules,
            "detail": change.detail,
        });
        crate::persist::append_line(&self.learned_dir.join("changes.log"), &line.to_string())
            .map_err(AppError::Internal)
    }

    /// Changes the text of learned rule `name` to `text` (one rule, the same name), checked
    /// first as an accept is: it must parse (`file:line:col` diagnostics, 400), the library
    /// with it must load, and the review's checks against every other rule in force
    /// (`world` gives the class hierarchy) must find no conflict with another learned rule
    /// (409 with the findings: both rules' texts). With `check_only` nothing is saved. Returns the library (after the edit,
    /// if saved) and the review's findings (redundancy, subsumption, … are reported, not
    /// refused).
    pub fn edit_learned(
        &self,
        name: &str,
        text: &str,
        world: &wismo_robot::World,
        check_only: bool,
        by: &str,
    ) -> Result<(Arc<LibraryVersion>, Vec<wismo_planning::Finding>), AppError> {
        let file = format!("{LEARNED}/{name}");
        let diagnostics = |d: Vec<String>| {
            let mut detail = serde_json::Map::new();
            detail.insert(
                "diagnostics".into(),
                serde_json::Value::Array(
                    d.iter().cloned().map(serde_json::Value::String).collect(),
                ),
            );
            AppError::BadRequestWith {
                message: format!("the rule does not load: {}", d.join("; ")),
                detail,
            }
        };
        let (ast, diags) = wismo_knowledge::parse(&file, text);
        if !diags.is_empty() {
            return Err(diagnostics(diags.iter().map(ToString::to_string).collect()));
        }
        let mut rules = ast.items.into_iter().filter_map(|i| match i {
            wismo_knowledge::Item::Rule(r) => Some(r),
            _ => None,
        });
        let (Some(decl), None) = (rules.next(), rules.next()) else {
            return Err(AppError::BadField {
                field: "text".into(),
                message: "the text must be exactly one rule (and nothing else)".into(),
            });
        };
        let _writer = self.lock_writer();
        let now = self.current();
        let mut next = now.learned.clone();
        let change = next.edit(name, decl.clone()).map_err(|e| match e {
            e @ wismo_planning::LibraryError::UnknownRule(_) => AppError::NotFound(e.to_string()),
            e => AppError::BadField {
                field: "text".into(),
                message: e.to_string(),
            },
        })?;
        // The whole library with the edit must load (functions, templates, kinds).
        let learned_text = next.to_text();
        let mut sources: Vec<(&str, &str)> = now
            .handwritten
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        sources.push((LEARNED, learned_text.as_str()));
        let loaded = wismo_knowledge::load(&sources);
        if !loaded.diagnostics.is_empty() {
            return Err(diagnostics(
                loaded.diagnostics.iter().map(ToString::to_string).collect(),
            ));
        }
        // The review's checks against every other rule in force.
        let hand: Vec<wismo_knowledge::RuleDecl> = now
            .handwritten
            .iter()
            .flat_map(|(f, t)| wismo_knowledge::parse(f, t).0.items)
            .filter_map(|i| match i {
                wismo_knowledge::Item::Rule(r) if !now.disabled.contains(&r.name.text) => Some(r),
                _ => None,
            })
            .collect();
        let mut existing: Vec<wismo_planning::Existing<'_>> = hand
            .iter()
            .map(|decl| wismo_planning::Existing {
                decl,
                learned: false,
            })
            .collect();
        existing.extend(
            now.learned
                .enabled_rules()
                .filter(|r| r.name() != name)
                .map(|r| wismo_planning::Existing {
                    decl: &r.decl,
                    learned: true,
                }),
        );
        let is_subclass = |c: &str, a: &str| world.ancestors(c).contains(&a);
        let findings = wismo_planning::check_rules(&[&decl], &existing, &is_subclass, &|_, _| None);
        let conflicts: Vec<&wismo_planning::Finding> = findings
            .iter()
            // A learned rule outranks a hand-written one (its tier): only another learned rule
            // can stand in its way, as at an accept.
            .filter(|f| f.kind == wismo_planning::FindingKind::Conflict && f.existing_learned)
            .collect();
        if !conflicts.is_empty() {
            let mut detail = serde_json::Map::new();
            detail.insert(
                "conflicts".into(),
                serde_json::Value::Array(
                    conflicts
                        .iter()
                        .filter_map(|f| {
                            serde_json::to_value(crate::wire::FindingDto::from_finding(f)).ok()
                        })
                        .collect(),
                ),
            );
            return Err(AppError::ConflictWith {
                message: format!(
                    "`{name}` as edited conflicts with {}: the same situation, another action",
                    conflicts
                        .iter()
                        .map(|f| format!("`{}`", f.existing_rule))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                detail,
            });
        }
        if check_only {
            return Ok((now, findings));
        }
        crate::persist::save_learned(&self.learned_dir, &next.files())?;
        self.journal(&Change::new(
            "edited",
            by,
            change.changed(),
            Some(change.describe()),
        ))?;
        let version = Arc::new(LibraryVersion {
            version: now.version + 1,
            handwritten: now.handwritten.clone(),
            learned: next,
            operators: now.operators.clone(),
            disabled: now.disabled.clone(),
        });
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = version.clone();
        Ok((version, findings))
    }

    /// The hand-written rule names with the file they are in (for the rules page).
    pub fn handwritten_rule_names(v: &LibraryVersion) -> BTreeMap<String, String> {
        let mut out = BTreeMap::new();
        for (file, text) in &v.handwritten {
            let (ast, _) = wismo_knowledge::parse(file, text);
            for item in ast.items {
                if let wismo_knowledge::Item::Rule(r) = item {
                    out.insert(r.name.text.clone(), file.clone());
                }
            }
        }
        out
    }
}

/// Whether the library file `file` lies under the folder named `folder`.
fn in_folder(file: &str, folder: &str) -> bool {
    file.strip_prefix(folder)
        .is_some_and(|rest| rest.starts_with('/'))
}

/// Reads the learned folder (missing: empty).
pub fn read_learned(dir: &Path) -> Result<Library, AppError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(Library::new());
    };
    let mut texts = Vec::new();
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .collect();
    paths.sort();
    for p in paths {
        let text = std::fs::read_to_string(&p)
            .map_err(|e| AppError::internal(format!("cannot read {}: {e}", p.display())))?;
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        texts.push((name, text));
    }
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    Library::parse(&sources)
        .map_err(|e| AppError::internal(format!("learned rules in {}: {e}", dir.display())))
}

/// Reloads `library` ([`RuleLibrary::reload`]) whenever a file under its folders (hand-written,
/// operators, learned) changes, checked every `period` on a thread of its own (a poll of the
/// files' sizes and modification times: it works on every platform). A reload that fails is
/// logged with its diagnostics and the old library kept; the thread ends with the library.
pub fn watch(library: &Arc<RuleLibrary>, period: std::time::Duration) {
    let weak = Arc::downgrade(library);
    let dirs = [
        library.handwritten_dir.clone(),
        library
            .handwritten_dir
            .parent()
            .unwrap_or(Path::new("."))
            .join("operators"),
        library.learned_dir.clone(),
    ];
    let started = std::thread::Builder::new()
        .name("rule-watcher".into())
        .spawn(move || {
            let mut seen = stamp(&dirs);
            loop {
                std::thread::sleep(period);
                let Some(library) = weak.upgrade() else {
                    return;
                };
                let now = stamp(&dirs);
                if now == seen {
                    continue;
                }
                seen = now;
                match library.reload() {
                    Ok((v, changed)) if !changed.is_empty() => tracing::info!(
                        "rule files changed on disk: library version {} ({})",
                        v.version,
                        changed.join(", ")
                    ),
                    Ok(_) => {}
                    Err(ReloadError(d)) => tracing::warn!(
                        "rule files changed on disk but do not load; the library is as it was: {}",
                        d.join("; ")
                    ),
                }
            }
        });
    if let Err(e) = started {
        tracing::warn!("no watcher for the rule files (reload with POST /api/rules/reload): {e}");
    }
}

/// Every file under `dirs` with its size and modification time, sorted: what the watcher
/// compares.
fn stamp(dirs: &[PathBuf]) -> Vec<(PathBuf, u64, Option<std::time::SystemTime>)> {
    let mut out = Vec::new();
    let mut todo: Vec<PathBuf> = dirs.to_vec();
    while let Some(d) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            match e.metadata() {
                Ok(m) if m.is_dir() => todo.push(path),
                Ok(m) => out.push((path, m.len(), m.modified().ok())),
                Err(_) => {}
            }
        }
    }
    out.sort();
    out
}
