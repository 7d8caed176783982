//! Property tests: the parser and loader never panic, whatever the input.

use proptest::prelude::*;

const WORDS: &[&str] = &[
    "rule",
    "when",
    "then",
    "not",
    "test",
    "kind",
    "salience",
    "action",
    "param",
    "set",
    "assert",
    "retract",
    "modify",
    "halt",
    "operation",
    "state",
    "sensor",
    "isa",
    "template",
    "function",
    "facts",
    "class",
    "instance",
    "if",
    "else",
    "let",
    "in",
    "?x",
    "?f",
    "<-",
    "(",
    ")",
    ",",
    ":",
    ".",
    "=",
    "==",
    "<",
    ">",
    "~",
    "&",
    "|",
    "-",
    "+",
    "*",
    "/",
    "1",
    "2.5",
    "\"s\"",
    "robot",
    "at",
    "pre",
    "nil",
    "\n",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn parser_never_panics_on_arbitrary_text(s in "\\PC{0,300}") {
        let _ = wismo_knowledge::load(&[("arb.rules", &s)]);
    }

    #[test]
    fn parser_never_panics_on_token_soup(words in proptest::collection::vec(0..WORDS.len(), 0..80)) {
        let text: Vec<&str> = words.iter().map(|i| WORDS[*i]).collect();
        let text = text.join(" ");
        let loaded = wismo_knowledge::load(&[("soup.rules", &text)]);
        // Whatever parses also prints and re-parses to the same tree.
        let (ast, diags) = wismo_knowledge::parse("soup.rules", &text);
        if diags.is_empty() && loaded.diagnostics.is_empty() {
            let (again, d2) = wismo_knowledge::parse("p", &wismo_knowledge::print(&ast));
            prop_assert!(d2.is_empty());
            prop_assert_eq!(ast, again);
        }
    }
}
