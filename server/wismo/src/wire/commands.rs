//! What clients send to drive a session: commands on an event stream.

use serde::Deserialize;

/// A command sent on an event stream.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMessage {
    /// The command (`run`, `step`, `pause`, `choose`, …) with its fields.
    pub command: String,
    /// Who sends it.
    #[serde(default)]
    pub operator: Option<String>,
    /// A tag the reply carries back.
    #[serde(default)]
    pub request: Option<String>,
}
