//! The learned rule library: rules the recorder generated and the operator accepted, each with
//! its provenance, printed as rule files (`rules/learned/<operator>.rules`) that load like any
//! other and parse back to the same rules.
//!
//! Provenance is kept in `# provenance:` comment lines directly above each rule; the library
//! reader attaches them to the rule that follows, so the files stay valid rule files.
//!
//! Management: a rule can be disabled (it stays in its file, commented out line by line under a
//! `# disabled` line, so that no loader loads it, and is enabled again from there), deleted,
//! a whole demonstration deleted (its rules, and its provenance from rules other demonstrations
//! also support), and the last accept undone. Each change is a [`LibraryChange`] value (with
//! every rule it removed, provenance included) for the caller to journal. The accepts are kept
//! in `history.rules` (comments only), with the rules each accept removed, so that undoing the
//! last one restores them. The files are a function of the library: the same library gives the
//! same files, byte for byte.

use std::collections::BTreeMap;

use wismo_knowledge::{Condition, Item, Literal, RuleDecl, Term, parse};

use crate::text::rule_text;

/// Where a learned rule came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Provenance {
    /// The demonstration (`<session>/op<index>`).
    pub demonstration: String,
    /// The operation shown, `put, probe_1, freezer`.
    pub operation: String,
    /// The step of the demonstration (1-based).
    pub step: usize,
    /// Who taught it.
    pub operator: String,
    /// When it was accepted (as the caller stamps it).
    pub at: String,
}

impl Provenance {
    fn line(&self) -> String {
        format!(
            "# provenance: demonstration={} step={} operator={} at={} operation=\"{}\"",
            self.demonstration, self.step, self.operator, self.at, self.operation
        )
    }

    fn parse_line(line: &str) -> Option<Provenance> {
        let rest = line.strip_prefix("# provenance:")?.trim();
        let (head, operation) = rest.split_once("operation=\"")?;
        let operation = operation.strip_suffix('"')?.to_owned();
        let mut p = Provenance {
            demonstration: String::new(),
            operation,
            step: 0,
            operator: String::new(),
            at: String::new(),
        };
        for kv in head.split_whitespace() {
            let (k, v) = kv.split_once('=')?;
            match k {
                "demonstration" => p.demonstration = v.to_owned(),
                "step" => p.step = v.parse().ok()?,
                "operator" => p.operator = v.to_owned(),
                "at" => p.at = v.to_owned(),
                _ => return None,
            }
        }
        Some(p)
    }
}

/// A learned rule with where it came from (several demonstrations when equivalent rules were
/// merged).
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedRule {
    /// The rule, in canonical (printed and parsed back) form.
    pub decl: RuleDecl,
    /// Its provenance, oldest first.
    pub provenance: Vec<Provenance>,
    /// Whether sessions load it (a disabled rule stays in the library and its files).
    pub enabled: bool,
}

impl LearnedRule {
    /// A rule from one demonstration.
    pub fn new(decl: RuleDecl, provenance: Provenance) -> LearnedRule {
        LearnedRule {
            decl,
            provenance: vec![provenance],
            enabled: true,
        }
    }

    /// The rule's name.
    pub fn name(&self) -> &str {
        &self.decl.name.text
    }

    /// The rule as text.
    pub fn text(&self) -> String {
        rule_text(&self.decl)
    }

    /// The operator word the rule is for (`put`), if its operation condition names one.
    pub fn operator(&self) -> Option<&str> {
        self.decl.conditions.iter().find_map(|c| match c {
            Condition::Operation {
                terms: [Term::Lit(Literal::Sym(s), _), ..],
                ..
            } => Some(s.as_str()),
            _ => None,
        })
    }
}

/// The substrategy of a rule name: everything before the first all-digit segment.
pub fn substrategy_of(rule: &str) -> String {
    let parts: Vec<&str> = rule.split('_').collect();
    let end = parts
        .iter()
        .position(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()))
        .unwrap_or(parts.len());
    parts[..end].join("_")
}

/// A problem reading a learned rule file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LibraryError {
    /// The file does not parse.
    #[error("{file}:{line}:{col}: expected {expected}, found {found}")]
    Parse {
        /// File.
        file: String,
        /// Line.
        line: u32,
        /// Column.
        col: u32,
        /// Expected.
        expected: String,
        /// Found.
        found: String,
    },
    /// A learned file holds something other than rules.
    #[error("{file}: learned rule files hold rules only")]
    NotARule {
        /// File.
        file: String,
    },
    /// Two rules of the same name.
    #[error("{file}: rule `{rule}` defined twice")]
    Duplicate {
        /// File.
        file: String,
        /// Rule.
        rule: String,
    },
    /// An edit would rename the rule.
    #[error("the edited text names rule `{to}`, not `{rule}`: an edit keeps the rule's name")]
    Renamed {
        /// The rule edited.
        rule: String,
        /// The name the text gives.
        to: String,
    },
    /// No learned rule of that name.
    #[error("no learned rule `{0}`")]
    UnknownRule(String),
    /// No learned rule comes from that demonstration.
    #[error("no learned rule comes from demonstration `{0}`")]
    UnknownDemonstration(String),
    /// Nothing was accepted (or every accept is undone already).
    #[error("no accept to undo")]
    NothingAccepted,
    /// The history file is malformed.
    #[error("{file}:{line}: {reason}")]
    History {
        /// File.
        file: String,
        /// 1-based line.
        line: usize,
        /// Why.
        reason: String,
    },
}

/// One accept of a demonstration's rules, as the library remembers it to undo it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AcceptEntry {
    /// The demonstration accepted.
    pub demonstration: String,
    /// Who accepted.
    pub operator: String,
    /// When (the caller's stamp).
    pub at: String,
    /// Rules the accept added.
    pub installed: Vec<String>,
    /// Rules that already existed and got the demonstration's provenance.
    pub extended: Vec<String>,
    /// Rules the accept removed or replaced (subsumed, replaced on conflict, merged), as they
    /// were.
    pub removed: Vec<LearnedRule>,
}

/// A change of the library, for the caller's journal: what changed, with every rule removed in
/// full (provenance included).
#[derive(Clone, Debug, PartialEq)]
pub enum LibraryChange {
    /// A rule was disabled: no session loads it.
    Disabled {
        /// The rule.
        rule: String,
    },
    /// A disabled rule was enabled again.
    Enabled {
        /// The rule.
        rule: String,
    },
    /// A rule's text was changed (its name and provenance kept).
    Edited {
        /// The rule as it was.
        before: LearnedRule,
    },
    /// A rule was deleted.
    Deleted {
        /// The rule as it was.
        rule: LearnedRule,
    },
    /// A demonstration was deleted: the rules only it supported, and its provenance from the
    /// others.
    DemonstrationDeleted {
        /// The demonstration.
        demonstration: String,
        /// Rules deleted, as they were.
        deleted: Vec<LearnedRule>,
        /// Rules kept (other demonstrations support them) without its provenance.
        trimmed: Vec<String>,
    },
    /// The last accept was undone.
    AcceptUndone {
        /// The accept.
        accept: AcceptEntry,
        /// Rules it had added, deleted now, as they were.
        deleted: Vec<LearnedRule>,
        /// Rules it had removed, restored.
        restored: Vec<String>,
    },
}

impl LibraryChange {
    /// The names of the rules the change touched, sorted.
    pub fn changed(&self) -> Vec<String> {
        let mut out: Vec<String> = match self {
            LibraryChange::Disabled { rule } | LibraryChange::Enabled { rule } => {
                vec![rule.clone()]
            }
            LibraryChange::Deleted { rule } | LibraryChange::Edited { before: rule } => {
                vec![rule.name().to_owned()]
            }
            LibraryChange::DemonstrationDeleted {
                deleted, trimmed, ..
            } => deleted
                .iter()
                .map(|r| r.name().to_owned())
                .chain(trimmed.iter().cloned())
                .collect(),
            LibraryChange::AcceptUndone {
                accept,
                deleted,
                restored,
            } => deleted
                .iter()
                .map(|r| r.name().to_owned())
                .chain(restored.iter().cloned())
                .chain(accept.extended.iter().cloned())
                .collect(),
        };
        out.sort();
        out.dedup();
        out
    }

    /// The change in words, for a journal.
    pub fn describe(&self) -> String {
        match self {
            LibraryChange::Disabled { rule } => format!("disabled `{rule}`"),
            LibraryChange::Enabled { rule } => format!("enabled `{rule}`"),
            LibraryChange::Deleted { rule } => format!("deleted `{}`", rule.name()),
            LibraryChange::Edited { before } => format!(
                "edited `{}` (it was: {})",
                before.name(),
                before.text().trim_end()
            ),
            LibraryChange::DemonstrationDeleted {
                demonstration,
                deleted,
                trimmed,
            } => format!(
                "deleted demonstration `{demonstration}`: {} rules deleted, {} kept for other \
                 demonstrations",
                deleted.len(),
                trimmed.len()
            ),
            LibraryChange::AcceptUndone {
                accept, restored, ..
            } => format!(
                "undid the accept of `{}` by {}: {} rules removed, {} restored",
                accept.demonstration,
                accept.operator,
                accept.installed.len(),
                restored.len()
            ),
        }
    }
}

/// The learned rules, in acceptance order, and the accepts that made them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Library {
    rules: Vec<LearnedRule>,
    accepts: Vec<AcceptEntry>,
}

/// The file holding the accepts (comments only).
pub const HISTORY_FILE: &str = "history.rules";

/// Prefix of the lines of a rule kept out of loading (disabled, or removed by an accept).
const KEPT: &str = "#| ";

impl Library {
    /// An empty library.
    pub fn new() -> Library {
        Library::default()
    }

    /// The rules, in acceptance order.
    pub fn rules(&self) -> &[LearnedRule] {
        &self.rules
    }

    /// Number of rules.
    pub fn len(&self) -> usize {
        self.rules.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// The rule of that name.
    pub fn get(&self, name: &str) -> Option<&LearnedRule> {
        self.rules.iter().find(|r| r.name() == name)
    }

    pub(crate) fn get_mut(&mut self, name: &str) -> Option<&mut LearnedRule> {
        self.rules.iter_mut().find(|r| r.name() == name)
    }

    pub(crate) fn push(&mut self, rule: LearnedRule) {
        self.rules.push(rule);
    }

    pub(crate) fn remove(&mut self, name: &str) -> Option<LearnedRule> {
        let i = self.rules.iter().position(|r| r.name() == name)?;
        Some(self.rules.remove(i))
    }

    /// The rules for which `keep` holds, in the same order, with their provenance (and the
    /// accept history).
    pub fn filtered(&self, keep: impl Fn(&LearnedRule) -> bool) -> Library {
        self.filtered_inner(keep)
    }

    /// Adds the rules of `other` this library does not have (by name), in `other`'s order,
    /// with their provenance.
    pub fn adopt_missing(&mut self, other: &Library) {
        for r in other.rules() {
            if self.get(r.name()).is_none() {
                self.push(r.clone());
            }
        }
    }

    fn filtered_inner(&self, keep: impl Fn(&LearnedRule) -> bool) -> Library {
        Library {
            rules: self.rules.iter().filter(|r| keep(r)).cloned().collect(),
            accepts: self.accepts.clone(),
        }
    }

    /// The enabled rules (what sessions load), in acceptance order.
    pub fn enabled_rules(&self) -> impl Iterator<Item = &LearnedRule> {
        self.rules.iter().filter(|r| r.enabled)
    }

    /// The accepts, oldest first.
    pub fn accepts(&self) -> &[AcceptEntry] {
        &self.accepts
    }

    /// The demonstrations the rules come from, sorted.
    pub fn demonstrations(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .rules
            .iter()
            .flat_map(|r| r.provenance.iter().map(|p| p.demonstration.clone()))
            .collect();
        out.sort();
        out.dedup();
        out
    }

    /// Remembers an accept: the library before it and the rules it installed (the rest is
    /// found by comparing).
    pub(crate) fn record_accept(
        &mut self,
        before: &Library,
        demonstration: &str,
        operator: &str,
        at: &str,
        installed: &[String],
    ) {
        let mut removed = Vec::new();
        let mut extended = Vec::new();
        for old in &before.rules {
            match self.get(old.name()) {
                Some(new) if new.decl == old.decl && !installed.iter().any(|n| n == old.name()) => {
                    if new.provenance != old.provenance {
                        extended.push(old.name().to_owned());
                    }
                }
                _ => removed.push(old.clone()),
            }
        }
        self.accepts.push(AcceptEntry {
            demonstration: demonstration.to_owned(),
            operator: operator.to_owned(),
            at: at.to_owned(),
            installed: installed.to_vec(),
            extended,
            removed,
        });
    }

    fn rule_mut(&mut self, name: &str) -> Result<&mut LearnedRule, LibraryError> {
        self.get_mut(name)
            .ok_or_else(|| LibraryError::UnknownRule(name.to_owned()))
    }

    /// Disables a rule: it stays (commented out in its file) but no session loads it.
    pub fn disable(&mut self, name: &str) -> Result<LibraryChange, LibraryError> {
        self.rule_mut(name)?.enabled = false;
        Ok(LibraryChange::Disabled {
            rule: name.to_owned(),
        })
    }

    /// Enables a disabled rule again.
    pub fn enable(&mut self, name: &str) -> Result<LibraryChange, LibraryError> {
        self.rule_mut(name)?.enabled = true;
        Ok(LibraryChange::Enabled {
            rule: name.to_owned(),
        })
    }

    /// Replaces the text of rule `name` by `decl` (which must keep the name), in canonical
    /// form; its provenance and whether it is enabled stay.
    pub fn edit(&mut self, name: &str, decl: RuleDecl) -> Result<LibraryChange, LibraryError> {
        if decl.name.text != name {
            return Err(LibraryError::Renamed {
                rule: name.to_owned(),
                to: decl.name.text.clone(),
            });
        }
        let rule = self.rule_mut(name)?;
        let before = rule.clone();
        rule.decl = decl;
        Ok(LibraryChange::Edited { before })
    }

    /// Deletes a rule.
    pub fn delete(&mut self, name: &str) -> Result<LibraryChange, LibraryError> {
        let rule = self
            .remove(name)
            .ok_or_else(|| LibraryError::UnknownRule(name.to_owned()))?;
        Ok(LibraryChange::Deleted { rule })
    }

    /// Deletes a demonstration: every rule only it supports, and its provenance from the rules
    /// that other demonstrations support too.
    pub fn delete_demonstration(
        &mut self,
        demonstration: &str,
    ) -> Result<LibraryChange, LibraryError> {
        let ours = |p: &Provenance| p.demonstration == demonstration;
        if !self.rules.iter().any(|r| r.provenance.iter().any(ours)) {
            return Err(LibraryError::UnknownDemonstration(demonstration.to_owned()));
        }
        let mut deleted = Vec::new();
        let mut trimmed = Vec::new();
        let mut kept = Vec::new();
        for mut r in std::mem::take(&mut self.rules) {
            if !r.provenance.iter().any(ours) {
                kept.push(r);
            } else if r.provenance.iter().all(ours) {
                deleted.push(r);
            } else {
                r.provenance.retain(|p| !ours(p));
                trimmed.push(r.name().to_owned());
                kept.push(r);
            }
        }
        self.rules = kept;
        Ok(LibraryChange::DemonstrationDeleted {
            demonstration: demonstration.to_owned(),
            deleted,
            trimmed,
        })
    }

    /// Undoes the last accept not undone yet: the rules it added go, the provenance it added
    /// to existing rules goes, the rules it removed come back.
    pub fn undo_last_accept(&mut self) -> Result<LibraryChange, LibraryError> {
        let accept = self.accepts.pop().ok_or(LibraryError::NothingAccepted)?;
        let mut deleted = Vec::new();
        for name in &accept.installed {
            if let Some(r) = self.remove(name) {
                deleted.push(r);
            }
        }
        for name in &accept.extended {
            if let Some(r) = self.get_mut(name) {
                r.provenance
                    .retain(|p| p.demonstration != accept.demonstration);
            }
        }
        let mut restored = Vec::new();
        for r in &accept.removed {
            if self.get(r.name()).is_none() {
                restored.push(r.name().to_owned());
                self.rules.push(r.clone());
            }
        }
        Ok(LibraryChange::AcceptUndone {
            accept,
            deleted,
            restored,
        })
    }

    /// Rules of a substrategy: those for one operator word.
    pub fn for_operator(&self, operator: &str) -> Vec<&LearnedRule> {
        self.rules
            .iter()
            .filter(|r| r.operator() == Some(operator))
            .collect()
    }

    /// The enabled rules as one rule text, provenance lines above each rule: what sessions
    /// load.
    pub fn to_text(&self) -> String {
        render(self.enabled_rules())
    }

    /// One file per substrategy (`grasp_probe.rules`, `put_probe_freezer_unit.rules`, …;
    /// disabled rules commented out in theirs) and [`HISTORY_FILE`], sorted by file name: what
    /// `rules/learned/` holds. A file of an earlier library that is not in the map (its last
    /// rule was deleted) is to be removed.
    pub fn files(&self) -> BTreeMap<String, String> {
        let mut groups: BTreeMap<String, Vec<&LearnedRule>> = BTreeMap::new();
        for r in &self.rules {
            // One file per substrategy: a grasp serves every operator.
            let file = format!("{}.rules", substrategy_of(r.name()));
            groups.entry(file).or_default().push(r);
        }
        let mut out: BTreeMap<String, String> = groups
            .into_iter()
            .map(|(f, rules)| (f, render(rules.into_iter())))
            .collect();
        out.insert(HISTORY_FILE.to_owned(), self.history_text());
        out
    }

    fn history_text(&self) -> String {
        let mut out = String::from(
            "# Accepts of the learned library, oldest first, with the rules each removed (kept\n\
             # to undo it). Comments only: nothing here is loaded.\n",
        );
        for a in &self.accepts {
            out.push('\n');
            out.push_str(&format!(
                "# accept: demonstration={} operator={} at={} installed={} extended={}\n",
                a.demonstration,
                a.operator,
                a.at,
                a.installed.join(","),
                a.extended.join(",")
            ));
            for r in &a.removed {
                push_kept(&mut out, r);
            }
        }
        out
    }

    fn parse_history(file: &str, text: &str) -> Result<Vec<AcceptEntry>, LibraryError> {
        let bad = |line: usize, reason: &str| LibraryError::History {
            file: file.to_owned(),
            line,
            reason: reason.to_owned(),
        };
        let mut out: Vec<AcceptEntry> = Vec::new();
        let mut block: Vec<String> = Vec::new();
        let flush = |out: &mut Vec<AcceptEntry>, block: &mut Vec<String>, line: usize| {
            if block.is_empty() {
                return Ok(());
            }
            let text = block.join("\n") + "\n";
            block.clear();
            let lib = Library::parse_rules(file, &text)?;
            match out.last_mut() {
                Some(a) => a.removed.extend(lib.rules),
                None => return Err(bad(line, "removed rules before any accept")),
            }
            Ok(())
        };
        for (i, line) in text.lines().enumerate() {
            if let Some(rest) = kept_line(line) {
                block.push(rest.to_owned());
                continue;
            }
            flush(&mut out, &mut block, i + 1)?;
            let Some(rest) = line.strip_prefix("# accept:") else {
                continue;
            };
            let mut a = AcceptEntry::default();
            let list = |v: &str| -> Vec<String> {
                v.split(',')
                    .filter(|x| !x.is_empty())
                    .map(str::to_owned)
                    .collect()
            };
            for kv in rest.split_whitespace() {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| bad(i + 1, "expected key=value"))?;
                match k {
                    "demonstration" => a.demonstration = v.to_owned(),
                    "operator" => a.operator = v.to_owned(),
                    "at" => a.at = v.to_owned(),
                    "installed" => a.installed = list(v),
                    "extended" => a.extended = list(v),
                    _ => return Err(bad(i + 1, &format!("unknown key `{k}`"))),
                }
            }
            out.push(a);
        }
        flush(&mut out, &mut block, text.lines().count())?;
        Ok(out)
    }

    /// Reads learned rule files (as written by [`Library::files`]); `sources` are
    /// `(file name, text)`, read in the order given; [`HISTORY_FILE`] holds the accepts.
    pub fn parse(sources: &[(&str, &str)]) -> Result<Library, LibraryError> {
        let mut lib = Library::new();
        for (file, text) in sources {
            let is_history = std::path::Path::new(file)
                .file_name()
                .is_some_and(|n| n == HISTORY_FILE);
            if is_history {
                lib.accepts = Library::parse_history(file, text)?;
                continue;
            }
            // Disabled rules are the commented-out blocks under `# disabled`: read uncommented
            // in place (so that the order and the line numbers stay), then marked.
            let mut uncommented = String::new();
            let mut disabled: Vec<String> = Vec::new();
            let mut in_disabled = false;
            for line in text.lines() {
                match kept_line(line).filter(|_| in_disabled) {
                    Some(rest) => {
                        if let Some(name) = rest.strip_prefix("rule ") {
                            disabled.push(name.split_whitespace().next().unwrap_or("").to_owned());
                        }
                        uncommented.push_str(rest);
                    }
                    None => {
                        in_disabled = line.trim() == DISABLED;
                        uncommented.push_str(line);
                    }
                }
                uncommented.push('\n');
            }
            let mut part = Library::parse_rules(file, &uncommented)?;
            for r in &mut part.rules {
                r.enabled = !disabled.iter().any(|d| d == r.name());
            }
            for r in part.rules {
                if lib.get(r.name()).is_some() {
                    return Err(LibraryError::Duplicate {
                        file: (*file).to_owned(),
                        rule: r.name().to_owned(),
                    });
                }
                lib.rules.push(r);
            }
        }
        Ok(lib)
    }

    /// The rules of one text (enabled; commented-out rules are not seen).
    fn parse_rules(file: &str, text: &str) -> Result<Library, LibraryError> {
        let mut lib = Library::new();
        {
            let (ast, diags) = parse(file, text);
            if let Some(d) = diags.first() {
                return Err(LibraryError::Parse {
                    file: d.file.clone(),
                    line: d.line,
                    col: d.col,
                    expected: d.expected.clone(),
                    found: d.found.clone(),
                });
            }
            let mut provenance: BTreeMap<String, Vec<Provenance>> = BTreeMap::new();
            let mut pending = Vec::new();
            for line in text.lines() {
                let line = line.trim();
                if let Some(p) = Provenance::parse_line(line) {
                    pending.push(p);
                } else if let Some(rest) = line.strip_prefix("rule ") {
                    let name = rest
                        .split_whitespace()
                        .next()
                        .unwrap_or_default()
                        .to_owned();
                    provenance.insert(name, std::mem::take(&mut pending));
                }
            }
            for item in ast.items {
                let Item::Rule(decl) = item else {
                    return Err(LibraryError::NotARule {
                        file: (*file).to_owned(),
                    });
                };
                if lib.get(&decl.name.text).is_some() {
                    return Err(LibraryError::Duplicate {
                        file: (*file).to_owned(),
                        rule: decl.name.text.clone(),
                    });
                }
                let p = provenance.remove(&decl.name.text).unwrap_or_default();
                lib.rules.push(LearnedRule {
                    decl,
                    provenance: p,
                    enabled: true,
                });
            }
        }
        Ok(lib)
    }
}

/// The marker line above a disabled rule's commented-out block.
const DISABLED: &str = "# disabled: not loaded; enable it to load it again";

/// The text after the [`KEPT`] prefix (`#|` alone for an empty line).
fn kept_line(line: &str) -> Option<&str> {
    if line == KEPT.trim_end() {
        Some("")
    } else {
        line.strip_prefix(KEPT)
    }
}

/// A rule with its provenance lines, as the files hold it when enabled.
/// Appends `r`'s block kept as comments, each line behind [`KEPT`] (`#|` alone for an empty
/// line), so that the files keep it without loading it; [`kept_line`] reads it back.
fn push_kept(out: &mut String, r: &LearnedRule) {
    for line in rule_block(r).lines() {
        out.push_str(KEPT.trim_end());
        if !line.is_empty() {
            out.push(' ');
            out.push_str(line);
        }
        out.push('\n');
    }
}

fn rule_block(r: &LearnedRule) -> String {
    let mut out = String::new();
    for p in &r.provenance {
        out.push_str(&p.line());
        out.push('\n');
    }
    out.push_str(&r.text());
    out
}

fn render<'a>(rules: impl Iterator<Item = &'a LearnedRule>) -> String {
    let mut out = String::from(
        "# Learned by demonstration (wismo-planning recorder). Each rule's provenance is in the\n\
         # `# provenance:` lines above it. Edit with care: the rule checks assume this form.\n",
    );
    for r in rules {
        out.push('\n');
        if r.enabled {
            out.push_str(&rule_block(r));
        } else {
            out.push_str(DISABLED);
            out.push('\n');
            push_kept(&mut out, r);
        }
    }
    out
}
