//! What stands between the library and Python at every call: Rust panics
//! become `RuntimeError`s, a busy or broken object says so, and library
//! messages are put in the Python API's words.
//!
//! pyo3 turns a panic that reaches its trampoline into `PanicException`, a
//! `BaseException` that `except Exception` does not catch, so a bug would take
//! a user's whole training loop down. Every method of the extension runs its
//! body through [`guarded`] instead.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Mutex, MutexGuard, TryLockError};

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Runs `f`, turning a panic into a `RuntimeError` that names `what` (the
/// class and method) and says that the object cannot be trusted any more.
pub(crate) fn guarded<T>(what: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        Err(PyRuntimeError::new_err(format!(
            "{what}: internal error in cpsbench ({msg}); this object is unusable now, create a new one \
             (and please report the inputs that led here)"
        )))
    })
}

/// Locks `m` without waiting: a call that finds the object busy (another
/// thread is inside a call on it) or poisoned (an earlier call panicked
/// halfway) gets a `RuntimeError` instead of a deadlock or a half-updated state.
///
/// Only for calls that hold the GIL: waiting here while holding it would
/// block the thread that holds the lock if that thread needs the GIL back.
pub(crate) fn try_lock<'a, T>(m: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    m.try_lock().map_err(|e| match e {
        TryLockError::WouldBlock => PyRuntimeError::new_err(format!(
            "{what} is in use by another thread; calls on one object must not overlap \
             (give each thread its own env, or take turns with a lock)"
        )),
        TryLockError::Poisoned(_) => broken(what),
    })
}

/// Locks `m`, waiting for another thread's call to finish. Only for code that
/// runs with the GIL released (inside `Python::detach`), so the holder can
/// always take the GIL back and finish.
pub(crate) fn lock_detached<'a, T>(m: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    m.lock().map_err(|_| broken(what))
}

fn broken(what: &str) -> PyErr {
    PyRuntimeError::new_err(format!(
        "{what} is unusable: an earlier call on it failed with an internal error; create a new one"
    ))
}

/// A library message in the Python API's words: the library's errors are
/// written for the command line (`use --backend rapier`, `--record: …`), and
/// a Python user passed keywords, not flags.
pub(crate) fn user_words(msg: &str) -> String {
    let mut out = msg
        .replace("--backend rapier", "backend=\"rapier\"")
        .replace("--backend reference", "backend=\"reference\"")
        .replace("--record:", "record:")
        .replace("(--disturb, --perturb)", "(disturbances=, perturbations=)")
        .replace("(--level)", "(level=)");
    // The library counts table entries from 1 (`faults: fault 2 (…)`); a
    // Python list is indexed from 0, as the Python side's own messages are.
    for (option, entry) in [
        ("faults", "fault"),
        ("disturbances", "disturbance"),
        ("perturbations", "perturbation"),
    ] {
        out = python_index(&out, &format!("{option}: {entry} "), option);
    }
    out
}

/// Rewrites every `{prefix}N` (N counted from 1) as `{option}[N-1]`.
fn python_index(msg: &str, prefix: &str, option: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(at) = rest.find(prefix) {
        let after = &rest[at + prefix.len()..];
        let digits = after.len() - after.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        match after[..digits].parse::<usize>() {
            Ok(n) if n >= 1 => {
                out.push_str(&rest[..at]);
                out.push_str(&format!("{option}[{}]", n - 1));
                rest = &after[digits..];
            }
            _ => {
                out.push_str(&rest[..at + prefix.len()]);
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}
