//! The instruction log: every demonstration stored immutably as an append-only sequence of
//! records, one JSON line each with a CRC-32 of the record, so that a reader can tell a torn
//! last record (a crash mid-append) from corruption, and recover everything acknowledged.
//!
//! Line format (stable): `{"crc":"<8 hex digits>","rec":<record JSON>}\n`, where the CRC is
//! over the bytes of `<record JSON>` exactly as written. Record JSON has sorted keys. This
//! module encodes and decodes; the server does the file IO (append + fsync per acknowledged
//! step).
//!
//! The record JSON is [`Record`]'s serde form. The domain values a record holds (facts,
//! parameters, faults, failures) are written through their log forms below, so that the
//! domain types stay free of serde and the on-disk shape is spelled out in one place. With the
//! `schema` feature, [`Record`] is also a `utoipa::ToSchema` (the server's session document
//! lists the records).

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use wismo_action::{ArmedFault, Failure, FailureCause, FaultKind};
use wismo_robot::{Operation, Point3, Vec3};

use crate::recorder::RecorderKind;
use crate::state::{StateFact, StateValue};
use crate::taught::ParamValue;

/// One record of the instruction log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Record {
    /// The session began: what it runs, and the initial symbolic state.
    Started {
        /// Session id.
        session: String,
        /// World name.
        world: String,
        /// The operation plan.
        #[serde(with = "form")]
        #[cfg_attr(feature = "schema", schema(value_type = Vec<(String, String, String)>))]
        plan: Vec<Operation>,
        /// Which recorder generalises.
        #[serde(with = "form")]
        #[cfg_attr(feature = "schema", schema(value_type = String))]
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
        #[cfg_attr(feature = "schema", schema(value_type = Vec<(String, StateValue)>))]
        params: Vec<(String, StateValue)>,
        /// How it ended.
        outcome: String,
        /// State changes of the classification.
        changes: Vec<StateFact>,
        /// Why the action failed, if it did (absent when it did not, and in logs written before
        /// causes were kept).
        #[serde(default, skip_serializing_if = "Option::is_none", with = "form")]
        #[cfg_attr(feature = "schema", schema(value_type = Option<LogFailure>))]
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
        #[cfg_attr(feature = "schema", schema(value_type = Vec<(String, ParamValue)>))]
        params: Vec<(String, ParamValue)>,
        /// How it ended.
        outcome: String,
        /// The sensor batch in short: name → value.
        #[cfg_attr(feature = "schema", schema(value_type = Vec<(String, StateValue)>))]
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
        #[serde(with = "form")]
        #[cfg_attr(feature = "schema", schema(value_type = LogFault))]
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

/// How a domain value is written in the log: converted to a serde type (its log form) and
/// read back from it.
trait Form: Sized {
    /// The log form.
    type Logged: Serialize + for<'de> Deserialize<'de>;
    /// The value's log form.
    fn logged(&self) -> Self::Logged;
    /// The value a log form stands for.
    fn from_logged(logged: Self::Logged) -> Result<Self, String>;
}

/// `#[serde(with = "form")]`: a [`Form`] field through its log form.
mod form {
    use super::*;

    pub(super) fn serialize<T: Form, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
        value.logged().serialize(s)
    }

    pub(super) fn deserialize<'de, T: Form, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::from_logged(T::Logged::deserialize(d)?).map_err(D::Error::custom)
    }
}

impl<T: Form> Form for Vec<T> {
    type Logged = Vec<T::Logged>;
    fn logged(&self) -> Self::Logged {
        self.iter().map(Form::logged).collect()
    }
    fn from_logged(logged: Self::Logged) -> Result<Self, String> {
        logged.into_iter().map(T::from_logged).collect()
    }
}

impl<T: Form> Form for Option<T> {
    type Logged = Option<T::Logged>;
    fn logged(&self) -> Self::Logged {
        self.as_ref().map(Form::logged)
    }
    fn from_logged(logged: Self::Logged) -> Result<Self, String> {
        logged.map(T::from_logged).transpose()
    }
}

/// A named value: `[name, value]`.
impl<T: Form> Form for (String, T) {
    type Logged = (String, T::Logged);
    fn logged(&self) -> Self::Logged {
        (self.0.clone(), self.1.logged())
    }
    fn from_logged((name, value): Self::Logged) -> Result<Self, String> {
        Ok((name, T::from_logged(value)?))
    }
}

/// An operation: `[operator, gripped, target]`.
impl Form for Operation {
    type Logged = (String, String, String);
    fn logged(&self) -> Self::Logged {
        (
            self.operator.clone(),
            self.gripped.clone(),
            self.target.clone(),
        )
    }
    fn from_logged((operator, gripped, target): Self::Logged) -> Result<Self, String> {
        Ok(Operation {
            operator,
            gripped,
            target,
        })
    }
}

/// A recorder: its name.
impl Form for RecorderKind {
    type Logged = String;
    fn logged(&self) -> Self::Logged {
        self.name().to_owned()
    }
    fn from_logged(name: Self::Logged) -> Result<Self, String> {
        RecorderKind::from_name(&name).ok_or_else(|| format!("unknown recorder `{name}`"))
    }
}

/// Why an action failed, in the log.
#[derive(Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
struct LogFailure {
    /// The cause's name (`collision`, `no_path`, …).
    cause: String,
    /// The controller's words.
    reason: String,
}

impl Form for Failure {
    type Logged = LogFailure;
    fn logged(&self) -> LogFailure {
        LogFailure {
            cause: self.cause.name().to_owned(),
            reason: self.reason.clone(),
        }
    }
    fn from_logged(f: LogFailure) -> Result<Self, String> {
        Ok(Failure {
            cause: FailureCause::from_name(&f.cause)
                .ok_or_else(|| format!("unknown failure cause `{}`", f.cause))?,
            reason: f.reason,
        })
    }
}

/// A fault armed in the cell, in the log: the object, the kind (`missing`, `slip`,
/// `displaced`, `obstacle`) and the kind's vectors.
#[derive(Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
struct LogFault {
    /// The object it concerns (for an obstacle, the box's name).
    object: String,
    /// `missing`, `slip`, `displaced` or `obstacle`.
    kind: String,
    /// A displacement, world frame, metres (`displaced`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    offset_m: Option<[f64; 3]>,
    /// An obstacle's centre, world frame, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    position_m: Option<[f64; 3]>,
    /// An obstacle's edge lengths, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    size_m: Option<[f64; 3]>,
}

impl Form for ArmedFault {
    type Logged = LogFault;
    fn logged(&self) -> LogFault {
        let v = |x: &Vec3| Some([x.x, x.y, x.z]);
        let mut f = LogFault {
            object: self.object.clone(),
            kind: self.kind.name().to_owned(),
            offset_m: None,
            position_m: None,
            size_m: None,
        };
        match &self.kind {
            FaultKind::Missing | FaultKind::Slip => {}
            FaultKind::Displaced { offset_m } => f.offset_m = v(offset_m),
            FaultKind::Obstacle { centre_m, size_m } => {
                f.position_m = v(&centre_m.coords);
                f.size_m = v(size_m);
            }
        }
        f
    }
    fn from_logged(f: LogFault) -> Result<Self, String> {
        let need = |x: Option<[f64; 3]>, k: &str| {
            x.map(|[a, b, c]| Vec3::new(a, b, c))
                .ok_or_else(|| format!("a `{}` fault needs `{k}`", f.kind))
        };
        let kind = match f.kind.as_str() {
            "missing" => FaultKind::Missing,
            "slip" => FaultKind::Slip,
            "displaced" => FaultKind::Displaced {
                offset_m: need(f.offset_m, "offset_m")?,
            },
            "obstacle" => FaultKind::Obstacle {
                centre_m: Point3::from(need(f.position_m, "position_m")?),
                size_m: need(f.size_m, "size_m")?,
            },
            other => return Err(format!("unknown fault kind `{other}`")),
        };
        Ok(ArmedFault {
            object: f.object,
            kind,
        })
    }
}

/// A record's JSON as the log holds it (sorted keys): what [`encode_record`] checksums, and
/// what the server's session document lists.
pub fn record_json(record: &Record) -> String {
    // Through a `Value`, whose maps are sorted: the log's key order whatever the fields' order.
    match serde_json::to_value(record) {
        Ok(v) => v.to_string(),
        // A record holds strings, numbers and lists only: it always has a JSON form.
        Err(e) => unreachable!("a record without JSON form: {e}"),
    }
}

const PREFIX: &str = "{\"crc\":\"";
const MIDDLE: &str = "\",\"rec\":";

/// One log line for a record, with its checksum and the final newline.
pub fn encode_record(record: &Record) -> String {
    let rec = record_json(record);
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
    serde_json::from_str(rec).map_err(|e| e.to_string())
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

    use super::*;

    /// A log line as the log holds it, for a record's JSON text.
    fn line(rec: &str) -> String {
        format!(
            "{PREFIX}{:08x}{MIDDLE}{rec}}}\n",
            crc32fast::hash(rec.as_bytes())
        )
    }

    #[test]
    fn an_old_log_decodes_and_encodes_again_byte_for_byte() {
        // Written by the hand-made encoder this codec replaced.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/logs/session-20261224-000000-teach-1.log"
        );
        let old = std::fs::read_to_string(path).unwrap();
        let (records, tail) = decode_log(old.as_bytes()).unwrap();
        assert_eq!(tail.torn_bytes, 0);
        assert_eq!(records.len(), old.lines().count());
        let again: String = records.iter().map(encode_record).collect();
        assert_eq!(again, old);
    }

    #[test]
    fn records_the_old_log_lacks_read_and_write_as_they_did() {
        // The hand-made encoder's text (sorted keys) of the variants and fields the fixture
        // has not: each reads, and is written back byte for byte.
        for rec in [
            r#"{"action":"grip","changes":[],"failure":{"cause":"contact","reason":"no probe"},"operation":2,"outcome":"failed","params":[["force_n",{"float":20.0}]],"rule":"grasp_probe_03","type":"auto"}"#,
            r#"{"at_action":3,"fault":{"kind":"displaced","object":"probe_2","offset_m":[0.01,0.0,-0.02]},"type":"fault_armed"}"#,
            r#"{"at_action":0,"fault":{"kind":"obstacle","object":"box_1","position_m":[0.5,0.1,1.0],"size_m":[0.1,0.2,0.3]},"type":"fault_armed"}"#,
            r#"{"at_action":1,"fault":{"kind":"missing","object":"probe_1"},"type":"fault_armed"}"#,
            r#"{"operation":1,"operator":"ada","rule":"put_probe_freezer_unit_05","substrategy":"put_probe_freezer_unit","type":"followed"}"#,
            r#"{"status":"completed","type":"finished"}"#,
            r#"{"operation":0,"operator":"ada","type":"rejected"}"#,
            r#"{"action":"fine_motion","corrections":[{"attribute":"at","subject":"robot","value":{"pos":{"kind":"pre","object":"probe_1","offset_m":[0.0,0.0,0.0]}}}],"operation":0,"operator":"ada","outcome":"completed","params":[["target",{"position":{"kind":"pre","of":"target","offset_m":[0.0,0.0,0.0]}}],["force_n",{"attribute":{"attribute":"grip_force_n","factor":2.0,"of":"gripped"}}],["turns",{"number":3.0}]],"proposed":[],"sensor":[],"state_after":[{"attribute":"contents","subject":"freezer","value":{"int":-1}}],"type":"taught"}"#,
        ] {
            let text = line(rec);
            let (records, tail) = decode_log(text.as_bytes()).unwrap();
            assert_eq!((records.len(), tail.torn_bytes), (1, 0), "{rec}");
            assert_eq!(encode_record(&records[0]), text);
        }
    }

    #[test]
    fn old_spellings_still_read() {
        // A failure written as null, and an auto record without one, read as no failure.
        for rec in [
            r#"{"action":"grip","changes":[],"failure":null,"operation":0,"outcome":"completed","params":[],"rule":"r","type":"auto"}"#,
            r#"{"action":"grip","changes":[],"operation":0,"outcome":"completed","params":[],"rule":"r","type":"auto"}"#,
        ] {
            let (records, _) = decode_log(line(rec).as_bytes()).unwrap();
            assert!(
                matches!(&records[..], [Record::Auto { failure: None, .. }]),
                "{records:?}"
            );
        }
    }

    #[test]
    fn bad_records_are_refused_with_a_reason() {
        for (rec, needle) in [
            (r#"{"type":"launched"}"#, "launched"),
            (r#"{"type":"finished"}"#, "status"),
            (
                r#"{"at_action":1,"fault":{"kind":"sideways","object":"p"},"type":"fault_armed"}"#,
                "sideways",
            ),
            (
                r#"{"at_action":1,"fault":{"kind":"displaced","object":"p"},"type":"fault_armed"}"#,
                "offset_m",
            ),
            (
                r#"{"action":"grip","changes":[],"failure":{"cause":"gremlins","reason":""},"operation":0,"outcome":"failed","params":[],"rule":"r","type":"auto"}"#,
                "gremlins",
            ),
        ] {
            // A bad record followed by a good one is an error naming the reason.
            let text = line(rec) + &line(r#"{"status":"completed","type":"finished"}"#);
            let e = decode_log(text.as_bytes()).unwrap_err();
            assert_eq!(e.line, 1);
            assert!(e.reason.contains(needle), "{rec}: {}", e.reason);
        }
    }
}
