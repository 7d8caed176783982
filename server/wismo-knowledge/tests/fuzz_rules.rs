//! Structured fuzzing of the rule parser, the loader and the engine over mutants of the shipped
//! rule files (`rules/handling/*.rules`, `rules/examples/*.rules`, the operator declarations
//! of `rules/operators/*.rules`).
//!
//! Each case takes a shipped file (alone, or with the other handling files as one rule base),
//! applies one to four mutations — byte flips, token deletion, duplication, swaps and
//! replacements, splices of two files, random Unicode, very long identifiers, deep nesting,
//! long operator chains, huge numbers, NaN/inf spellings, CRLF, NUL bytes — and checks:
//!
//! - parsing and loading never panic;
//! - every diagnostic names one of the loaded files and a line and column inside it, and says
//!   what was expected and what was found;
//! - a mutant that parses prints, and the printed text parses back to the same tree (and
//!   printing again gives the same text); a mutant that loads cleanly loads back from its
//!   printed text to the same resolved rule base;
//! - the engine built from whatever loaded, driven through one S&P cycle's worth of facts and
//!   run with a small firing cap, never panics, and its explanations never panic either.
//!
//! Deterministic: case `i` uses the seed `WISMO_FUZZ_SEED + i` (default seed 0), so a failure
//! names the case that reproduces it. The input of the running case is kept in the cargo
//! temporary directory (`fuzz-rules-current.rules`, its case in `fuzz-rules-current.case`), so
//! that even an abort leaves it behind. `WISMO_FUZZ_CASES=N` runs N cases instead of the
//! default, which is sized so that the test runs in well under a minute in a debug build on a
//! 2-core machine.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_knowledge::{
    Diagnostic, Engine, Loaded, RunError, RunOptions, Value, load, parse, print, run,
};

const DEFAULT_CASES: u64 = 3000;
const FIRING_CAP: usize = 64;

// ---------------------------------------------------------------------------------------------
// The corpus and the case loop.

/// A rule file of the corpus.
struct Source {
    name: String,
    text: String,
}

fn corpus() -> (Vec<Source>, Vec<Source>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let read_dir = |dir: &str| -> Vec<Source> {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .expect("rule folder")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "rules"))
            .collect();
        paths.sort();
        paths
            .iter()
            .map(|p| Source {
                name: format!("{dir}/{}", p.file_name().expect("name").to_string_lossy()),
                text: std::fs::read_to_string(p).expect("readable rule file"),
            })
            .collect()
    };
    let handling = read_dir("rules/handling");
    // The operator declarations are mutated alone, like the examples.
    let mut examples = read_dir("rules/examples");
    examples.extend(read_dir("rules/operators"));
    assert!(
        handling.len() >= 4 && examples.len() >= 3,
        "the shipped rule files"
    );
    (handling, examples)
}

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name} must be a number, not {v:?}")),
        Err(_) => default,
    }
}

/// What the cases did, for the summary line and the coverage assertions.
#[derive(Default)]
struct Tally {
    cases: u64,
    parsed: u64,
    loaded: u64,
    firings: u64,
    diagnostics: u64,
}

#[test]
fn mutated_rule_files_never_panic_and_round_trip() {
    let (handling, examples) = corpus();
    let all: Vec<&Source> = handling.iter().chain(&examples).collect();
    let words = vocabulary(&all);
    let cases = env_u64("WISMO_FUZZ_CASES", DEFAULT_CASES);
    let seed = env_u64("WISMO_FUZZ_SEED", 0);
    let started = Instant::now();
    let mut tally = Tally::default();
    for case in 0..cases {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(case));
        // One file alone, or one handling file mutated among the other handling files.
        let together = rng.random_bool(0.3);
        let pool: &[&Source] = if together {
            &all[..handling.len()]
        } else {
            &all
        };
        let target = rng.random_range(0..pool.len());
        let mut text = pool[target].text.clone();
        let mutations = rng.random_range(1..=4);
        for _ in 0..mutations {
            text = mutate(&text, &all, &words, &mut rng);
        }
        let mut sources: Vec<(String, String)> = Vec::new();
        if together {
            for (i, s) in pool.iter().enumerate() {
                let t = if i == target {
                    text.clone()
                } else {
                    s.text.clone()
                };
                sources.push((s.name.clone(), t));
            }
        } else {
            sources.push((pool[target].name.clone(), text.clone()));
        }
        // A stack overflow aborts the process before any report: the input of the case that
        // is running is always on disk.
        let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-rules-current.rules");
        std::fs::write(&saved, &text).expect("write the current input");
        std::fs::write(
            saved.with_extension("case"),
            format!("seed {seed} case {case}\n"),
        )
        .expect("write the current case");
        let outcome = catch_unwind(AssertUnwindSafe(|| check(&sources, &mut tally)));
        if let Err(panic) = outcome {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!(
                "case {case} (WISMO_FUZZ_SEED={seed}), a mutant of {}: {message}\ninput saved to {}",
                pool[target].name,
                saved.display()
            );
        }
        tally.cases += 1;
    }
    eprintln!(
        "fuzz rules: {} cases in {:.1} s: {} parsed, {} loaded cleanly, {} diagnostics, {} firings",
        tally.cases,
        started.elapsed().as_secs_f64(),
        tally.parsed,
        tally.loaded,
        tally.diagnostics,
        tally.firings
    );
    // The mutants must reach every stage, or the round-trip and engine checks test nothing.
    if cases >= 500 {
        assert!(
            tally.loaded * 20 >= tally.cases,
            "too few mutants load cleanly"
        );
        assert!(
            tally.parsed > tally.loaded,
            "some mutants resolve with errors"
        );
        assert!(
            tally.diagnostics * 2 >= tally.cases,
            "too few mutants are wrong"
        );
        assert!(tally.firings > 0, "the engine never fired");
    }
}

// ---------------------------------------------------------------------------------------------
// The checks.

fn check(sources: &[(String, String)], tally: &mut Tally) {
    let pairs: Vec<(&str, &str)> = sources
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();

    // Parsing: diagnostics inside the input; what parses prints and parses back.
    let mut all_parsed = true;
    let mut printed = Vec::new();
    for (name, text) in &pairs {
        let (ast, diags) = parse(name, text);
        for d in &diags {
            check_diagnostic(d, &pairs);
        }
        tally.diagnostics += diags.len() as u64;
        if !diags.is_empty() {
            all_parsed = false;
            continue;
        }
        let once = print(&ast);
        let (again, diags) = parse(name, &once);
        assert!(
            diags.is_empty(),
            "the printed text of a clean parse does not parse: {}\n{once}",
            diags[0]
        );
        let twice = print(&again);
        assert!(
            ast == again,
            "parse → print → parse changed the tree; printed:\n{once}\nprinted again:\n{twice}"
        );
        assert!(
            once == twice,
            "printing is not a fixpoint:\n{once}\nprinted again:\n{twice}"
        );
        printed.push((name.to_string(), once));
    }
    if all_parsed {
        tally.parsed += 1;
    }

    // Loading: every diagnostic inside the input; a clean load round-trips through the printer.
    let loaded = load(&pairs);
    for d in &loaded.diagnostics {
        check_diagnostic(d, &pairs);
    }
    if all_parsed && loaded.diagnostics.is_empty() {
        tally.loaded += 1;
        let printed: Vec<(&str, &str)> = printed
            .iter()
            .map(|(n, t)| (n.as_str(), t.as_str()))
            .collect();
        let again = load(&printed);
        assert!(
            again.diagnostics.is_empty(),
            "the printed rule base does not load: {}",
            again.diagnostics[0]
        );
        assert_eq!(
            resolved_without_origins(&loaded),
            resolved_without_origins(&again),
            "the printed rule base resolves differently"
        );
    }

    tally.firings += drive_engine(&loaded);
}

/// A diagnostic names a loaded file and a position inside it (the end of the file counts),
/// and says what was expected and what was found.
fn check_diagnostic(d: &Diagnostic, sources: &[(&str, &str)]) {
    let Some((_, text)) = sources.iter().find(|(name, _)| *name == d.file) else {
        panic!("diagnostic for a file that was not loaded: {d}");
    };
    let lines: Vec<&str> = text.split('\n').collect();
    assert!(
        d.line >= 1 && (d.line as usize) <= lines.len(),
        "line outside the input ({} lines): {d}",
        lines.len()
    );
    let width = lines[d.line as usize - 1].chars().count();
    assert!(
        d.col >= 1 && (d.col as usize) <= width + 1,
        "column outside line {} ({width} characters): {d}",
        d.line
    );
    assert!(!d.expected.is_empty() && !d.found.is_empty(), "{d:?}");
    let prefix = format!("{}:{}:{}: error: expected ", d.file, d.line, d.col);
    assert!(d.to_string().starts_with(&prefix), "{d}");
}

/// The resolved rule base without the `@file:line` origins of its rules, which the printer
/// changes by laying the text out anew.
fn resolved_without_origins(loaded: &Loaded) -> String {
    loaded
        .rules
        .dump()
        .lines()
        .map(|l| match (l.starts_with("rule "), l.rfind(" @")) {
            (true, Some(at)) => &l[..at],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Builds an engine from the rule base, gives it the facts of one S&P step and runs it to the
/// firing cap; then asks for every explanation. Returns the number of firings.
fn drive_engine(loaded: &Loaded) -> u64 {
    let mut engine = Engine::from_rule_base(&loaded.rules);
    engine.set_operation("put", "probe_1", "freezer_1");
    let none = engine.sym("none");
    let closed = engine.sym("closed");
    let home = engine.sym("home");
    engine.set_state("gripper", "holding", none);
    engine.set_state("gripper", "state", closed);
    engine.set_state("robot", "at", home);
    engine.set_sensors(&[
        ("force_z_n", Value::Float(-3.5)),
        ("grip_width_m", Value::Float(0.04)),
        ("contact", Value::Int(1)),
    ]);
    let report = run(
        &mut engine,
        RunOptions {
            max_firings: FIRING_CAP,
            record: true,
        },
    );
    let fired = match report {
        Ok(report) => {
            assert!(report.fired <= FIRING_CAP);
            assert_eq!(report.fired, report.firings.len());
            for firing in &report.firings {
                let explanation = engine.explain(firing);
                assert_eq!(explanation.rule, engine.rule_name(firing.rule));
                for e in &firing.effects {
                    let _ = engine.effect_text(e);
                }
            }
            report.fired
        }
        Err(RunError::FiringCap { cap, rules }) => {
            assert_eq!(cap, FIRING_CAP);
            assert!(!rules.is_empty(), "a runaway names its rules");
            cap
        }
        // Runtime errors (a bad retract, an expression error) are values, not panics.
        Err(RunError::Engine(_)) => 0,
    };
    let names: Vec<String> = loaded.rules.rule_names().map(str::to_owned).collect();
    for name in &names {
        engine.why_not(name).expect("a loaded rule has an answer");
    }
    for fact in engine.facts().collect::<Vec<_>>() {
        let _ = engine.fact_text(fact);
    }
    let _ = engine.network_dump();
    fired as u64
}

// ---------------------------------------------------------------------------------------------
// Mutations.

/// Replacement tokens beyond the words of the corpus (which hold most keywords): the keywords
/// the shipped files do not use, punctuation, numbers at and past the edges, spellings of
/// non-finite numbers, odd strings and characters.
const DICTIONARY: &[&str] = &[
    "retract",
    "halt",
    "function",
    "if",
    "else",
    "let",
    "part_of",
    "general",
    "_",
    "?x",
    "?g",
    "?t",
    "?f",
    "?",
    "<-",
    "==",
    "!=",
    "<=",
    ">=",
    "(",
    ")",
    ",",
    ":",
    ".",
    "=",
    "<",
    ">",
    "+",
    "-",
    "*",
    "/",
    "%",
    "&",
    "|",
    "~",
    "!",
    "@",
    "$",
    "{",
    "}",
    "[",
    "]",
    "'",
    "`",
    "\\",
    "\"",
    "\"\"",
    "\"s t\"",
    "\"\\",
    "\"\\\"",
    "#",
    ";",
    "0",
    "-0",
    "0.0",
    "-0.0",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775808",
    "18446744073709551616",
    "99999999999999999999999999999999",
    "1e308",
    "1e309",
    "-1e309",
    "1e-400",
    "1.7976931348623157e308",
    "4.9e-324",
    "1e",
    "1e+",
    "1.",
    ".5",
    "0x10",
    "1_000",
    "NaN",
    "nan",
    "-NaN",
    "inf",
    "-inf",
    "Infinity",
    "\u{0}",
    "\r",
    "\r\n",
    "\t",
    "\u{feff}",
    "\u{2028}",
    "é",
    "∀",
    "🦀",
    "\u{301}",
];

/// Every word of the corpus (identifiers, variables, numbers), for plausible replacements.
fn vocabulary(corpus: &[&Source]) -> Vec<String> {
    let mut words: Vec<String> = corpus
        .iter()
        .flat_map(|s| tokens(&s.text))
        .filter(|t| t.chars().next().is_some_and(is_word_char))
        .map(str::to_owned)
        .collect();
    words.sort();
    words.dedup();
    words
}

fn is_word_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '?' || c == '.'
}

/// Splits text into tokens whose concatenation is the text: runs of word characters, runs of
/// whitespace, and single other characters.
fn tokens(text: &str) -> Vec<&str> {
    let class = |c: char| {
        if is_word_char(c) {
            0
        } else if c.is_whitespace() {
            1
        } else {
            2
        }
    };
    let mut out = Vec::new();
    let mut start = 0;
    let mut prev = None;
    for (i, c) in text.char_indices() {
        let k = class(c);
        if let Some(p) = prev
            && (p != k || k == 2)
        {
            out.push(&text[start..i]);
            start = i;
        }
        prev = Some(k);
    }
    if start < text.len() {
        out.push(&text[start..]);
    }
    out
}

fn random_unicode(rng: &mut ChaCha8Rng, len: usize) -> String {
    (0..len)
        .map(|_| {
            let ranges: [(u32, u32); 6] = [
                (0x0, 0x7f),
                (0x80, 0x7ff),
                (0x300, 0x36f),
                (0x590, 0x6ff),
                (0x1f300, 0x1faff),
                (0xfff0, 0xffff),
            ];
            let (lo, hi) = ranges[rng.random_range(0..ranges.len())];
            char::from_u32(rng.random_range(lo..=hi)).unwrap_or('\u{fffd}')
        })
        .collect()
}

fn mutate(text: &str, corpus: &[&Source], words: &[String], rng: &mut ChaCha8Rng) -> String {
    let toks = tokens(text);
    if toks.is_empty() {
        return DICTIONARY.choose(rng).expect("dictionary").to_string();
    }
    let at = rng.random_range(0..toks.len());
    let join = |parts: &[&str]| parts.concat();
    let replace = |with: &str| {
        let mut parts = toks.clone();
        parts[at] = with;
        join(&parts)
    };
    // Indices of word tokens, where a replacement is most likely to stay well-formed.
    let word_at = {
        let words_idx: Vec<usize> = (0..toks.len())
            .filter(|i| toks[*i].chars().next().is_some_and(is_word_char))
            .collect();
        words_idx.choose(rng).copied().unwrap_or(at)
    };
    match rng.random_range(0..18) {
        // Flip a bit of a byte; invalid UTF-8 reads as replacement characters, as a file would.
        0 => {
            let mut bytes = text.as_bytes().to_vec();
            let i = rng.random_range(0..bytes.len());
            bytes[i] ^= 1 << rng.random_range(0..8);
            String::from_utf8_lossy(&bytes).into_owned()
        }
        // Delete, duplicate or swap tokens.
        1 => {
            let mut parts = toks.clone();
            parts.remove(at);
            join(&parts)
        }
        2 => {
            let mut parts = toks.clone();
            let n = rng.random_range(1..=4);
            for _ in 0..n {
                parts.insert(at, toks[at]);
            }
            join(&parts)
        }
        3 => {
            let mut parts = toks.clone();
            let other = rng.random_range(0..toks.len());
            parts.swap(at, other);
            join(&parts)
        }
        // Replace a word with another word of the corpus (most mutants stay well-formed).
        4 | 5 => {
            let mut parts = toks.clone();
            parts[word_at] = words.choose(rng).expect("vocabulary");
            join(&parts)
        }
        // Replace or insert a dictionary token.
        6 => replace(DICTIONARY.choose(rng).expect("dictionary")),
        7 => {
            let mut parts = toks.clone();
            let sep = [" ", ""][rng.random_range(0..2)];
            parts.insert(at, sep);
            parts.insert(at, DICTIONARY.choose(rng).expect("dictionary"));
            join(&parts)
        }
        // Splice: a prefix of this text and a suffix of another file.
        8 => {
            let other = tokens(&corpus[rng.random_range(0..corpus.len())].text);
            let from = rng.random_range(0..other.len());
            join(&toks[..at]) + &other[from..].concat()
        }
        // Random Unicode, in a string literal or bare.
        9 => {
            let len = rng.random_range(1..40);
            let s = random_unicode(rng, len);
            let s = if rng.random_bool(0.5) {
                format!("\"{s}\"")
            } else {
                s
            };
            let mut parts = toks.clone();
            parts.insert(at, &s);
            join(&parts)
        }
        // A very long identifier in place of a word.
        10 => {
            let n = rng.random_range(1_000..60_000);
            let long: String = std::iter::once('a')
                .chain((1..n).map(|i| b"abcxyz_019"[i % 10] as char))
                .collect();
            let mut parts = toks.clone();
            parts[word_at] = &long;
            join(&parts)
        }
        // Deep nesting around a word, balanced or not, and long chains of prefix and infix
        // operators.
        11 => {
            let n = rng.random_range(1..600);
            let w = toks[word_at];
            let nested = match rng.random_range(0..7) {
                0 => format!("{}{w}{}", "(".repeat(n), ")".repeat(n)),
                1 => format!("{}{w}", "(".repeat(n)),
                2 => format!("{w}{}", ")".repeat(n)),
                3 => format!("{}{w}", "not ".repeat(n)),
                4 => format!("{}{w}", "~".repeat(n)),
                5 => format!("{}{w}", "- ".repeat(n)),
                _ => format!("{w}{}", " + 1".repeat(n * 20)),
            };
            let mut parts = toks.clone();
            parts[word_at] = &nested;
            join(&parts)
        }
        // Parentheses around a run of tokens, which changes how operators group.
        12 => {
            let mut parts = toks.clone();
            let end = (at + rng.random_range(1..8)).min(parts.len());
            parts.insert(end, ")");
            parts.insert(at, "(");
            join(&parts)
        }
        // A word replaced by a parenthesised operation on it, `(w op other)` or `op w`.
        16 => {
            const OPERATORS: &[&str] = &[
                "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/", "%", "and", "or",
            ];
            let op = OPERATORS.choose(rng).expect("operators");
            let other = words.choose(rng).expect("vocabulary");
            let w = toks[word_at];
            let operation = match rng.random_range(0..3) {
                0 => format!("({w} {op} {other})"),
                1 => format!("({other} {op} {w})"),
                _ => format!("(not {w})"),
            };
            let mut parts = toks.clone();
            parts[word_at] = &operation;
            join(&parts)
        }
        // Line ends: CRLF everywhere, a lone CR, or a stripped newline.
        13 => match rng.random_range(0..3) {
            0 => text.replace('\n', "\r\n"),
            1 => replace("\r"),
            _ => {
                let mut parts = toks.clone();
                if parts[at].contains('\n') {
                    parts[at] = " ";
                }
                join(&parts)
            }
        },
        // NUL bytes.
        14 => {
            let mut parts = toks.clone();
            let n = rng.random_range(1..4);
            for _ in 0..n {
                parts.insert(rng.random_range(0..=parts.len()), "\0");
            }
            join(&parts)
        }
        // Truncate at a random token.
        15 => join(&toks[..at]),
        // Duplicate a whole line.
        _ => {
            let lines: Vec<&str> = text.split_inclusive('\n').collect();
            let i = rng.random_range(0..lines.len());
            let mut out = lines.clone();
            out.insert(i, lines[i]);
            out.concat()
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Regressions: each input below once crashed, hung or broke the round trip.

/// Loads one file, runs it on a fresh engine, and returns the diagnostics as text and the
/// outcome of the run.
fn load_and_run(src: &str) -> (Vec<String>, Result<usize, RunError>) {
    let loaded = load(&[("r.rules", src)]);
    let mut tally = Tally::default();
    check(&[("r.rules".to_string(), src.to_string())], &mut tally);
    let diags = loaded.diagnostics.iter().map(|d| d.to_string()).collect();
    let mut engine = Engine::from_rule_base(&loaded.rules);
    let options = RunOptions {
        max_firings: FIRING_CAP,
        record: false,
    };
    (diags, run(&mut engine, options).map(|r| r.fired))
}

#[test]
fn a_long_operator_chain_is_a_diagnostic_not_a_stack_overflow() {
    // The parser folded `1 + 1 + …` into a left-deep tree of any depth, and the printer, the
    // resolver and the evaluator overflowed the stack on it.
    let chain = |n: usize| vec!["1"; n].join(" + ");
    let (diags, _) = load_and_run(&format!(
        "rule r when test {} > 0 then halt\n",
        chain(20_000)
    ));
    assert_eq!(diags.len(), 1, "{diags:?}");
    assert!(
        diags[0].contains("error: expected less deeply nested input"),
        "{diags:?}"
    );
    // A chain of ordinary length still loads and runs.
    let (diags, fired) = load_and_run(&format!("rule r when test {} > 0 then halt\n", chain(100)));
    assert!(diags.is_empty(), "{diags:?}");
    assert_eq!(fired, Ok(1));
}

#[test]
fn a_float_literal_out_of_range_is_a_diagnostic() {
    // `1e309` read as infinity, printed as `inf` and read back as the symbol `inf`.
    let (diags, _) = load_and_run("rule r when test ?x == 1e309 then halt\n");
    assert_eq!(
        diags[0],
        "r.rules:1:24: error: expected a finite number, found `1e309`"
    );
    let (diags, fired) = load_and_run("rule r when test 1.7976931348623157e308 > 1 then halt\n");
    assert!(diags.is_empty(), "{diags:?}");
    assert_eq!(fired, Ok(1));
}

#[test]
fn a_comparison_left_of_a_comparison_keeps_its_parentheses() {
    // `(1 < 2) == (3 < 4)` printed as `1 < 2 == (3 < 4)`, which does not parse.
    for src in [
        "rule r when test (1 < 2) == (3 < 4) then halt\n",
        "rule r when test (?a != b) != (c == ?d) then halt\n",
        "rule r when state robot.at == pre(?g) test (1 < 2) < 3 then halt\n",
    ] {
        let (ast, diags) = parse("r.rules", src);
        assert!(diags.is_empty(), "{src}: {diags:?}");
        let printed = print(&ast);
        let (again, diags) = parse("r.rules", &printed);
        assert!(diags.is_empty(), "{printed}: {diags:?}");
        assert_eq!(ast, again, "{printed}");
    }
}

#[test]
fn runaway_recursion_ends_with_an_error_not_a_stack_overflow() {
    // The evaluator allowed 256 nested calls, but a call takes two 4.3 KiB frames in a debug
    // build: `f(?x) = f(?x)` overflowed a 2 MiB stack, and so did a deep body much sooner.
    let deep = format!("{}f(?x){}", "1 + (".repeat(60), ")".repeat(60));
    for body in [deep.as_str(), "f(?x)"] {
        let src = format!(
            "function f(?x) = {body}\ntemplate t(a)\n\
             rule r kind parameter when t(a: ?x) then param p = f(?x)\nfacts t(a: 1)\n"
        );
        let (diags, fired) = load_and_run(&src);
        assert!(diags.is_empty(), "{diags:?}");
        match fired {
            Err(RunError::Engine(e)) => {
                assert!(e.to_string().contains("nested more than"), "{e}")
            }
            other => panic!("expected an evaluation error, got {other:?}"),
        }
    }
    // Recursion that ends is still fine.
    let src = "function fact(?n) = if ?n <= 1 then 1 else ?n * fact(?n - 1)\n\
               rule r when test fact(20) == 2432902008176640000 then halt\n";
    assert_eq!(load_and_run(src), (vec![], Ok(1)));
}

#[test]
fn a_rule_with_too_many_conditions_is_a_diagnostic_not_a_stack_overflow() {
    // The match network activates a rule's nodes one from the other: 4 000 conditions
    // overflowed the stack.
    let rule = |n: usize| {
        let conds: Vec<String> = (0..n).map(|i| format!("t(a: ?v{i})")).collect();
        format!(
            "template t(a)\nrule r when {} then halt\nfacts t(a: 1)\n",
            conds.join(" ")
        )
    };
    let (diags, _) = load_and_run(&rule(5_000));
    assert_eq!(
        diags,
        ["r.rules:2:6: error: expected at most 512 conditions in a rule, found 5000"]
    );
    // At the limit, the rule still matches and fires (on a 2 MiB test thread).
    assert_eq!(load_and_run(&rule(512)), (vec![], Ok(1)));
}

#[test]
fn templates_and_functions_with_too_many_slots_are_a_diagnostic() {
    // Slot and parameter indices are 16 bits wide: 70 000 slots wrapped around silently.
    let names = |prefix: &str, n: usize| -> String {
        let v: Vec<String> = (0..n).map(|i| format!("{prefix}{i}")).collect();
        v.join(", ")
    };
    let (diags, _) = load_and_run(&format!("template t({})\n", names("s", 70_000)));
    assert_eq!(
        diags,
        ["r.rules:1:10: error: expected at most 1024 slots in a template, found 70000"]
    );
    let (diags, _) = load_and_run(&format!("function f({}) = 1\n", names("?p", 2_000)));
    assert_eq!(
        diags,
        ["r.rules:1:10: error: expected at most 1024 parameters of a function, found 2000"]
    );
    let (diags, _) = load_and_run(&format!("template t({})\n", names("s", 1024)));
    assert!(diags.is_empty(), "{diags:?}");
}

#[test]
fn columns_count_characters_on_long_lines() {
    // Columns are counted on from the previous token (the count from the line start made a
    // 1 MB line take seconds); they still count characters, not bytes.
    let pad = "\"é🦀\" ".repeat(20_000);
    let src = format!("rule r when test {pad}\u{0} then halt\nrule s when test § then halt\n");
    let (_, diags) = parse("r.rules", &src);
    let diags: Vec<String> = diags.iter().map(|d| d.to_string()).collect();
    let col = 18 + pad.chars().count();
    for expected in [
        format!("r.rules:1:{col}: error: expected a token, found character '\\0'"),
        "r.rules:2:18: error: expected a token, found character '§'".to_string(),
    ] {
        assert!(diags.contains(&expected), "{expected} in {diags:?}");
    }
}

#[test]
fn a_backslash_at_the_end_of_a_line_does_not_swallow_the_newline() {
    // `"a\` before a newline escaped the newline: the string ran on into the next line, and
    // every later diagnostic named the line before its own.
    let src = "rule r when test \"a\\\nrule s kind oops when test 1 then halt\n";
    let (_, diags) = parse("r.rules", src);
    let diags: Vec<String> = diags.iter().map(|d| d.to_string()).collect();
    assert_eq!(
        diags,
        [
            "r.rules:1:18: error: expected a closing `\"`, found end of line",
            "r.rules:2:1: error: expected a condition or `then`, found `rule`",
            "r.rules:2:13: error: expected a rule kind (`action`, `parameter`, `classify`, \
             `update`, `general`), found `oops`",
        ]
    );
}
