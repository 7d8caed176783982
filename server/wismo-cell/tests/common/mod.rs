//! Shared pieces of the cell's integration tests.

pub mod peer;
pub mod space_lab;
