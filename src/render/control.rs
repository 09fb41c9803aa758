//! Long renders: stopping one ([`Cancel`], [`Interrupted`]) and saying how it goes
//! ([`Progress`]).
//!
//! Both renderers work in units they can stop between: the GPU path between tile
//! submissions (a submission always runs to its fence, so Vulkan is torn down with no
//! work in flight), the CPU reference between pixels. Neither returns a partial image.
//!
//! Progress goes to stderr and only for work that turns out long: once a render has
//! run for [`ESTIMATE_AFTER`], one line gives the estimated run time, extrapolated from
//! the share of samples done so far; the GPU path renders its tiles in a spread order
//! (see `gpu::spread_order`), so that share is a sample of the whole image rather
//! than its top rows. After that, a progress bar when stderr is a terminal, otherwise
//! a plain line every [`LINE_EVERY`].
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A flag a caller sets to stop a render (from a signal handler, another thread, or
/// before the render starts); clones share it.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    pub fn new() -> Cancel {
        Cancel::default()
    }

    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// `Err(Interrupted)` once cancelled.
    pub fn check(&self) -> Result<(), Interrupted> {
        if self.is_cancelled() {
            Err(Interrupted)
        } else {
            Ok(())
        }
    }
}

/// A render stopped through its [`Cancel`] before it finished; there is no image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("interrupted: the render was stopped before it finished")]
pub struct Interrupted;

/// How long a render runs before its estimate is printed (shorter ones say nothing).
pub const ESTIMATE_AFTER: Duration = Duration::from_secs(2);
/// Interval of the plain progress lines when stderr is not a terminal.
pub const LINE_EVERY: Duration = Duration::from_secs(30);
/// Estimates of less than this much remaining time are not worth a line.
const WORTH_SAYING: Duration = Duration::from_secs(5);

/// Counts the samples a render has done and reports on stderr (see the module
/// documentation). Shared by the threads of the CPU reference.
pub struct Progress {
    enabled: bool,
    what: &'static str,
    total: u64,
    done: AtomicU64,
    start: Instant,
    state: Mutex<State>,
}

struct State {
    /// When the last report (estimate, bar update or line) was considered.
    last_check: Instant,
    last_line: Instant,
    /// Set once the estimate has been printed: from then on, progress is shown.
    shown: bool,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    /// `total`: samples (pixels × samples per pixel) in the whole render.
    pub fn new(enabled: bool, what: &'static str, total: u64) -> Progress {
        let now = Instant::now();
        Progress {
            enabled,
            what,
            total: total.max(1),
            done: AtomicU64::new(0),
            start: now,
            state: Mutex::new(State {
                last_check: now,
                last_line: now,
                shown: false,
                bar: None,
            }),
        }
    }

    /// A progress that never prints.
    pub fn hidden() -> Progress {
        Progress::new(false, "", 1)
    }

    /// Records `samples` more done; prints if it is time to.
    pub fn advance(&self, samples: u64) {
        let done = self.done.fetch_add(samples, Ordering::Relaxed) + samples;
        if !self.enabled {
            return;
        }
        // Another thread reporting right now is enough.
        let Ok(mut st) = self.state.try_lock() else {
            return;
        };
        let now = Instant::now();
        if now - st.last_check < Duration::from_millis(100) {
            return;
        }
        st.last_check = now;
        let elapsed = now - self.start;
        if done >= self.total || elapsed < ESTIMATE_AFTER {
            return;
        }
        let share = done as f64 / self.total as f64;
        let remaining = elapsed.mul_f64((1.0 - share) / share.max(1e-12));
        if !st.shown {
            if remaining < WORTH_SAYING {
                return;
            }
            st.shown = true;
            st.last_line = now;
            eprintln!(
                "{}: estimated {} in all, {} to go (extrapolated from {} of the samples in {})",
                self.what,
                duration(elapsed + remaining),
                duration(remaining),
                percent(share),
                duration(elapsed)
            );
            if std::io::stderr().is_terminal() {
                let bar = indicatif::ProgressBar::new(self.total).with_style(
                    indicatif::ProgressStyle::with_template(&format!(
                        "{} {{bar:40}} {{percent}} % [{{elapsed}} < {{eta}}]",
                        self.what
                    ))
                    .expect("valid template"),
                );
                bar.set_position(done);
                st.bar = Some(bar);
            }
            return;
        }
        if let Some(bar) = &st.bar {
            bar.set_position(done);
        } else if now - st.last_line >= LINE_EVERY {
            st.last_line = now;
            eprintln!(
                "{}: {:.1} % done, {} elapsed, about {} to go",
                self.what,
                share * 100.0,
                duration(elapsed),
                duration(remaining)
            );
        }
    }

    /// Samples recorded so far.
    pub fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }

    /// Clears the bar (if one was drawn).
    pub fn finish(&self) {
        if let Ok(mut st) = self.state.lock() {
            if let Some(bar) = st.bar.take() {
                bar.finish_and_clear();
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A share as a percentage with two significant digits at least: "12.34 %", "0.0031 %".
fn percent(share: f64) -> String {
    let p = share * 100.0;
    if p >= 0.01 || p == 0.0 {
        format!("{p:.2} %")
    } else {
        format!("{p:.1e} %")
    }
}

/// "2 h 05 min", "3 min 07 s", "12.5 s".
pub fn duration(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else if s < 86400.0 * 2.0 {
        format!(
            "{} h {:02} min",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else {
        format!("{:.1} days", s / 86400.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_well() {
        assert_eq!(duration(Duration::from_secs_f64(12.46)), "12.5 s");
        assert_eq!(duration(Duration::from_secs(187)), "3 min 07 s");
        assert_eq!(duration(Duration::from_secs(7500)), "2 h 05 min");
        assert_eq!(duration(Duration::from_secs(86400 * 3)), "3.0 days");
    }

    #[test]
    fn progress_counts_from_every_thread() {
        let p = Progress::hidden();
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| (0..1000).for_each(|_| p.advance(3)));
            }
        });
        assert_eq!(p.done(), 12000);
    }

    #[test]
    fn cancel_is_shared_by_clones() {
        let c = Cancel::new();
        assert_eq!(c.check(), Ok(()));
        c.clone().cancel();
        assert_eq!(c.check(), Err(Interrupted));
    }
}
