//! The two roles an agent can have. Each keeps only the state its role needs and gets the
//! shared [`Ctx`](crate::ctx::Ctx) on every call; the control loop dispatches to them.

pub(crate) mod follower;
pub(crate) mod master;
