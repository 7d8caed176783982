//! The instruction log: every demonstration stored immutably as an append-only sequence of
//! records, one JSON line each with a CRC-32 of the record, so that a reader can tell a torn
//! last record (a crash mid-append) from corruption, and recover everything acknowledged.
//!
//! Line format (stable): `{"crc":"<8 hex digits>","rec":<record JSON>}\n`, where the CRC is
//! over the bytes of `<record JSON>` exactly as written. Record JSON has sorted keys. This
//! module encodes and decodes; the server does the file IO (append + fsync per acknowledged
//! step).

use serde_json::{Map, Value as J, json};
use wismo_action::{ArmedFault, Failure, FailureCause, FaultKind};
use wismo_robot::{Operation, Point3, Vec3};

use crate::recorder::RecorderKind;
use crate::state::{StateFact, StateValue};
use crate::taught::{Involved, ParamValue};

/// One record of the instruction log.
#[derive(Clone, Debug, PartialEq)]
pub enum Record {
    /// The session began: what it runs, and the initial symbolic state.
    Started {
        /// Session id.
        session: String,
        /// World name.
        world: String,
        /// The operation plan.
        plan: Vec<Operation>,
        /// Which recorder generalises.
        recorder: RecorderKind,
        /// The initial symbolic state.
        initial: Vec<StateFact>,
    },
    /// An operator took or released control of the arm.
    Control {
        /// Who.
        operator: String,
        /// Took (true) or released (false).
        taken: bool,
    },
    /// The rules chose and executed an action.
    Auto {
        /// Operation index.
        operation: usize,
        /// The rule that chose it.
        rule: String,
        /// Action type.
        action: String,
        /// Parameters as model values.
        params: Vec<(String, StateValue)>,
        /// How it ended.
        outcome: String,
        /// State changes of the classification.
        changes: Vec<StateFact>,
        /// Why the action failed, if it did (absent in logs written before causes were kept).
        failure: Option<Failure>,
    },
    /// The operator taught an action and confirmed (or corrected) its classification.
    Taught {
        /// Operation index.
        operation: usize,
        /// Who.
        operator: String,
        /// Action type.
        action: String,
        /// Parameters relative to the objects.
        params: Vec<(String, ParamValue)>,
        /// How it ended.
        outcome: String,
        /// The sensor batch in short: name → value.
        sensor: Vec<(String, StateValue)>,
        /// The classification the rules proposed.
        proposed: Vec<StateFact>,
        /// The operator's corrections (empty: confirmed as proposed).
        corrections: Vec<StateFact>,
        /// The symbolic state after, for checking a replay.
        state_after: Vec<StateFact>,
    },
    /// The last taught step was undone.
    Undone {
        /// Operation index.
        operation: usize,
        /// Who.
        operator: String,
    },
    /// The rules generated from a demonstration were accepted.
    Accepted {
        /// Operation index.
        operation: usize,
        /// Who.
        operator: String,
        /// Class of `?g` the rules were generalised to.
        gripped_class: String,
        /// Class of `?t`.
        target_class: String,
        /// Whether equivalent rules were merged.
        merge: bool,
        /// Whether conflicting learned rules were replaced.
        replace: bool,
        /// Time stamp given by the caller.
        at: String,
        /// The rules installed (names).
        rules: Vec<String>,
    },
    /// The rules generated from a demonstration were rejected.
    Rejected {
        /// Operation index.
        operation: usize,
        /// Who.
        operator: String,
    },
    /// A fault was armed in the cell after `at_action` actions of the session: a replay arms
    /// it at the same point.
    FaultArmed {
        /// Actions the session had executed when the fault was armed.
        at_action: usize,
        /// The fault.
        fault: ArmedFault,
    },
    /// The operator followed the workbench's prediction: the substrategy's rules (lifted to
    /// the operation where needed) run from here on.
    Followed {
        /// Operation index.
        operation: usize,
        /// Who.
        operator: String,
        /// The substrategy followed.
        substrategy: String,
        /// The rule that predicted the action.
        rule: String,
    },
    /// The session ended.
    Finished {
        /// Final status name.
        status: String,
    },
    /// The rule set the session runs on, by the library's names (right after `started`; a log
    /// without it ran on the teaching rule set).
    RuleSet {
        /// The names (`rules/handling/classify.rules`, `rules/learned`, …).
        rules: Vec<String>,
    },
}

/// The rule set a log's session ran on, if the log names it.
pub fn rule_set_of(records: &[Record]) -> Option<Vec<String>> {
    records.iter().find_map(|r| match r {
        Record::RuleSet { rules } => Some(rules.clone()),
        _ => None,
    })
}

fn value_json(v: &StateValue) -> J {
    match v {
        StateValue::Sym(s) => json!({"sym": s}),
        StateValue::Int(i) => json!({"int": i}),
        StateValue::Float(f) => json!({"float": f}),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => json!({"pos": {"kind": kind, "object": object, "offset_m": offset_m}}),
    }
}

fn facts_json(fs: &[StateFact]) -> J {
    J::Array(
        fs.iter()
            .map(|f| json!({"subject": f.subject, "attribute": f.attribute, "value": value_json(&f.value)}))
            .collect(),
    )
}

fn named_values_json(vs: &[(String, StateValue)]) -> J {
    J::Array(vs.iter().map(|(n, v)| json!([n, value_json(v)])).collect())
}

fn param_json(p: &ParamValue) -> J {
    match p {
        ParamValue::Position { kind, of, offset_m } => {
            json!({"position": {"kind": kind, "of": of.name(), "offset_m": offset_m}})
        }
        ParamValue::Number(x) => json!({"number": x}),
        ParamValue::Attribute {
            of,
            attribute,
            factor,
        } => json!({"attribute": {"of": of.name(), "attribute": attribute, "factor": factor}}),
    }
}

fn failure_json(f: &Option<Failure>) -> J {
    match f {
        Some(f) => json!({"cause": f.cause.name(), "reason": f.reason}),
        None => J::Null,
    }
}

fn failure_of(o: &Map<String, J>) -> Result<Option<Failure>, String> {
    match o.get("failure") {
        None | Some(J::Null) => Ok(None),
        Some(J::Object(f)) => Ok(Some(Failure {
            cause: FailureCause::from_name(&str_of(f, "cause")?).ok_or("unknown failure cause")?,
            reason: str_of(f, "reason")?,
        })),
        Some(_) => Err("`failure` must be an object or null".into()),
    }
}

fn fault_json(f: &ArmedFault) -> J {
    let v = |x: &Vec3| json!([x.x, x.y, x.z]);
    let mut o = json!({"object": f.object, "kind": f.kind.name()});
    match &f.kind {
        FaultKind::Missing | FaultKind::Slip => {}
        FaultKind::Displaced { offset_m } => o["offset_m"] = v(offset_m),
        FaultKind::Obstacle { centre_m, size_m } => {
            o["position_m"] = v(&centre_m.coords);
            o["size_m"] = v(size_m);
        }
    }
    o
}

fn vec3_of(o: &Map<String, J>, k: &str) -> Result<Vec3, String> {
    let a = arr_of(o, k)?;
    let x = |i: usize| a.get(i).and_then(J::as_f64).ok_or(format!("`{k}`"));
    Ok(Vec3::new(x(0)?, x(1)?, x(2)?))
}

fn fault_of(j: &J) -> Result<ArmedFault, String> {
    let o = j.as_object().ok_or("a fault is an object")?;
    let kind = match str_of(o, "kind")?.as_str() {
        "missing" => FaultKind::Missing,
        "slip" => FaultKind::Slip,
        "displaced" => FaultKind::Displaced {
            offset_m: vec3_of(o, "offset_m")?,
        },
        "obstacle" => FaultKind::Obstacle {
            centre_m: Point3::from(vec3_of(o, "position_m")?),
            size_m: vec3_of(o, "size_m")?,
        },
        other => return Err(format!("unknown fault kind `{other}`")),
    };
    Ok(ArmedFault {
        object: str_of(o, "object")?,
        kind,
    })
}

fn op_json(o: &Operation) -> J {
    json!([o.operator, o.gripped, o.target])
}

impl Record {
    /// The record as JSON (sorted keys).
    pub fn to_json(&self) -> J {
        match self {
            Record::Started {
                session,
                world,
                plan,
                recorder,
                initial,
            } => json!({"type": "started", "session": session, "world": world,
                "plan": plan.iter().map(op_json).collect::<Vec<_>>(),
                "recorder": recorder.name(), "initial": facts_json(initial)}),
            Record::Control { operator, taken } => {
                json!({"type": "control", "operator": operator, "taken": taken})
            }
            Record::Auto {
                operation,
                rule,
                action,
                params,
                outcome,
                changes,
                failure,
            } => {
                let mut j = json!({"type": "auto", "operation": operation, "rule": rule,
                    "action": action, "params": named_values_json(params), "outcome": outcome,
                    "changes": facts_json(changes)});
                // Only when there is one, so that logs of sessions without failures read as
                // they always did.
                if failure.is_some() {
                    j["failure"] = failure_json(failure);
                }
                j
            }
            Record::Taught {
                operation,
                operator,
                action,
                params,
                outcome,
                sensor,
                proposed,
                corrections,
                state_after,
            } => json!({"type": "taught", "operation": operation, "operator": operator,
                "action": action,
                "params": params.iter().map(|(n, p)| json!([n, param_json(p)])).collect::<Vec<_>>(),
                "outcome": outcome, "sensor": named_values_json(sensor),
                "proposed": facts_json(proposed), "corrections": facts_json(corrections),
                "state_after": facts_json(state_after)}),
            Record::Undone {
                operation,
                operator,
            } => json!({"type": "undone", "operation": operation, "operator": operator}),
            Record::Accepted {
                operation,
                operator,
                gripped_class,
                target_class,
                merge,
                replace,
                at,
                rules,
            } => json!({"type": "accepted", "operation": operation, "operator": operator,
                "gripped_class": gripped_class, "target_class": target_class, "merge": merge,
                "replace": replace, "at": at, "rules": rules}),
            Record::Rejected {
                operation,
                operator,
            } => json!({"type": "rejected", "operation": operation, "operator": operator}),
            Record::FaultArmed { at_action, fault } => {
                json!({"type": "fault_armed", "at_action": at_action, "fault": fault_json(fault)})
            }
            Record::Followed {
                operation,
                operator,
                substrategy,
                rule,
            } => json!({"type": "followed", "operation": operation, "operator": operator,
                "substrategy": substrategy, "rule": rule}),
            Record::Finished { status } => json!({"type": "finished", "status": status}),
            Record::RuleSet { rules } => json!({"type": "rule_set", "rules": rules}),
        }
    }

    /// Reads a record from its JSON.
    pub fn from_json(j: &J) -> Result<Record, String> {
        let o = j.as_object().ok_or("a record is an object")?;
        let ty = str_of(o, "type")?;
        Ok(match ty.as_str() {
            "started" => Record::Started {
                session: str_of(o, "session")?,
                world: str_of(o, "world")?,
                plan: arr_of(o, "plan")?
                    .iter()
                    .map(|x| {
                        let a = x.as_array().filter(|a| a.len() == 3).ok_or("operation")?;
                        let s = |i: usize| a[i].as_str().map(str::to_owned).ok_or("operation");
                        Ok(Operation {
                            operator: s(0)?,
                            gripped: s(1)?,
                            target: s(2)?,
                        })
                    })
                    .collect::<Result<_, &str>>()?,
                recorder: RecorderKind::from_name(&str_of(o, "recorder")?)
                    .ok_or("unknown recorder")?,
                initial: facts_of(o, "initial")?,
            },
            "control" => Record::Control {
                operator: str_of(o, "operator")?,
                taken: o.get("taken").and_then(J::as_bool).ok_or("taken")?,
            },
            "auto" => Record::Auto {
                operation: usize_of(o, "operation")?,
                rule: str_of(o, "rule")?,
                action: str_of(o, "action")?,
                params: named_values_of(o, "params")?,
                outcome: str_of(o, "outcome")?,
                changes: facts_of(o, "changes")?,
                failure: failure_of(o)?,
            },
            "taught" => Record::Taught {
                operation: usize_of(o, "operation")?,
                operator: str_of(o, "operator")?,
                action: str_of(o, "action")?,
                params: arr_of(o, "params")?
                    .iter()
                    .map(|x| {
                        let a = x.as_array().filter(|a| a.len() == 2).ok_or("param")?;
                        Ok((
                            a[0].as_str().ok_or("param name")?.to_owned(),
                            param_of(&a[1])?,
                        ))
                    })
                    .collect::<Result<_, String>>()?,
                outcome: str_of(o, "outcome")?,
                sensor: named_values_of(o, "sensor")?,
                proposed: facts_of(o, "proposed")?,
                corrections: facts_of(o, "corrections")?,
                state_after: facts_of(o, "state_after")?,
            },
            "undone" => Record::Undone {
                operation: usize_of(o, "operation")?,
                operator: str_of(o, "operator")?,
            },
            "accepted" => Record::Accepted {
                operation: usize_of(o, "operation")?,
                operator: str_of(o, "operator")?,
                gripped_class: str_of(o, "gripped_class")?,
                target_class: str_of(o, "target_class")?,
                merge: o.get("merge").and_then(J::as_bool).ok_or("merge")?,
                replace: o.get("replace").and_then(J::as_bool).ok_or("replace")?,
                at: str_of(o, "at")?,
                rules: arr_of(o, "rules")?
                    .iter()
                    .map(|x| x.as_str().map(str::to_owned).ok_or("rule name"))
                    .collect::<Result<_, _>>()?,
            },
            "rejected" => Record::Rejected {
                operation: usize_of(o, "operation")?,
                operator: str_of(o, "operator")?,
            },
            "fault_armed" => Record::FaultArmed {
                at_action: usize_of(o, "at_action")?,
                fault: fault_of(o.get("fault").ok_or("`fault` is missing")?)?,
            },
            "followed" => Record::Followed {
                operation: usize_of(o, "operation")?,
                operator: str_of(o, "operator")?,
                substrategy: str_of(o, "substrategy")?,
                rule: str_of(o, "rule")?,
            },
            "finished" => Record::Finished {
                status: str_of(o, "status")?,
            },
            "rule_set" => Record::RuleSet {
                rules: arr_of(o, "rules")?
                    .iter()
                    .map(|x| x.as_str().map(str::to_owned).ok_or("a rule set name"))
                    .collect::<Result<_, _>>()?,
            },
            other => return Err(format!("unknown record type `{other}`")),
        })
    }
}

fn str_of(o: &Map<String, J>, k: &str) -> Result<String, String> {
    o.get(k)
        .and_then(J::as_str)
        .map(str::to_owned)
        .ok_or_else(|| format!("`{k}` must be a string"))
}

fn usize_of(o: &Map<String, J>, k: &str) -> Result<usize, String> {
    o.get(k)
        .and_then(J::as_u64)
        .map(|x| x as usize)
        .ok_or_else(|| format!("`{k}` must be a count"))
}

fn arr_of<'a>(o: &'a Map<String, J>, k: &str) -> Result<&'a Vec<J>, String> {
    o.get(k)
        .and_then(J::as_array)
        .ok_or_else(|| format!("`{k}` must be an array"))
}

fn value_of(j: &J) -> Result<StateValue, String> {
    let o = j.as_object().ok_or("value")?;
    if let Some(s) = o.get("sym").and_then(J::as_str) {
        return Ok(StateValue::Sym(s.to_owned()));
    }
    if let Some(i) = o.get("int").and_then(J::as_i64) {
        return Ok(StateValue::Int(i));
    }
    if let Some(f) = o.get("float").and_then(J::as_f64) {
        return Ok(StateValue::Float(f));
    }
    let p = o.get("pos").and_then(J::as_object).ok_or("value kind")?;
    Ok(StateValue::Pos {
        kind: str_of(p, "kind")?,
        object: str_of(p, "object")?,
        offset_m: offset_of(p)?,
    })
}

fn offset_of(p: &Map<String, J>) -> Result<[f64; 3], String> {
    let a = arr_of(p, "offset_m")?;
    let x = |i: usize| a.get(i).and_then(J::as_f64).ok_or("offset_m");
    Ok([x(0)?, x(1)?, x(2)?])
}

fn involved_of(p: &Map<String, J>) -> Result<Involved, String> {
    match str_of(p, "of")?.as_str() {
        "gripped" => Ok(Involved::Gripped),
        "target" => Ok(Involved::Target),
        other => Err(format!("`of` must be gripped or target, found `{other}`")),
    }
}

fn param_of(j: &J) -> Result<ParamValue, String> {
    let o = j.as_object().ok_or("param value")?;
    if let Some(p) = o.get("position").and_then(J::as_object) {
        return Ok(ParamValue::Position {
            kind: str_of(p, "kind")?,
            of: involved_of(p)?,
            offset_m: offset_of(p)?,
        });
    }
    if let Some(x) = o.get("number").and_then(J::as_f64) {
        return Ok(ParamValue::Number(x));
    }
    let p = o
        .get("attribute")
        .and_then(J::as_object)
        .ok_or("param kind")?;
    Ok(ParamValue::Attribute {
        of: involved_of(p)?,
        attribute: str_of(p, "attribute")?,
        factor: p.get("factor").and_then(J::as_f64).ok_or("factor")?,
    })
}

fn facts_of(o: &Map<String, J>, k: &str) -> Result<Vec<StateFact>, String> {
    arr_of(o, k)?
        .iter()
        .map(|f| {
            let f = f.as_object().ok_or("fact")?;
            Ok(StateFact {
                subject: str_of(f, "subject")?,
                attribute: str_of(f, "attribute")?,
                value: value_of(f.get("value").ok_or("value")?)?,
            })
        })
        .collect()
}

fn named_values_of(o: &Map<String, J>, k: &str) -> Result<Vec<(String, StateValue)>, String> {
    arr_of(o, k)?
        .iter()
        .map(|x| {
            let a = x.as_array().filter(|a| a.len() == 2).ok_or("named value")?;
            Ok((a[0].as_str().ok_or("name")?.to_owned(), value_of(&a[1])?))
        })
        .collect()
}

const PREFIX: &str = "{\"crc\":\"";
const MIDDLE: &str = "\",\"rec\":";

/// One log line for a record, with its checksum and the final newline.
pub fn encode_record(record: &Record) -> String {
    let rec = record.to_json().to_string();
    let crc = crc32fast::hash(rec.as_bytes());
    format!("{PREFIX}{crc:08x}{MIDDLE}{rec}}}\n")
}

fn decode_line(line: &str) -> Result<Record, String> {
    let rest = line.strip_prefix(PREFIX).ok_or("no checksum")?;
    if rest.len() < 8 + MIDDLE.len() {
        return Err("short line".into());
    }
    let (crc, rest) = rest.split_at(8);
    let rec = rest
        .strip_prefix(MIDDLE)
        .and_then(|r| r.strip_suffix('}'))
        .ok_or("malformed line")?;
    let want = u32::from_str_radix(crc, 16).map_err(|_| "bad checksum digits")?;
    if crc32fast::hash(rec.as_bytes()) != want {
        return Err("checksum mismatch".into());
    }
    let j: J = serde_json::from_str(rec).map_err(|e| e.to_string())?;
    Record::from_json(&j)
}

/// What the reader found at the end of the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogTail {
    /// Bytes of complete, valid records (truncate the file here before appending again).
    pub valid_len: usize,
    /// Bytes after them: a torn last record (0 if the log ended cleanly).
    pub torn_bytes: usize,
}

/// A log that cannot be trusted: a bad record followed by good ones is not a torn append.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "instruction log line {line}: {reason} (and valid records follow, so this is not a torn last record)"
)]
pub struct LogDecodeError {
    /// 1-based line.
    pub line: usize,
    /// Why the line is bad.
    pub reason: String,
}

/// Decodes a log: every complete valid record, and where the valid part ends. A torn or bad
/// *last* record (a crash during its append, before it was acknowledged) is dropped and
/// reported in the tail; a bad record with good ones after it is an error.
pub fn decode_log(bytes: &[u8]) -> Result<(Vec<Record>, LogTail), LogDecodeError> {
    let mut records = Vec::new();
    let mut pos = 0usize;
    let mut bad: Option<(usize, String, usize)> = None;
    let mut line_no = 0usize;
    while pos < bytes.len() {
        line_no += 1;
        let end = bytes[pos..].iter().position(|b| *b == b'\n');
        let (line, next) = match end {
            Some(e) => (&bytes[pos..pos + e], pos + e + 1),
            None => (&bytes[pos..], bytes.len()),
        };
        let parsed = match (end, std::str::from_utf8(line)) {
            (None, _) => Err("no newline: torn".to_owned()),
            (Some(_), Ok(text)) => decode_line(text),
            (Some(_), Err(_)) => Err("not UTF-8".to_owned()),
        };
        match parsed {
            Ok(r) => {
                if let Some((line, reason, _)) = bad.take() {
                    return Err(LogDecodeError { line, reason });
                }
                records.push(r);
            }
            Err(reason) => {
                if bad.is_none() {
                    bad = Some((line_no, reason, pos));
                }
            }
        }
        pos = next;
    }
    let valid_len = bad.map_or(bytes.len(), |(_, _, at)| at);
    Ok((
        records,
        LogTail {
            valid_len,
            torn_bytes: bytes.len() - valid_len,
        },
    ))
}
