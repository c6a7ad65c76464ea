//! How much the commands print on stdout: `--quiet` (nothing but errors and
//! the flagged-frame summaries, which go to stderr), normal, `--verbose`
//! (also every flagged frame with its time and reason).

use std::sync::atomic::{AtomicU8, Ordering};

/// How much a command prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verbosity {
    /// Errors and flagged-frame summaries only (stderr); no progress bar.
    Quiet,
    /// Progress and one line per stage and trial.
    Normal,
    /// Also every flagged frame with its reason.
    Verbose,
}

static LEVEL: AtomicU8 = AtomicU8::new(Verbosity::Normal as u8);

/// Sets the verbosity of the whole process (the command line does, once).
pub fn set_verbosity(v: Verbosity) {
    LEVEL.store(v as u8, Ordering::Relaxed);
}

/// The verbosity set by [`set_verbosity`] (normal until then).
pub fn verbosity() -> Verbosity {
    match LEVEL.load(Ordering::Relaxed) {
        0 => Verbosity::Quiet,
        1 => Verbosity::Normal,
        _ => Verbosity::Verbose,
    }
}

/// `println!` unless `--quiet`.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        if $crate::log::verbosity() >= $crate::log::Verbosity::Normal {
            println!($($arg)*);
        }
    };
}

/// `println!` with `--verbose` only.
#[macro_export]
macro_rules! detail {
    ($($arg:tt)*) => {
        if $crate::log::verbosity() >= $crate::log::Verbosity::Verbose {
            println!($($arg)*);
        }
    };
}
