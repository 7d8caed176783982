//! Operators: what each task-level command means. They are declared in the rule language
//! (`rules/operators/*.rules`, parsed and resolved by `wismo-knowledge` into
//! [`wismo_knowledge::Operator`]s): the classes of their objects, the symbolic goal that holds
//! when one is done, and the checks before it starts. [`Operators`] is the set a plan is
//! checked and run against; no operator is known to this crate by name.

use std::sync::Arc;

use wismo_knowledge::{Check, Diagnostic, Operator, Role, RuleBase};
use wismo_robot::{Operation, World};

/// The name of the shared substrategy that takes an operation's gripped object begins so
/// (`grasp_<class>`, written by the recorder), and so do its rules' names.
pub(crate) const GRASP_PREFIX: &str = "grasp_";

/// The declared operators, in declaration order (files in the order given); cheap to clone.
#[derive(Clone, Debug, Default)]
pub struct Operators {
    list: Arc<[Operator]>,
}

impl Operators {
    /// The operators of these declarations, in the order given. Names must be distinct (the
    /// loader makes them so: a second declaration of a name is a diagnostic).
    pub fn new(list: Vec<Operator>) -> Operators {
        Operators { list: list.into() }
    }

    /// The operators declared in a loaded rule base.
    pub fn from_rule_base(rules: &RuleBase) -> Operators {
        Operators::new(rules.operators().to_vec())
    }

    /// Loads the declarations in rule files given as `(file name, text)`; any diagnostic
    /// (`file:line:col`) refuses the whole set.
    pub fn load(sources: &[(&str, &str)]) -> Result<Operators, Vec<Diagnostic>> {
        let loaded = wismo_knowledge::load(sources);
        if loaded.diagnostics.is_empty() {
            Ok(Operators::from_rule_base(&loaded.rules))
        } else {
            Err(loaded.diagnostics)
        }
    }

    /// The operator of that name.
    pub fn get(&self, name: &str) -> Option<&Operator> {
        self.list.iter().find(|o| o.name == name)
    }

    /// Every operator, in declaration order.
    pub fn iter(&self) -> impl Iterator<Item = &Operator> {
        self.list.iter()
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// True if none is declared.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The names, in declaration order, joined by `, ` (for refusals).
    pub fn names(&self) -> String {
        self.list
            .iter()
            .map(|o| o.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// These operators and then `more`, whose names must be new: the first name declared
    /// twice is the error.
    pub fn with(&self, more: &[Operator]) -> Result<Operators, String> {
        let mut list = self.list.to_vec();
        for o in more {
            if let Some(prev) = list.iter().find(|p| p.name == o.name) {
                return Err(format!(
                    "operator `{}` is already declared at {}",
                    o.name, prev.origin
                ));
            }
            list.push(o.clone());
        }
        Ok(Operators::new(list))
    }
}

/// The object (or fixed subject) a role names in an operation.
pub(crate) fn role_name<'a>(op: &'a Operation, role: &'a Role) -> &'a str {
    match role {
        Role::Gripped => &op.gripped,
        Role::Target => &op.target,
        Role::Subject(s) => s,
    }
}

/// The `(container, object)` pairs the operator's `room` checks ask about for `op`.
pub(crate) fn room_checks<'a>(
    operator: &'a Operator,
    op: &'a Operation,
) -> impl Iterator<Item = (&'a str, &'a str)> {
    operator.checks.iter().map(move |c| match c {
        Check::Room { container, object } => (role_name(op, container), role_name(op, object)),
    })
}

/// Why an operation cannot be executed in a world, checked before execution.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OperationError {
    /// No such operator.
    #[error("unknown operator `{operator}` (known: {known})")]
    UnknownOperator {
        /// The word given.
        operator: String,
        /// The declared operators.
        known: String,
    },
    /// No such object in the world.
    #[error("unknown {role} object `{object}`")]
    UnknownObject {
        /// `gripped` or `target`.
        role: &'static str,
        /// The name given.
        object: String,
    },
    /// The object's class does not fit the operator.
    #[error(
        "`{operator}` needs a {role} object of class `{class}`, but `{object}` is a `{actual}`"
    )]
    ClassMismatch {
        /// The operator.
        operator: String,
        /// `gripped` or `target`.
        role: &'static str,
        /// The class needed.
        class: String,
        /// The object.
        object: String,
        /// Its class.
        actual: String,
    },
}

/// Checks an operation against the world and the declared operators: operator declared,
/// objects known, classes fitting.
pub fn check_operation<'a>(
    world: &World,
    operators: &'a Operators,
    operator: &str,
    gripped: &str,
    target: &str,
) -> Result<&'a Operator, OperationError> {
    let op = operators
        .get(operator)
        .ok_or_else(|| OperationError::UnknownOperator {
            operator: operator.to_owned(),
            known: operators.names(),
        })?;
    for (role, object, class) in [
        ("gripped", gripped, op.gripped_class()),
        ("target", target, op.target_class()),
    ] {
        let Some(o) = world.object(object) else {
            return Err(OperationError::UnknownObject {
                role,
                object: object.to_owned(),
            });
        };
        if !world.is_a(object, class) {
            return Err(OperationError::ClassMismatch {
                operator: operator.to_owned(),
                role,
                class: class.to_owned(),
                object: object.to_owned(),
                actual: o.class.clone(),
            });
        }
    }
    Ok(op)
}
