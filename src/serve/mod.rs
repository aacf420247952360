//! `floe serve` (and `floe view`, which replays a recorded run in the same
//! page): the live viewer. One simulation runs on its own thread
//! (`run`); a small HTTP server on loopback (`http`) serves the
//! viewer's page (embedded in the binary) and a WebSocket (`socket`)
//! that streams frames to it and takes its controls, in the wire format
//! of `protocol`. Every tab shares the one run and its controls (the
//! last write wins). The run publishes each frame it shows
//! (`Published`); every socket sends the newest one when its page has
//! drawn the last.
//!
//! **Safety.** Only loopback unless `--host` says otherwise (with a
//! warning). A request is answered only when its `Host` names the server
//! itself and its `Origin`, if any, is the server's own page (`http`:
//! any web page could otherwise drive the socket, on a public interface
//! through DNS rebinding); a duplicate `Host` or `Origin` is refused as
//! malformed, and at most 16 connections are served at once. Only the
//! page's own assets are served (exact paths; anything else 404), a
//! request header over 8 KiB gets 431, a malformed one 400, a WebSocket
//! message over 64 KiB closes that socket; none of these stops the server.
//!
//! **`--out DIR`.** The live run writes through the same sinks as `floe
//! run` (`crate::run::Recorder`): the resolved scene, `stats.jsonl`, the
//! frames in the formats of the scene's `[output]` (with `frames.pvd`),
//! the surfaces when `[output.surface]` is on, all listed in the folder's
//! manifest; no checkpoints (the run is steered, so it could not be
//! resumed as it ran). The viewer's Reset starts the folder again: frame,
//! surface, stats and series files are removed (the manifest records it)
//! and frame 0 is written anew, so the folder always holds what `floe
//! run` would write for the frames since the last Reset. A file that
//! cannot be written is told of and ends the writing; the run goes on in
//! the page.

mod http;
mod protocol;
mod run;
mod socket;

use crate::error::Error;
use protocol::Command;
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, RwLock};

/// What `floe serve` was asked to do.
#[derive(Clone, Debug, Default)]
pub struct ServeOptions {
    /// Scene file; `None` runs the embedded default scene.
    pub scene: Option<PathBuf>,
    /// 0: any free port.
    pub port: u16,
    /// Address to listen on; default 127.0.0.1.
    pub host: Option<String>,
    /// Names the server answers to besides its own addresses (`Host`
    /// headers, `http`): those it is reached by on a public interface.
    pub allow_hosts: Vec<String>,
    /// Write frames of the live run here (as `floe run` does); default
    /// nothing on disk.
    pub out: Option<PathBuf>,
    /// Replay the run recorded in this output folder instead (`floe
    /// view`): its frames, its stats, no controls.
    pub replay: Option<PathBuf>,
    /// Write into an `out` folder that holds files floe did not write
    /// (beside them, never over them).
    pub force: bool,
    pub quiet: bool,
}

/// A running server (tests and embedders); `floe serve` waits on it.
pub struct Server {
    /// `host:port` it listens on.
    pub address: String,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Stop serving and running, and wait for both.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop.
        let _ = TcpStream::connect(&self.address);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// Wait until the server stops (it does not on its own).
    pub fn wait(mut self) {
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The newest frame the run shows, for every socket: its number (one
/// more at each publication), the binary frame and the stats line.
#[derive(Default)]
struct Published {
    number: u64,
    frame: Arc<Vec<u8>>,
    stats: Arc<String>,
}

/// Start the server and the run; returns once it listens.
pub fn start(opts: &ServeOptions) -> Result<Server, Error> {
    let run = match &opts.replay {
        Some(dir) => run::Run::replay(dir)?,
        None => run::Run::live(opts)?,
    };
    let host = opts.host.clone().unwrap_or_else(|| "127.0.0.1".into());
    let listener = listen(&host, opts.port)?;
    let port = listener
        .local_addr()
        .map_err(|e| Error(format!("cannot read the listening address: {e}")))?
        .port();
    if !opts.quiet && !is_loopback(&host) {
        eprintln!(
            "warning: serving on {host}, not loopback: anyone who can reach this machine can drive the run (it answers to its IP addresses; name others with --allow-host NAME)"
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    let published = Arc::new(RwLock::new(Published::default()));
    let (commands, inbox) = mpsc::channel::<Command>();
    let sim_thread = {
        let (stop, published) = (stop.clone(), published.clone());
        // A live run steps on the scene's worker threads, as `floe run` does.
        std::thread::spawn(move || match run.pool() {
            Some(pool) => pool.install(|| run.serve(inbox, &published, &stop)),
            None => run.serve(inbox, &published, &stop),
        })
    };
    let shared = Shared {
        rules: http::HostRules::new(&host, port, &opts.allow_hosts),
        published,
        commands,
        stop: stop.clone(),
    };
    let accept_thread = std::thread::spawn(move || accept(listener, shared));
    Ok(Server {
        address: format!("{host}:{port}"),
        stop,
        threads: vec![accept_thread, sim_thread],
    })
}

/// Listen on `host:port`; a port in use is said so, with another to try.
fn listen(host: &str, port: u16) -> Result<TcpListener, Error> {
    TcpListener::bind((host, port)).map_err(|e| {
        Error(if e.kind() == std::io::ErrorKind::AddrInUse {
            format!(
                "port {port} on {host} is in use: pass another with --port (e.g. --port {}), or --port 0 for any free one",
                port.wrapping_add(1).max(1024)
            )
        } else {
            format!("cannot listen on {host}:{port}: {e}")
        })
    })
}

/// What every connection's thread shares.
#[derive(Clone)]
struct Shared {
    rules: http::HostRules,
    published: Arc<RwLock<Published>>,
    commands: mpsc::Sender<Command>,
    stop: Arc<AtomicBool>,
}

/// Take connections until the server stops, each on a thread of its own
/// while there are places ([`http::Slots`]), else answered 503.
fn accept(listener: TcpListener, shared: Shared) {
    let slots = http::Slots::default();
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::SeqCst) {
            break;
        }
        let Ok(stream) = stream else { continue };
        let Some(slot) = slots.take() else {
            http::busy(stream);
            continue;
        };
        let shared = shared.clone();
        std::thread::spawn(move || {
            let _slot = slot;
            let _ = handle(stream, &shared);
        });
    }
}

fn is_loopback(host: &str) -> bool {
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|a| a.is_loopback())
}

/// One connection: a page asset or a refusal ([`http::route`]), or a
/// WebSocket ([`socket`]).
fn handle(stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    match http::route(&stream, &shared.rules)? {
        http::Route::Answered => Ok(()),
        http::Route::Socket => {
            socket::serve(stream, &shared.published, &shared.commands, &shared.stop)
        }
    }
}

/// `floe serve` and `floe view`: start and serve until Ctrl-C.
pub fn serve(opts: &ServeOptions) -> Result<(), Error> {
    let server = start(opts)?;
    println!(
        "floe viewer on http://{}/ ({}; Ctrl-C stops it){}",
        server.address,
        match &opts.replay {
            Some(dir) => format!("replaying {}", dir.display()),
            None => "a live run".into(),
        },
        opts.out
            .as_ref()
            .map(|o| format!("; frames into {}", o.display()))
            .unwrap_or_default()
    );
    server.wait();
    Ok(())
}
