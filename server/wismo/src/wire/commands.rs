//! What clients send to drive a session: commands on an event stream.

use serde::Deserialize;

/// A command sent on an event stream.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMessage {
    pub command: String,
    #[serde(default)]
    pub operator: Option<String>,
    #[serde(default)]
    pub request: Option<String>,
}
