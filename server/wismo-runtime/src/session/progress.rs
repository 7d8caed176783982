//! The progress of the action under way, from the cell's control steps to the session's event
//! stream.
//!
//! The cell calls its tap at every control step (100 Hz in a gross motion); [`ProgressTap`]
//! keeps the action's identity (set by [`super::RecordedCell`] around each action) and turns
//! a step into a [`ProgressDto`] at most once per [`PROGRESS_PERIOD_S`] of simulated time. The
//! reports go to a sink the session's worker installs once the session runs live: a resumed
//! session replaying its log reports nothing (those actions are history, their events are
//! published afterwards).

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use wismo_cell::{Action, MotionSample};
use wismo_robot::{KinematicState, Robot, kinematic_state};

use crate::wire::{PROGRESS_PERIOD_S, ProgressDto};

/// Where progress reports go.
pub type ProgressSink = Box<dyn FnMut(ProgressDto) + Send>;

/// The progress reporting of one session's cell (clones share it).
#[derive(Clone)]
pub struct ProgressTap {
    inner: Arc<Mutex<Tracker>>,
}

struct Tracker {
    robot: Robot,
    sink: Option<ProgressSink>,
    action: Option<Current>,
    /// The newest report of the action under way (none between actions).
    latest: Option<ProgressDto>,
}

/// The action under way.
struct Current {
    index: usize,
    kind: &'static str,
    target: String,
    /// Simulated time of the last report, seconds.
    reported_s: Option<f64>,
    /// The branch the last report was on.
    branch: Option<KinematicState>,
}

impl ProgressTap {
    /// Reports nothing until a sink is set; `robot` places the tool and names the branch.
    pub fn new(robot: Robot) -> ProgressTap {
        ProgressTap {
            inner: Arc::new(Mutex::new(Tracker {
                robot,
                sink: None,
                action: None,
                latest: None,
            })),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Tracker> {
        // Only the session's thread writes it; a panic there leaves at worst a stale report.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// From now on reports go to `sink`.
    pub fn set_sink(&self, sink: ProgressSink) {
        self.lock().sink = Some(sink);
    }

    /// Action number `index` (0-based) starts.
    pub fn begin(&self, index: usize, action: &Action) {
        let target = match action {
            Action::GrossMotion { target } | Action::FineMotion { target, .. } => {
                target.name.clone()
            }
            Action::Locate { around, .. } => around.name.clone(),
            _ => String::new(),
        };
        let mut t = self.lock();
        t.latest = None;
        t.action = Some(Current {
            index,
            kind: action.kind(),
            target,
            reported_s: None,
            branch: None,
        });
    }

    /// The action under way has ended.
    pub fn end(&self) {
        let mut t = self.lock();
        t.action = None;
        t.latest = None;
    }

    /// The newest report of the action under way.
    pub fn latest(&self) -> Option<ProgressDto> {
        self.lock().latest.clone()
    }

    /// One control step: reported when the period since the last report has passed (the
    /// first step of a motion always), never at the motion's last step.
    pub fn sample(&self, s: &MotionSample) {
        let mut guard = self.lock();
        let t = &mut *guard;
        let (Some(sink), Some(current), Some(p)) = (t.sink.as_mut(), t.action.as_mut(), s.progress)
        else {
            return;
        };
        let total_s = p.end_s - p.started_s;
        let elapsed_s = s.time_s - p.started_s;
        // The motion's end is the action's own event; a zero-length motion has no progress.
        if total_s <= 1e-9 || elapsed_s <= 0.0 || elapsed_s >= total_s - 1e-9 {
            return;
        }
        // The tolerance keeps the control step's rounding (steps a little under 10 ms) from
        // costing a whole step of delay.
        if current
            .reported_s
            .is_some_and(|r| s.time_s - r < PROGRESS_PERIOD_S - 1e-9)
        {
            return;
        }
        let branch = kinematic_state(&t.robot, &s.joints);
        let report = ProgressDto {
            action_index: current.index,
            action: current.kind,
            target: current.target.clone(),
            fraction: elapsed_s / total_s,
            elapsed_s,
            total_s,
            time_s: s.time_s,
            tool_m: t.robot.tool_pose(&s.joints).translation.vector.into(),
            wrist_m: t.robot.wrist_centre(&s.joints).coords.into(),
            branch: (current.branch != Some(branch)).then(|| branch.name()),
            replans: p.replans,
        };
        current.reported_s = Some(s.time_s);
        current.branch = Some(branch);
        sink(report.clone());
        t.latest = Some(report);
    }
}
