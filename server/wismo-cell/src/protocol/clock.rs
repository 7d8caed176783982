//! The driver's clock as the link sees it: the stamps of the driver's joint states against
//! the wall-clock instants they came in at, so that the client knows how fast the driver's
//! clock runs and where it stands now, not only where the message the client last read had
//! it (the client may read behind what has come).

use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How far back the rate is taken over, wall-clock time.
const WINDOW: Duration = Duration::from_millis(250);

/// A pause longer than this between two stamps (the driver's clock standing, or the link
/// stalled) starts the window again.
const GAP: Duration = Duration::from_millis(50);

/// The shortest wall-clock span a rate is taken over: shorter spans are dominated by how the
/// messages were batched on the link.
const MIN_SPAN: Duration = Duration::from_millis(5);

/// The stamps that came in, and the rate they show.
#[derive(Debug, Default)]
struct Watch {
    /// Instants and stamps of the window, oldest first.
    samples: std::collections::VecDeque<(Instant, f64)>,
    /// The latest rate measured over a long enough span, driver seconds per wall second.
    rate: Option<f64>,
}

/// The driver's clock as observed, shared by the link's thread (which notes every stamp as it
/// comes in) and the client (which reads the estimate).
#[derive(Clone, Debug, Default)]
pub(super) struct DriverClock(Arc<Mutex<Watch>>);

impl DriverClock {
    /// A stamp that came in now.
    pub(super) fn note(&self, stamp_s: f64) {
        let now = Instant::now();
        let mut w = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(&(at, s)) = w.samples.back() {
            if stamp_s == s {
                // The same instant again (a feedback after its joint state): nothing new.
                return;
            }
            if stamp_s < s || now.duration_since(at) > GAP {
                // The clock stood (or the link stalled): a new window, from here.
                w.samples.clear();
            }
        }
        w.samples.push_back((now, stamp_s));
        while w
            .samples
            .front()
            .is_some_and(|&(at, _)| now.duration_since(at) > WINDOW)
        {
            w.samples.pop_front();
        }
        if let (Some(&(w0, s0)), Some(&(w1, s1))) = (w.samples.front(), w.samples.back()) {
            let span = w1.duration_since(w0);
            if span >= MIN_SPAN && s1 > s0 {
                w.rate = Some((s1 - s0) / span.as_secs_f64());
            }
        }
    }

    /// The rate (driver seconds per wall second; 1 until one is measured) and the driver's
    /// time now: the newest stamp plus the rate times the wall time since it came, while the
    /// clock is seen running (the newest stamp itself when it is not, or none without one).
    pub(super) fn estimate(&self) -> (f64, Option<f64>) {
        let w = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let rate = w.rate.unwrap_or(1.0);
        let now_s = w.samples.back().map(|&(at, s)| {
            let since = at.elapsed();
            if w.samples.len() > 1 && since <= GAP {
                s + rate * since.as_secs_f64()
            } else {
                s
            }
        });
        (rate, now_s)
    }
}
