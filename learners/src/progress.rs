//! Terminal progress bar: environment steps, steps/s, mean return and success rate.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar over environment steps (hidden when `visible` is false, e.g. in tests).
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar over `total_env_steps`, starting at `start` (resumed runs), drawn on stderr when
    /// `visible`.
    pub fn new(total_env_steps: u64, start: u64, visible: bool) -> Self {
        let bar = ProgressBar::with_draw_target(
            Some(total_env_steps),
            if visible {
                ProgressDrawTarget::stderr()
            } else {
                ProgressDrawTarget::hidden()
            },
        );
        let style = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar.set_position(start);
        Self { bar }
    }

    /// Moves the bar to `env_steps` and shows throughput, mean return and success rate (fraction).
    pub fn update(&self, env_steps: u64, steps_per_s: f64, mean_return: f64, success_rate: f64) {
        self.bar.set_position(env_steps);
        self.bar.set_message(format!(
            "| {steps_per_s:.0} steps/s | return {mean_return:.2} | success {:.1}%",
            100.0 * success_rate
        ));
    }

    /// Completes the bar.
    pub fn finish(&self) {
        self.bar.finish();
    }
}
