//! Integration tests of armada-figures (one test binary, one module per topic).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod builders;
mod charts;
mod plan;
mod xml;
