//! Refusals of the instruction dialog in plain words, for the person at the field.
//!
//! The planning crate's refusals are precise for programs: a JSON path (`params[0].value.number`)
//! and a reason written with the parameter's name as code (`` `force_n` must be > 0 N and at
//! most 200 N (…), found -50 ``). The API keeps both (`field`, `error`); this module adds the
//! sentence a person reads next to the field: the parameter in words, the limit and the value
//! with units, no paths and no code (`Grip force must be more than 0 N and at most 200 N (…);
//! you entered -50 N.`).

/// The parameter names the dialog offers, in words.
fn words(name: &str) -> String {
    match name {
        "force_n" => "Grip force".to_owned(),
        "force_limit_n" => "The force guard".to_owned(),
        "max_torque_nm" => "The torque limit".to_owned(),
        "radius_m" => "The search radius".to_owned(),
        "turns" => "Turns".to_owned(),
        "target" => "The target".to_owned(),
        "object" => "The object".to_owned(),
        other => {
            // Another parameter of the rule language, its unit suffix dropped: `width_m` → `Width`.
            let base = ["_nm", "_n", "_m", "_rad", "_s"]
                .iter()
                .find_map(|suffix| other.strip_suffix(suffix))
                .unwrap_or(other);
            sentence_case(&base.replace('_', " "))
        }
    }
}

/// The refusal `reason` of the field at `field` in plain words. Code-quoted names become
/// words, a number bound becomes "must be more than … and at most …; you entered …" with the
/// unit, an offset's axis is named; what this does not recognise keeps its own sentence, without
/// the backticks.
pub fn refusal(field: &str, reason: &str) -> String {
    if let Some(text) = number_bound(reason) {
        return text;
    }
    let mut text = unquote(reason);
    if let Some(axis) = offset_axis(field) {
        text = format!("Offset {axis}: {text}");
    } else if field.starts_with("corrections[") {
        text = format!("Correction {}: {text}", index(field).map_or(1, |i| i + 1));
    }
    sentence(&text)
}

/// `` `force_n` must be > 0 N and at most 200 N (the gripper's force limit), found -50 ``.
fn number_bound(reason: &str) -> Option<String> {
    let rest = reason.strip_prefix('`')?;
    let (name, rest) = rest.split_once("` must be > ")?;
    let (lo_unit, rest) = rest.split_once(" and at most ")?;
    let (hi_unit, rest) = rest.split_once(" (")?;
    let (why, found) = rest.split_once("), found ")?;
    let unit = hi_unit.split_once(' ').map_or("", |(_, u)| u);
    let found = found.trim().replace('-', "−");
    Some(format!(
        "{} must be more than {lo_unit} and at most {hi_unit} ({why}); you entered {found}{}.",
        words(name),
        if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        }
    ))
}

/// Code-quoted parameter names as words (lower case inside a sentence), other quoted names
/// (objects, positions, attributes) plain.
fn unquote(reason: &str) -> String {
    let mut out = String::new();
    for (i, part) in reason.split('`').enumerate() {
        // Odd pieces were inside backticks.
        if i % 2 == 1 && is_parameter(part) {
            let word = words(part);
            if out.trim().is_empty() {
                out.push_str(&word);
            } else {
                out.push_str(&word.to_lowercase());
            }
        } else {
            out.push_str(part);
        }
    }
    out
}

/// Whether `name` is one of the parameters [`words`] names.
fn is_parameter(name: &str) -> bool {
    matches!(
        name,
        "force_n" | "force_limit_n" | "max_torque_nm" | "radius_m" | "turns" | "target" | "object"
    )
}

/// The axis of an offset field (`params[1].value.position.offset_m[2]` → `z`).
fn offset_axis(field: &str) -> Option<&'static str> {
    let tail = field.split("offset_m[").nth(1)?;
    match tail.chars().next()? {
        '0' => Some("x"),
        '1' => Some("y"),
        '2' => Some("z"),
        _ => None,
    }
}

/// The first index of a field path (`corrections[2].value` → 2).
fn index(field: &str) -> Option<usize> {
    let (_, rest) = field.split_once('[')?;
    rest.split_once(']')?.0.parse().ok()
}

/// `text` with a capital first letter.
fn sentence_case(text: &str) -> String {
    let mut chars = text.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// Starts with a capital and ends with a full stop.
fn sentence(text: &str) -> String {
    let mut out = sentence_case(text.trim());
    if !out.is_empty() && !out.ends_with(['.', '!', '?']) {
        out.push('.');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::refusal;

    #[track_caller]
    fn check(field: &str, reason: &str, expect: &str) {
        let text = refusal(field, reason);
        assert_eq!(text, expect);
        assert!(!text.contains('`') && !text.contains("params["), "{text}");
    }

    #[test]
    fn a_number_out_of_bounds_names_the_limit_and_the_value_with_units() {
        check(
            "params[0].value.number",
            "`force_n` must be > 0 N and at most 200 N (the gripper's force limit), found -50",
            "Grip force must be more than 0 N and at most 200 N (the gripper's force limit); \
             you entered −50 N.",
        );
        check(
            "params[1].value.number",
            "`radius_m` must be > 0 m and at most 0.3 m (the search range), found 2",
            "The search radius must be more than 0 m and at most 0.3 m (the search range); \
             you entered 2 m.",
        );
    }

    #[test]
    fn other_refusals_lose_their_code_quotes() {
        check(
            "params[0].value.position.offset_m[2]",
            "offsets must be finite",
            "Offset z: offsets must be finite.",
        );
        check(
            "params[0].value.position.of",
            "no object `probe_9` in the world",
            "No object probe_9 in the world.",
        );
        check(
            "corrections[1].value",
            "`probe_1.location` must be one of rack_1, freezer",
            "Correction 2: probe_1.location must be one of rack_1, freezer.",
        );
    }
}
