//! The stage spinner on stderr.

/// The stage spinner: hidden with `--quiet`, and by indicatif when stderr is not a terminal.
pub struct Spinner(pub indicatif::ProgressBar);

impl Spinner {
    /// A running spinner, or a hidden one when `quiet`.
    pub fn new(quiet: bool) -> Spinner {
        if quiet {
            return Spinner(indicatif::ProgressBar::hidden());
        }
        let pb =
            indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}") {
            pb.set_style(style);
        }
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        Spinner(pb)
    }
}

impl autorig::pipeline::Progress for Spinner {
    fn stage(&self, name: &str) {
        self.0.set_message(name.to_string());
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        // An error on the way out must not leave a half-drawn line above its message.
        self.0.finish_and_clear();
    }
}
