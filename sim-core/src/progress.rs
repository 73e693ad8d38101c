//! The progress bar on the terminal, and printing beside it: log lines go
//! through [`suspended`] so that they print above the bar instead of
//! breaking it (a suite's warnings mid-run, a run's).

use std::sync::Mutex;

/// The bar on screen now (the latest shown).
static SHOWN: Mutex<Option<indicatif::ProgressBar>> = Mutex::new(None);

/// Registers `bar` as the one on screen (hidden bars are not registered).
pub fn show(bar: indicatif::ProgressBar) -> indicatif::ProgressBar {
    if !bar.is_hidden()
        && let Ok(mut shown) = SHOWN.lock()
    {
        *shown = Some(bar.clone());
    }
    bar
}

/// Runs `f` with the bar on screen cleared, then redraws it.
pub fn suspended<R>(f: impl FnOnce() -> R) -> R {
    let bar = SHOWN.lock().ok().and_then(|b| b.clone()).filter(|b| !b.is_finished());
    match bar {
        Some(b) => b.suspend(f),
        None => f(),
    }
}
