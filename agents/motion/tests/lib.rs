//! Integration tests of armada-motion (one test binary, one module per topic).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod cells;
mod common;
mod constraint;
mod laws;
mod paths;
mod planning;
mod preflight;
mod vectors;
