//! Shared pieces of the cell's integration tests.

pub mod peer;
