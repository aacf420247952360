//! The viewer's WebSocket (`/ws`): the newest published frame sent each
//! time the page has acknowledged the last, and the page's messages read
//! between them and passed to the run ([`super::protocol`]). A message
//! over [`MAX_MESSAGE`] closes the socket; a page that stops reading
//! loses its socket after 10 s; neither touches the server.

use super::protocol::{self, Command, Incoming};
use super::Published;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, RwLock};
use std::time::Duration;
use tungstenite::Message;

/// Largest WebSocket message the page may send (bytes).
const MAX_MESSAGE: usize = 64 * 1024;

/// Serve one WebSocket on `stream` (its handshake still unread) until the
/// page closes it, it fails, or the server stops.
pub(super) fn serve(
    stream: TcpStream,
    published: &RwLock<Published>,
    commands: &mpsc::Sender<Command>,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let mut ws = match tungstenite::accept_with_config(stream, Some(config)) {
        Ok(ws) => ws,
        Err(_) => return Ok(()),
    };
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(20)))?;
    // A page that stops reading loses its socket, not the server a thread.
    ws.get_ref()
        .set_write_timeout(Some(Duration::from_secs(10)))?;
    let mut acked = true;
    let mut sent = 0u64;
    while !stop.load(Ordering::SeqCst) {
        match ws.read() {
            Ok(Message::Text(text)) => {
                if let Some(reply) = on_message(text.as_str(), commands, &mut acked) {
                    if ws.send(Message::text(reply)).is_err() {
                        break;
                    }
                }
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => break,
        }
        if acked {
            match send_newest(&mut ws, published, sent) {
                Ok(Some(number)) => {
                    sent = number;
                    acked = false;
                }
                Ok(None) => {}
                Err(_) => break,
            }
        }
    }
    let _ = ws.close(None);
    Ok(())
}

/// Send the newest frame (its stats line, then the frame) if it is newer
/// than frame number `sent`; its number when sent.
fn send_newest(
    ws: &mut tungstenite::WebSocket<TcpStream>,
    published: &RwLock<Published>,
    sent: u64,
) -> Result<Option<u64>, tungstenite::Error> {
    let (number, frame, stats) = {
        let p = published.read().unwrap_or_else(|e| e.into_inner());
        (p.number, p.frame.clone(), p.stats.clone())
    };
    if number <= sent {
        return Ok(None);
    }
    ws.send(Message::text(stats.as_str()))?;
    ws.send(Message::binary(frame.as_slice().to_vec()))?;
    Ok(Some(number))
}

/// Act on one message of the page; the text to answer, if any.
fn on_message(text: &str, commands: &mpsc::Sender<Command>, acked: &mut bool) -> Option<String> {
    let stopped = || Some(protocol::error("the run has stopped"));
    match protocol::parse(text) {
        Err(e) => Some(protocol::error(&e)),
        Ok(Incoming::Ack) => {
            *acked = true;
            None
        }
        Ok(Incoming::Command(command)) => commands.send(command).err().and_then(|_| stopped()),
        Ok(Incoming::Controls(v)) => {
            let (reply, answer) = mpsc::channel();
            if commands.send(Command::Controls(v, reply)).is_err() {
                return stopped();
            }
            Some(match answer.recv_timeout(Duration::from_secs(30)) {
                Ok(result) => protocol::controls_answer(result),
                Err(_) => protocol::error("the run did not answer"),
            })
        }
    }
}
