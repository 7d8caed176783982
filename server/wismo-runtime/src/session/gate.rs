//! Whether a command starts the moment it is sent, so that its sender can announce the start.
//!
//! A stream command's acknowledgement (`command_started`) says that the command runs. The
//! worker can always announce it, but then the acknowledgement waits until the session thread
//! gets a core — on a busy machine, among other sessions' threads simulating motions unpaced.
//! So the worker opens a *gate* whenever it waits for its next command with every event
//! published and nothing queued, and leaves in it what a start depends on (the controller,
//! whether the session is between actions or has ended). A sender that finds the gate open and
//! the command starting announces the start itself, closes the gate and queues the command
//! marked as announced, all under the gate's lock: the event is numbered before anything the
//! command does, exactly as if the worker had sent it, and no other command can slip in between.
//! Any command queued closes the gate; otherwise (the worker busy, commands queued, the command
//! refused or only perhaps starting) the worker decides and announces as before.

use wismo_cell::ActionLevel;
use wismo_planning::{InstructionSession, Status, TeachState};

use super::Command;

/// What decides whether a driving command starts now.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(super) struct StartState {
    /// Who controls the session.
    controller: Option<String>,
    /// Between two actions: a step or run starts now.
    paused: bool,
    /// Nothing more can happen.
    ended: bool,
}

impl StartState {
    /// The session as it stands.
    pub(super) fn of<A: ActionLevel>(session: &InstructionSession<A>) -> StartState {
        StartState {
            controller: session.controller().map(str::to_owned),
            paused: *session.state() == TeachState::Cycle(Status::Paused),
            ended: session.state().is_final(),
        }
    }

    /// Who drives a command that names `operator` (or none), if anyone may: the named
    /// operator, else the REST client (`api`) of a session nobody controls.
    pub(super) fn driver(&self, operator: Option<&str>) -> Option<String> {
        match (operator, &self.controller) {
            (Some(o), _) => Some(o.to_owned()),
            (None, None) => Some("api".to_owned()),
            (None, Some(_)) => None,
        }
    }

    /// Whether `cmd` from `op` passes the session's checks and starts now (so that announcing
    /// its start never precedes a refusal): the driver may drive, and a step or run finds the
    /// session between actions, an abort one that has not ended.
    pub(super) fn will_start(&self, cmd: &Command, op: &str) -> bool {
        let may_drive = self.controller.as_deref().is_none_or(|c| c == op);
        may_drive
            && match cmd {
                Command::Step | Command::Run => self.paused,
                Command::Pause => true,
                Command::Abort => !self.ended,
                _ => false,
            }
    }
}

/// The gate between a session's senders and its worker.
#[derive(Debug, Default)]
pub(super) struct Gate {
    /// The worker waits for a command, everything it did published, and none is queued.
    open: bool,
    /// What the session was when the worker opened the gate.
    state: StartState,
}

impl Gate {
    /// The worker waits for its next command; `state` is the session's.
    pub(super) fn open(&mut self, state: StartState) {
        self.open = true;
        self.state = state;
    }

    /// The worker takes a command. It takes the gate's lock to do so, so that a start its
    /// sender announced is on the stream before the worker does anything.
    pub(super) fn took(&mut self) {
        self.open = false;
    }

    /// A command is queued; `announce` asks whether its sender may announce its start now,
    /// and the answer is its driver. Any queued command closes the gate: until the worker
    /// opens it again, the worker decides.
    pub(super) fn queue(
        &mut self,
        cmd: &Command,
        operator: Option<&str>,
        announce: bool,
    ) -> Option<String> {
        let starts = (announce && self.open)
            .then(|| self.state.driver(operator))
            .flatten()
            .filter(|op| self.state.will_start(cmd, op));
        self.open = false;
        starts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paused(controller: Option<&str>) -> StartState {
        StartState {
            controller: controller.map(str::to_owned),
            paused: true,
            ended: false,
        }
    }

    #[test]
    fn an_idle_paused_session_lets_its_controller_announce_one_step() {
        let mut gate = Gate::default();
        gate.open(paused(Some("ann")));
        assert_eq!(
            gate.queue(&Command::Step, Some("ann"), true),
            Some("ann".into())
        );
        // Closed until the worker has taken it and opened again.
        assert_eq!(gate.queue(&Command::Step, Some("ann"), true), None);
        gate.took();
        assert_eq!(
            gate.queue(&Command::Step, Some("ann"), true),
            None,
            "closed while the worker works"
        );
        gate.took();
        gate.took();
        gate.open(paused(Some("ann")));
        assert_eq!(
            gate.queue(&Command::Step, Some("ann"), true),
            Some("ann".into())
        );
    }

    #[test]
    fn the_worker_decides_what_may_be_refused_or_is_not_announced() {
        let mut gate = Gate::default();
        // Another operator, or nobody named while ann controls: refused by the worker.
        gate.open(paused(Some("ann")));
        assert_eq!(gate.queue(&Command::Step, Some("bob"), true), None);
        gate.open(paused(Some("ann")));
        assert_eq!(gate.queue(&Command::Step, None, true), None);
        // Not asked to announce (REST): queued, and the gate no longer lets a step through.
        gate.open(paused(Some("ann")));
        assert_eq!(gate.queue(&Command::Step, Some("ann"), false), None);
        assert_eq!(gate.queue(&Command::Step, Some("ann"), true), None);
        // Not between actions (asking): a step may still start once the worker has tried
        // the library's newest rules, which only it knows.
        let asking = StartState {
            paused: false,
            ..paused(None)
        };
        gate.open(asking.clone());
        assert_eq!(gate.queue(&Command::Step, None, true), None);
        gate.open(asking);
        assert_eq!(gate.queue(&Command::Pause, None, true), Some("api".into()));
    }

    #[test]
    fn a_gate_the_worker_never_opened_announces_nothing() {
        let mut gate = Gate::default();
        assert_eq!(gate.queue(&Command::Abort, None, true), None);
    }
}
