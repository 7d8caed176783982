//! What the read-only event streams (`/api/sessions/{id}/events`, `/api/teach/{id}/events`) do
//! with what a client sends: commands go over REST, so a text or binary message is answered with
//! a JSON error and the stream is closed (policy violation); an oversized message (over the
//! upgrade's `max_message_size`) or a broken connection ends it. Reading keeps a client that
//! floods the stream from filling the server's buffers unread.

use axum::extract::ws::{CloseFrame, Message, WebSocket, close_code};
use tokio::sync::broadcast;

/// Largest message a client may send on an event stream.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// The next event to send, answering what the client sends meanwhile; `None` when the stream
/// is over.
pub(crate) async fn next_event<T: Clone>(
    socket: &mut WebSocket,
    rx: &mut broadcast::Receiver<T>,
) -> Option<Result<T, broadcast::error::RecvError>> {
    loop {
        tokio::select! {
            e = rx.recv() => return Some(e),
            incoming = socket.recv() => {
                if !answer_input(socket, incoming).await {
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
) -> bool {
    match incoming {
        None | Some(Err(_) | Ok(Message::Close(_))) => false,
        // Pings are answered by the WebSocket layer.
        Some(Ok(Message::Ping(_) | Message::Pong(_))) => true,
        Some(Ok(Message::Text(_) | Message::Binary(_))) => {
            let error = serde_json::json!({
                "error": "this event stream is read-only: send commands over REST"
            });
            let _ = socket.send(Message::Text(error.to_string().into())).await;
            let _ = socket
                .send(Message::Close(Some(CloseFrame {
                    code: close_code::POLICY,
                    reason: "read-only stream".into(),
                })))
                .await;
            false
        }
    }
}
