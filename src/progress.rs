//! Progress displays of the `cube` command (indicatif): a bar for closed
//! loops, sweeps and grids, a spinner with a message for Ipopt's stages.
//! Drawn on a terminal only, so piped output stays clean; hidden with
//! `--quiet`.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

fn target(quiet: bool) -> ProgressDrawTarget {
    if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    }
}

/// A bar over `total` units of `what` (e.g. simulated seconds).
pub fn bar(what: &str, total: f64, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some((total * 10.0).round().max(1.0) as u64), target(quiet));
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {msg} ({elapsed})").expect("a valid template").progress_chars("#> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

/// Update a [`bar`] to `done` of `total`.
pub fn set(bar: &ProgressBar, done: f64, total: f64) {
    bar.set_position((done * 10.0).round() as u64);
    bar.set_message(format!("{done:.1}/{total:.1}"));
}

/// A counting bar over `total` items.
pub fn counter(what: &str, total: usize, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total as u64), target(quiet));
    bar.set_style(ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} ({elapsed})").expect("a valid template").progress_chars("#> "));
    bar.set_prefix(what.to_string());
    bar
}

/// A spinner with a message (Ipopt's stages and iterations).
pub fn spinner(quiet: bool) -> ProgressBar {
    let s = ProgressBar::with_draw_target(None, target(quiet));
    s.set_style(ProgressStyle::with_template("{spinner} {msg}").expect("a valid template"));
    s.enable_steady_tick(Duration::from_millis(120));
    s
}
