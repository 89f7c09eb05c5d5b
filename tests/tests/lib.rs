//! End-to-end tests: the real `armada` binary, run as a separate process.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod agents;
mod cli_basics;
mod cli_calibrate;
mod cli_commands;
mod cli_kinematics;
mod cli_plan;
mod disturbances;
mod drivers;
mod holds;
mod hostile;
mod launch;
mod live;
mod mixed;
mod netns;
mod open_cell;
mod rtde;
mod seam;
mod security;
