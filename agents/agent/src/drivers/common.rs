//! Helpers every networked driver and emulator shares: the poison-tolerant lock and the
//! socket-error mapping into [`DriverError::Link`].

use std::sync::{Mutex, MutexGuard};

use super::DriverError;

/// Locks `m`; a panic elsewhere while holding the lock leaves plain data behind, which is
/// still used.
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A closure mapping a socket error into [`DriverError::Link`] saying `what` was being done.
pub(crate) fn link(what: &'static str) -> impl Fn(std::io::Error) -> DriverError {
    move |e: std::io::Error| DriverError::Link {
        what,
        detail: e.to_string(),
    }
}
