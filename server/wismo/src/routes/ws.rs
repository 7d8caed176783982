//! What a session's event stream (`/api/sessions/{id}/events`, `/api/teach/{id}/events`) does
//! with what a client sends.
//!
//! A client may drive the session over its stream: `{"command": "step" | "run" | "pause" |
//! "abort", "operator": "ann", "request": "7"}` (`operator` and `request` optional; `request`
//! is the client's tag, echoed). Commands are robot control, so the upgrade must have carried
//! `Authorization: Bearer <token>`. When the session starts the command (a step: when its
//! action starts), a numbered `command_started` event with the tag goes onto the stream — the
//! acknowledgement, on every client's stream, before the action's own events and the `status`
//! that ends it. Once the command is done its sender alone gets an unnumbered `{"kind":
//! "reply", "request", "command", "ok", "state" | "error" + "status"}`, after the events the
//! command produced. A refused command is only that reply.
//!
//! Anything else — text that is not such a command, binary — is answered with a JSON error
//! and the stream is closed (policy violation); an oversized message (over the upgrade's
//! `max_message_size`) or a broken connection ends it. Reading keeps a client that floods the
//! stream from filling the server's buffers unread.

use std::sync::Arc;

use axum::extract::ws::{CloseFrame, Message, WebSocket, close_code};
use tokio::sync::{broadcast, mpsc};

use wismo_runtime::error::AppError;
use wismo_runtime::session::{Announce, Command, Handle, Reply};
use wismo_runtime::wire::CommandMessage;

/// Largest message a client may send on an event stream.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// Longest request tag a client may give a command.
pub const MAX_REQUEST_TAG_BYTES: usize = 128;

/// One thing for the stream to send: the session's next item, or the reply to a command of
/// this client (after every item its command produced).
pub(crate) enum Outgoing<T> {
    /// From the session's stream.
    Stream(Result<T, broadcast::error::RecvError>),
    /// A reply, as JSON text.
    Reply(String),
}

/// The commands of one stream's client.
pub(crate) struct Commands {
    handle: Arc<Handle>,
    /// The upgrade carried the access token.
    authorized: bool,
    replies_tx: mpsc::UnboundedSender<String>,
    replies: mpsc::UnboundedReceiver<String>,
    /// A reply waiting until the items before it are sent.
    pending: Option<String>,
}

impl Commands {
    /// The commands of a client of `handle`'s stream.
    pub(crate) fn new(handle: Arc<Handle>, authorized: bool) -> Commands {
        let (replies_tx, replies) = mpsc::unbounded_channel();
        Commands {
            handle,
            authorized,
            replies_tx,
            replies,
            pending: None,
        }
    }
}

/// The next thing to send, answering what the client sends meanwhile; `None` when the stream
/// is over.
pub(crate) async fn next_event<T: Clone>(
    socket: &mut WebSocket,
    rx: &mut broadcast::Receiver<T>,
    commands: &mut Commands,
) -> Option<Outgoing<T>> {
    loop {
        if commands.pending.is_some() {
            // The worker publishes a command's events before it replies: whatever the stream
            // holds now goes out before the reply.
            match rx.try_recv() {
                Ok(item) => return Some(Outgoing::Stream(Ok(item))),
                Err(broadcast::error::TryRecvError::Lagged(n)) => {
                    return Some(Outgoing::Stream(Err(broadcast::error::RecvError::Lagged(
                        n,
                    ))));
                }
                Err(_) => return commands.pending.take().map(Outgoing::Reply),
            }
        }
        tokio::select! {
            e = rx.recv() => return Some(Outgoing::Stream(e)),
            Some(reply) = commands.replies.recv() => commands.pending = Some(reply),
            incoming = socket.recv() => {
                if !answer_input(socket, incoming, commands).await {
                    return None;
                }
            }
        }
    }
}

/// Handles one incoming message; `false` when the stream is over.
async fn answer_input(
    socket: &mut WebSocket,
    incoming: Option<Result<Message, axum::Error>>,
    commands: &mut Commands,
) -> bool {
    match incoming {
        None | Some(Err(_) | Ok(Message::Close(_))) => false,
        // Pings are answered by the WebSocket layer.
        Some(Ok(Message::Ping(_) | Message::Pong(_))) => true,
        Some(Ok(Message::Text(text))) => match serde_json::from_str::<CommandMessage>(&text) {
            Ok(m) => {
                start_command(m, commands);
                true
            }
            Err(e) => {
                refuse(
                    socket,
                    &format!(
                        "not a command ({e}): send {{\"command\": \"step\" | \"run\" | \
                         \"pause\" | \"abort\", \"operator\"?, \"request\"?}}, or use REST"
                    ),
                )
                .await;
                false
            }
        },
        Some(Ok(Message::Binary(_))) => {
            refuse(socket, "binary messages are not commands").await;
            false
        }
    }
}

/// Answers a message that is no command and closes the stream.
async fn refuse(socket: &mut WebSocket, message: &str) {
    let error = serde_json::json!({ "error": message });
    let _ = socket.send(Message::Text(error.to_string().into())).await;
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code: close_code::POLICY,
            reason: "not a command".into(),
        })))
        .await;
}

/// The reply of a refused or finished command.
fn reply_text(m: &CommandMessage, result: Result<Reply, AppError>) -> String {
    let v = match result {
        Ok(reply) => {
            let state = match reply {
                Reply::Session(doc) => Some(doc.state),
                Reply::Proposal(_)
                | Reply::Fault(_)
                | Reply::Agenda(_)
                | Reply::Firings(_)
                | Reply::Situation(..)
                | Reply::Warnings(_) => None,
            };
            serde_json::json!({
                "kind": "reply",
                "request": m.request,
                "command": m.command,
                "ok": true,
                "state": state,
            })
        }
        Err(e) => serde_json::json!({
            "kind": "reply",
            "request": m.request,
            "command": m.command,
            "ok": false,
            "status": e.status(),
            "error": e.to_string(),
        }),
    };
    v.to_string()
}

/// Sends a command to the session; its reply comes back through `commands.replies`.
fn start_command(m: CommandMessage, commands: &Commands) {
    let refused = |m: &CommandMessage, e: AppError| {
        let _ = commands.replies_tx.send(reply_text(m, Err(e)));
    };
    if !commands.authorized {
        return refused(
            &m,
            AppError::Unauthorized(
                "commands on the event stream need the upgrade to carry \
                 `Authorization: Bearer <token>`"
                    .into(),
            ),
        );
    }
    if m.request
        .as_ref()
        .is_some_and(|r| r.len() > MAX_REQUEST_TAG_BYTES)
    {
        return refused(
            &m,
            AppError::BadField {
                field: "request".into(),
                message: format!("at `request`: longer than {MAX_REQUEST_TAG_BYTES} bytes"),
            },
        );
    }
    let command = match m.command.as_str() {
        "step" => Command::Step,
        "run" => Command::Run,
        "pause" => Command::Pause,
        "abort" => Command::Abort,
        other => {
            let message = format!(
                "at `command`: `{other}` is not a stream command (step, run, pause, abort; \
                 the others go over REST)"
            );
            return refused(
                &m,
                AppError::BadField {
                    field: "command".into(),
                    message,
                },
            );
        }
    };
    // Queued here, on the stream's own task: a command that starts now has its
    // `command_started` on the stream before this task sends anything else.
    let announce = Announce {
        request: m.request.clone(),
    };
    let answer = match commands
        .handle
        .send(m.operator.clone(), command, Some(announce))
    {
        Ok(answer) => answer,
        Err(e) => return refused(&m, e),
    };
    let id = commands.handle.id;
    let replies = commands.replies_tx.clone();
    tokio::spawn(async move {
        let result = answer
            .await
            .unwrap_or_else(|_| Err(AppError::internal(format!("session {id} stopped"))));
        let _ = replies.send(reply_text(&m, result));
    });
}
