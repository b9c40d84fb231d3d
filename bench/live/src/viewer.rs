//! One viewer's thread: the WebSocket handshake (subprotocol `foxglove.websocket.v1`), the
//! hello, the client's subscribe / unsubscribe ops, and its queue written to its socket
//! without ever blocking on it (a viewer that does not read leaves its socket full; its queue
//! then fills and the live thread drops its oldest messages, counted for it alone).

use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{Receiver, TryRecvError};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::protocol::{CloseFrame, WebSocketConfig};
use tungstenite::{Error as WsError, Message, WebSocket};

use super::error::ServeError;
use super::protocol::{message_data, parse_client, status, ClientOp, Hello, MAX_CHANNELS};
use super::{ViewerStats, CLOSE_GRACE, SUBPROTOCOL};

/// One message queued for a viewer: channel index (0..7), log time, the JSON payload (shared by
/// every viewer).
pub(super) struct Frame {
    pub ch: u8,
    pub log_time: u64,
    pub payload: Arc<[u8]>,
}

/// The kernel send buffer of a viewer's socket: fixed (no autotuning to megabytes), so that a
/// viewer that stops reading is noticed within a fraction of a second.
const SEND_BUFFER: libc::c_int = 256 << 10;
/// Messages written between two flushes at most.
const WRITE_BATCH: usize = 256;
/// How long the handshake may take.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// How long the thread sleeps when there is nothing to read or write.
const IDLE: Duration = Duration::from_millis(1);

/// What the live thread and the viewer's thread share.
pub(super) struct ViewerShared {
    addr: SocketAddr,
    /// Bit i: the viewer subscribed to channel i (read by the live thread per message).
    subscribed: AtomicU32,
    pub sent: AtomicU64,
    pub dropped: AtomicU64,
    gone: AtomicBool,
    closing: AtomicBool,
    end: Mutex<String>,
}

impl ViewerShared {
    pub(super) fn new(addr: SocketAddr) -> ViewerShared {
        ViewerShared {
            addr,
            subscribed: AtomicU32::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            gone: AtomicBool::new(false),
            closing: AtomicBool::new(false),
            end: Mutex::new(String::new()),
        }
    }

    #[inline]
    pub(super) fn is_subscribed(&self, ch: usize) -> bool {
        !self.gone.load(Ordering::Relaxed)
            && self.subscribed.load(Ordering::Relaxed) & (1 << ch) != 0
    }

    pub(super) fn gone(&self) -> bool {
        self.gone.load(Ordering::Acquire)
    }

    /// Asks the viewer's thread to send what is queued and close.
    pub(super) fn close(&self) {
        self.closing.store(true, Ordering::Release);
    }

    fn set_end(&self, why: &str) {
        if let Ok(mut e) = self.end.lock() {
            if e.is_empty() {
                *e = why.to_string();
            }
        }
    }

    fn leave(&self, why: &str) {
        self.set_end(why);
        self.gone.store(true, Ordering::Release);
    }

    pub(super) fn stats(&self) -> ViewerStats {
        ViewerStats {
            addr: self.addr.to_string(),
            sent: self.sent.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            end: self.end.lock().map(|e| e.clone()).unwrap_or_default(),
        }
    }
}

/// Starts the thread of a viewer that just connected. `None` when the thread could not be
/// started (the viewer is then marked gone).
pub(super) fn spawn(
    stream: TcpStream,
    shared: Arc<ViewerShared>,
    rx: Receiver<Frame>,
    hello: Arc<Hello>,
    on_subscribe: Arc<dyn Fn() + Send + Sync>,
) -> Option<JoinHandle<()>> {
    let sh = shared.clone();
    let r = std::thread::Builder::new()
        .name("qc-viewer".into())
        .spawn(move || {
            let why = match serve(stream, &sh, &rx, &hello, &*on_subscribe) {
                Ok(why) => why,
                Err(e) => e.to_string(),
            };
            sh.leave(&why);
        });
    match r {
        Ok(t) => Some(t),
        Err(e) => {
            shared.leave(&format!("cannot start its thread: {e}"));
            None
        }
    }
}

fn set_send_buffer(stream: &TcpStream) {
    use std::os::fd::AsRawFd;
    let v: libc::c_int = SEND_BUFFER;
    // SAFETY: a valid socket fd and a c_int option value of the right size.
    unsafe {
        libc::setsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &v as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

fn would_block(e: &WsError) -> bool {
    matches!(e, WsError::Io(io) if io.kind() == std::io::ErrorKind::WouldBlock)
}

/// The handshake callback: the client must offer the protocol's subprotocol.
#[allow(clippy::result_large_err)]
fn check_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL);
    if !offered {
        let mut r = ErrorResponse::new(Some(format!(
            "qcbench live server: ask for the WebSocket subprotocol {SUBPROTOCOL}"
        )));
        *r.status_mut() = StatusCode::BAD_REQUEST;
        return Err(r);
    }
    resp.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    Ok(resp)
}

/// The WebSocket handshake (subprotocol `foxglove.websocket.v1`) with bounded buffers, then the
/// server's hello (serverInfo, advertise); the socket is non-blocking afterwards.
fn handshake(stream: TcpStream, hello: &Hello) -> Result<WebSocket<TcpStream>, ServeError> {
    let _ = stream.set_nodelay(true);
    set_send_buffer(&stream);
    stream
        .set_read_timeout(Some(HANDSHAKE_TIMEOUT))
        .map_err(ServeError::Setup)?;
    stream
        .set_write_timeout(Some(HANDSHAKE_TIMEOUT))
        .map_err(ServeError::Setup)?;
    let mut cfg = WebSocketConfig::default();
    cfg.read_buffer_size = 16 << 10;
    cfg.write_buffer_size = 16 << 10;
    cfg.max_write_buffer_size = 1 << 20;
    cfg.max_message_size = Some(1 << 20);
    cfg.max_frame_size = Some(1 << 20);
    let mut ws: WebSocket<TcpStream> =
        tungstenite::accept_hdr_with_config(stream, check_subprotocol, Some(cfg))
            .map_err(|e| ServeError::Handshake(e.to_string()))?;
    ws.send(Message::text(hello.server_info.clone()))
        .map_err(ServeError::ServerInfo)?;
    ws.send(Message::text(hello.advertise.clone()))
        .map_err(ServeError::Advertise)?;
    ws.get_mut()
        .set_nonblocking(true)
        .map_err(ServeError::Setup)?;

    Ok(ws)
}

/// Serves one viewer until it leaves or the run ends; returns why it ended.
fn serve(
    stream: TcpStream,
    shared: &ViewerShared,
    rx: &Receiver<Frame>,
    hello: &Hello,
    on_subscribe: &(dyn Fn() + Send + Sync),
) -> Result<String, ServeError> {
    let mut ws = handshake(stream, hello)?;

    // Channel index -> subscription id.
    let mut subs: [Option<u32>; MAX_CHANNELS] = [None; MAX_CHANNELS];
    // Written but not yet flushed into the socket.
    let mut pending = false;
    let mut close_by: Option<Instant> = None;
    loop {
        let mut busy = false;
        // The client's ops.
        loop {
            match ws.read() {
                Ok(Message::Text(t)) => {
                    busy = true;
                    // A reply goes out at once (flushed below), not with the next data.
                    if handle_op(
                        &mut ws,
                        t.as_str(),
                        &mut subs,
                        hello.channels,
                        shared,
                        on_subscribe,
                    ) {
                        pending = true;
                    }
                }
                Ok(Message::Binary(_)) => {
                    busy = true;
                    // The server takes no binary op (Foxglove's client-publish is not
                    // advertised): answered like every other message it cannot take.
                    let r = status(
                        2,
                        "bad client message: a binary frame (this server takes JSON text ops only)",
                    );
                    let _ = ws.write(Message::text(r));
                    pending = true;
                }
                Ok(Message::Close(_)) => return Ok("closed by the viewer".into()),
                Ok(_) => busy = true,
                Err(e) if would_block(&e) => break,
                Err(WsError::ConnectionClosed) | Err(WsError::AlreadyClosed) => {
                    return Ok("closed by the viewer".into())
                }
                Err(e) => return Err(ServeError::Read(e)),
            }
        }
        if pending {
            match ws.flush() {
                Ok(()) => pending = false,
                Err(e) if would_block(&e) => {}
                Err(e) => return Err(ServeError::Write(e)),
            }
        }
        if !pending {
            let mut wrote = 0;
            while wrote < WRITE_BATCH {
                let f = match rx.try_recv() {
                    Ok(f) => f,
                    Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => break,
                };
                let Some(sub) = subs[f.ch as usize] else {
                    continue;
                };
                wrote += 1;
                let frame = message_data(sub, f.log_time, &f.payload);
                match ws.write(Message::binary(frame)) {
                    Ok(()) => {
                        shared.sent.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) if would_block(&e) => {
                        // Buffered; the socket is full.
                        shared.sent.fetch_add(1, Ordering::Relaxed);
                        pending = true;
                        break;
                    }
                    Err(WsError::WriteBufferFull(_)) => {
                        shared.dropped.fetch_add(1, Ordering::Relaxed);
                        pending = true;
                        break;
                    }
                    Err(e) => return Err(ServeError::Write(e)),
                }
            }
            if wrote > 0 {
                busy = true;
                match ws.flush() {
                    Ok(()) => {}
                    Err(e) if would_block(&e) => pending = true,
                    Err(e) => return Err(ServeError::Write(e)),
                }
            }
        }
        if shared.closing.load(Ordering::Acquire) {
            let by = *close_by.get_or_insert_with(|| Instant::now() + CLOSE_GRACE);
            let drained = !pending && rx.is_empty();
            if drained || Instant::now() >= by {
                let left = rx.len() as u64;
                shared.dropped.fetch_add(left, Ordering::Relaxed);
                let _ = ws.close(Some(CloseFrame {
                    code: CloseCode::Normal,
                    reason: "run finished".into(),
                }));
                // Best effort: the close frame, for a viewer that still reads.
                let until = Instant::now() + Duration::from_millis(200);
                while Instant::now() < until {
                    match ws.flush() {
                        Err(e) if would_block(&e) => std::thread::sleep(IDLE),
                        _ => break,
                    }
                }
                return Ok(if drained {
                    "run finished".into()
                } else {
                    format!("run finished; {left} queued messages not taken in time")
                });
            }
        }
        if !busy {
            std::thread::sleep(IDLE);
        }
    }
}

/// Handles one client op; true when it wrote a status reply (to be flushed).
fn handle_op(
    ws: &mut WebSocket<TcpStream>,
    text: &str,
    subs: &mut [Option<u32>; MAX_CHANNELS],
    channels: usize,
    shared: &ViewerShared,
    on_subscribe: &(dyn Fn() + Send + Sync),
) -> bool {
    let reply = match parse_client(text) {
        Ok(ClientOp::Subscribe(list)) => {
            let mut bad = Vec::new();
            for (id, ch) in list {
                match usize::try_from(ch)
                    .ok()
                    .filter(|c| (1..=channels).contains(c))
                {
                    Some(c) => subs[c - 1] = Some(id),
                    None => bad.push(ch.to_string()),
                }
            }
            publish_mask(subs, shared);
            if subs.iter().any(Option::is_some) {
                on_subscribe();
            }
            (!bad.is_empty()).then(|| {
                status(
                    2,
                    &format!("subscribe: unknown channel id(s) {}", bad.join(", ")),
                )
            })
        }
        Ok(ClientOp::Unsubscribe(ids)) => {
            for s in subs.iter_mut() {
                if s.is_some_and(|x| ids.contains(&x)) {
                    *s = None;
                }
            }
            publish_mask(subs, shared);
            None
        }
        Ok(ClientOp::Other(op)) => Some(status(1, &format!("op {op:?} is not supported"))),
        Err(e) => Some(status(2, &format!("bad client message: {e}"))),
    };
    match reply {
        // A status is best effort: a full socket loses it.
        Some(r) => {
            let _ = ws.write(Message::text(r));
            true
        }
        None => false,
    }
}

fn publish_mask(subs: &[Option<u32>; MAX_CHANNELS], shared: &ViewerShared) {
    let mask = subs
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_some())
        .fold(0u32, |m, (i, _)| m | (1 << i));
    shared.subscribed.store(mask, Ordering::Relaxed);
}
