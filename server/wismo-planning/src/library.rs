//! The learned rule library: rules the recorder generated and the operator accepted, each with
//! its provenance, printed as rule files (`rules/learned/<operator>.rules`) that load like any
//! other and parse back to the same rules.
//!
//! Provenance is kept in `# provenance:` comment lines directly above each rule; the library
//! reader attaches them to the rule that follows, so the files stay valid rule files.

use std::collections::BTreeMap;

use wismo_knowledge::{Condition, Item, Literal, RuleDecl, SourceFile, Term, parse, print};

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
}

impl LearnedRule {
    /// A rule from one demonstration.
    pub fn new(decl: RuleDecl, provenance: Provenance) -> LearnedRule {
        LearnedRule {
            decl,
            provenance: vec![provenance],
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

/// A rule printed alone.
pub(crate) fn rule_text(decl: &RuleDecl) -> String {
    print(&SourceFile {
        items: vec![Item::Rule(decl.clone())],
    })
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
}

/// The learned rules, in acceptance order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Library {
    rules: Vec<LearnedRule>,
}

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

    /// The rules for which `keep` holds, in the same order, with their provenance.
    pub fn filtered(&self, keep: impl Fn(&LearnedRule) -> bool) -> Library {
        Library {
            rules: self.rules.iter().filter(|r| keep(r)).cloned().collect(),
        }
    }

    /// Rules of a substrategy: those for one operator word.
    pub fn for_operator(&self, operator: &str) -> Vec<&LearnedRule> {
        self.rules
            .iter()
            .filter(|r| r.operator() == Some(operator))
            .collect()
    }

    /// The whole library as one rule text, provenance lines above each rule.
    pub fn to_text(&self) -> String {
        render(self.rules.iter())
    }

    /// One file per substrategy (`grasp_probe.rules`, `put_probe_freezer_unit.rules`, …), sorted
    /// by file name: what `rules/learned/` holds.
    pub fn files(&self) -> BTreeMap<String, String> {
        let mut groups: BTreeMap<String, Vec<&LearnedRule>> = BTreeMap::new();
        for r in &self.rules {
            // One file per substrategy: a grasp serves every operator.
            let file = format!("{}.rules", crate::predict::substrategy_of(r.name()));
            groups.entry(file).or_default().push(r);
        }
        groups
            .into_iter()
            .map(|(f, rules)| (f, render(rules.into_iter())))
            .collect()
    }

    /// Reads learned rule files (as written by [`Library::files`]); `sources` are
    /// `(file name, text)`, read in the order given.
    pub fn parse(sources: &[(&str, &str)]) -> Result<Library, LibraryError> {
        let mut lib = Library::new();
        for (file, text) in sources {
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
                });
            }
        }
        Ok(lib)
    }
}

fn render<'a>(rules: impl Iterator<Item = &'a LearnedRule>) -> String {
    let mut out = String::from(
        "# Learned by demonstration (wismo-planning recorder). Each rule's provenance is in the\n\
         # `# provenance:` lines above it. Edit with care: the rule checks assume this form.\n",
    );
    for r in rules {
        out.push('\n');
        for p in &r.provenance {
            out.push_str(&p.line());
            out.push('\n');
        }
        out.push_str(&r.text());
    }
    out
}
