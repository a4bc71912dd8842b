//! Progress bars that show on a terminal and stay silent otherwise.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `len` items; hidden when stderr is not a terminal (indicatif's default).
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{msg:12} [{bar:40}] {pos}/{len} {elapsed}") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}
