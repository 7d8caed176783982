//! The limits every API request is held to. They sit below both the router, which applies them,
//! and the OpenAPI document, which states them, so that neither imports the other.

use std::time::Duration;

/// Largest request body the API reads: plans and rule files are a few kilobytes.
pub const MAX_BODY_BYTES: usize = 256 * 1024;
/// Longest time one API request may take (planning and setting up a cell included).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);
