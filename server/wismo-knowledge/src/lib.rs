//! Frames, the WISMO rule language and a Rete-family forward-chaining inference engine with explanations.
//!
//! This crate holds WISMO's knowledge: the *static* facts (a frame model of classes with
//! inherited attributes and positions, instances and part-of links, see [`Frames`]), the
//! *dynamic* facts (symbolic state, the current operation, the sensor batch, and any
//! template facts, held in the [`Engine`]'s working memory), and the *strategic* knowledge as
//! production rules in text files (`rules/*.rules`, syntax in `rules/README.md`). The same
//! language declares the task-level *operators* (`operator put … roles … goal … check …`),
//! resolved into [`Operator`] values that the [`RuleBase`] carries; their checks, like the
//! rules' effects, are values the caller performs.
//!
//! The engine is a small compiler, one private module per stage:
//!
//! 1. `syntax`: text → AST with spans; a printer such that parse → print → parse is the
//!    identity; errors are [`Diagnostic`]s (file:line:col, expected, found) and never stop
//!    the parse of the following items.
//! 2. `resolve`: AST → [`RuleBase`] (templates, slots and variables resolved; kinds checked;
//!    operator declarations resolved by `operator`).
//! 3. `engine`: the compiled match network (shared alpha memories with hashed dispatch,
//!    per-rule join chains with hashed equality joins, negative nodes (with an ordered index
//!    when their only join test is `<`/`>`-like) and test nodes), working memory and the agenda.
//! 4. `run`: a runner that performs working-memory effects until quiescence, with a firing cap.
//!
//! Conflict resolution: every activation of a rule of a higher [`Tier`] fires before any of a
//! lower tier (the loader sets a tier per source file, [`load_tiered`]; WISMO puts learned
//! rules above hand-written ones, so that what an operator taught wins where both apply);
//! within a tier, the activation with the highest salience fires first; within a salience,
//! the more specific rule ([`Specificity`]: its class tests lower in the class hierarchy, then
//! more conditions); among equally specific rules, the most recently created activation first
//! (CLIPS's *depth* strategy). Programs without class tests and with one tier (everything
//! [`load`] loads, the CLIPS benchmarks) rank by salience and conditions, then depth. When
//! one change creates several activations, they are created (and so ordered) as the network
//! produces them: alpha memories in creation order, the nodes an alpha memory feeds by rule in
//! definition order (and deeper nodes of a rule first), partial matches and facts in
//! insertion order. Refraction: an activation fires at most once; only a new partial match
//! (new facts) can activate a rule again.
//!
//! *Architecture invariant:* no IO, no geometry, no async. Right-hand sides produce
//! [`Effect`]s as values; the caller performs them (the runner [`run`] performs only the
//! working-memory ones). Same input, same firings: no hash-map order reaches the output.

mod clips;
mod diag;
mod engine;
mod eval;
mod expr;
mod frames;
mod operator;
mod resolve;
mod run;
mod syntax;
mod text;
mod value;

pub use clips::{ClipsFactsError, assert_clips_facts};
pub use diag::{Diagnostic, Span};
pub use engine::{
    Activation, Effect, Engine, EngineError, Explanation, FactId, Firing, Specificity, WhyNot,
};
pub use frames::{AttrValue, Class, FrameError, Frames, Instance};
pub use operator::{CHECKS, Check, Goal, Operator, Role, Want};
pub use resolve::{Loaded, RuleBase, TemplateId, Tier, load, load_tiered};
pub use run::{RunError, RunOptions, RunReport, run};
pub use syntax::{
    Action, AttributeTest, BinOp, ClassDecl, CmpOp, Condition, Constraint, Expr, FactDecl,
    FactsDecl, FunctionDecl, InstanceDecl, Item, Literal, Name, OperatorDecl, RoleDecl, RuleDecl,
    RuleKind, SourceFile, StateTest, TemplateDecl, Term, parse, parse_rules, print,
};
pub use value::{Position, Sym, Symbols, Value};
