//! The viewer's HTTP: a request head read without consuming it (the
//! WebSocket handshake reads it again), the rules a request must pass
//! before anything is served, answers, and the cap on connections.
//!
//! **Whose request is answered.** A web page on another origin can reach
//! the server through the browser of someone who can reach it, by DNS
//! rebinding (its own name made to resolve to the server's address); its
//! requests then carry its own name in `Host`. So a request is answered
//! only when its one `Host` header names the server: the IP address the
//! connection reached (an IP literal, `[…]` for IPv6), `localhost` when
//! that address is loopback, the name given with `--host`, or a name
//! given with `--allow-host`, each with the server's port (or none on
//! port 80); else 403. A page's `Origin`, when sent, must be that same
//! host's page (403 otherwise). A request with two `Host` or two `Origin`
//! headers, or with no `Host`, is malformed (400): two readers could take
//! different ones. At most [`MAX_CONNECTIONS`] connections are served at
//! once (a page holds one socket; the rest are short requests); one more
//! is answered 503 and closed.
//!
//! **What is served** ([`route`]): the page's two files, embedded in the
//! binary, at exact paths (`/`, `/index.html`, `/viewer.js`); a WebSocket
//! upgrade at `/ws` is handed on; anything else is 404.

use std::io::{Read, Write};
use std::net::{IpAddr, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Largest request header the server reads (bytes).
pub const MAX_HEADER: usize = 8 * 1024;
/// Connections served at once.
pub const MAX_CONNECTIONS: usize = 16;

/// A parsed request head.
pub struct Head {
    pub path: String,
    pub headers: Vec<(String, String)>,
}

impl Head {
    /// The first header `name` (any case).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn count(&self, name: &str) -> usize {
        self.headers
            .iter()
            .filter(|(k, _)| k.eq_ignore_ascii_case(name))
            .count()
    }
}

/// Read a request head without consuming it; `Err(status)` when it is
/// malformed or too large.
pub fn peek_head(stream: &TcpStream) -> Result<Head, u16> {
    let mut buf = vec![0u8; MAX_HEADER + 1];
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let n = stream.peek(&mut buf).map_err(|_| 400u16)?;
        if n == 0 {
            return Err(400);
        }
        if let Some(end) = buf[..n].windows(4).position(|w| w == b"\r\n\r\n") {
            return parse_head(&buf[..end]);
        }
        if n > MAX_HEADER {
            return Err(431);
        }
        if Instant::now() > deadline {
            return Err(408);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Parse the bytes of a request head (without its closing blank line).
fn parse_head(bytes: &[u8]) -> Result<Head, u16> {
    let text = std::str::from_utf8(bytes).map_err(|_| 400u16)?;
    let mut lines = text.split("\r\n");
    let request = lines.next().ok_or(400u16)?;
    let mut parts = request.split(' ');
    let (method, path, version) = (parts.next(), parts.next(), parts.next());
    if method != Some("GET") {
        return Err(
            if method.is_some_and(|m| m.chars().all(|c| c.is_ascii_uppercase())) {
                405
            } else {
                400
            },
        );
    }
    if !version.is_some_and(|v| v.starts_with("HTTP/1.")) || parts.next().is_some() {
        return Err(400);
    }
    let mut headers = Vec::new();
    for line in lines {
        let (k, v) = line.split_once(':').ok_or(400u16)?;
        headers.push((k.trim().to_string(), v.trim().to_string()));
    }
    Ok(Head {
        path: path.ok_or(400u16)?.to_string(),
        headers,
    })
}

/// The names a server answers to besides its addresses.
#[derive(Clone, Debug)]
pub struct HostRules {
    /// The port it listens on.
    pub port: u16,
    /// `--host` when it is a name, and the `--allow-host` names, in
    /// lower case.
    pub names: Vec<String>,
}

impl HostRules {
    /// The rules of a server listening on `host` (an address or a name)
    /// and `port`, answering to `allow` besides.
    pub fn new(host: &str, port: u16, allow: &[String]) -> Self {
        let mut names: Vec<String> = allow.iter().map(|n| n.to_ascii_lowercase()).collect();
        if host.parse::<IpAddr>().is_err() {
            names.push(host.to_ascii_lowercase());
        }
        Self { port, names }
    }

    /// True when `host` (a `Host` header) names this server, for a
    /// connection that reached it at `local` (module doc).
    pub fn allows(&self, host: &str, local: IpAddr) -> bool {
        let (name, port) = match host.rsplit_once(':') {
            // `[::1]` alone has colons but no port.
            Some((n, p)) if !p.contains(']') => (n, p.parse::<u16>().ok()),
            _ => (host, Some(80)),
        };
        if port != Some(self.port) {
            return false;
        }
        let ip = match name.strip_prefix('[').and_then(|n| n.strip_suffix(']')) {
            Some(v6) => v6.parse::<std::net::Ipv6Addr>().ok().map(IpAddr::V6),
            None => name.parse::<std::net::Ipv4Addr>().ok().map(IpAddr::V4),
        };
        let local = match local {
            IpAddr::V6(v6) => v6.to_ipv4_mapped().map_or(local, IpAddr::V4),
            v4 => v4,
        };
        match ip {
            Some(ip) => ip == local,
            None => {
                let name = name.to_ascii_lowercase();
                (name == "localhost" && local.is_loopback()) || self.names.contains(&name)
            }
        }
    }

    /// Whether the request `head`, on a connection that reached the
    /// server at `local`, may be answered: `Err` with the status and text
    /// of the refusal otherwise.
    pub fn check(&self, head: &Head, local: IpAddr) -> Result<(), (u16, &'static [u8])> {
        if head.count("Host") != 1 || head.count("Origin") > 1 {
            return Err((400, b"bad request: one Host header, at most one Origin\n"));
        }
        let host = head.header("Host").unwrap_or("");
        let origin_ok = head
            .header("Origin")
            .is_none_or(|o| o == format!("http://{host}"));
        if !self.allows(host, local) || !origin_ok {
            return Err((403, b"forbidden: foreign Host or Origin\n"));
        }
        Ok(())
    }
}

/// Answer `status` with `body` and close.
pub fn respond(
    mut stream: &TcpStream,
    status: u16,
    kind: &str,
    body: &[u8],
) -> std::io::Result<()> {
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "Error",
    };
    write!(
        stream,
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    stream.write_all(body)?;
    stream.flush()
}

/// Read what the client sent (its request head), so that closing the
/// socket does not reset the connection before the answer is read.
pub fn drain(mut stream: &TcpStream) {
    let mut buf = [0u8; MAX_HEADER + 1];
    let _ = stream.read(&mut buf);
}

/// The connections being served, counted.
#[derive(Clone, Default)]
pub struct Slots(Arc<AtomicUsize>);

/// One connection's place among [`MAX_CONNECTIONS`], given back on drop.
pub struct Slot(Arc<AtomicUsize>);

impl Slots {
    /// A place for one more connection, if there is one.
    pub fn take(&self) -> Option<Slot> {
        self.0
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < MAX_CONNECTIONS).then_some(n + 1)
            })
            .ok()
            .map(|_| Slot(self.0.clone()))
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Answer a connection there is no place for (503), without holding up
/// the accept loop for long.
pub fn busy(stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(20)));
    let _ = stream.set_write_timeout(Some(Duration::from_millis(200)));
    drain(&stream);
    let _ = respond(
        &stream,
        503,
        "text/plain",
        b"busy: the viewer serves 16 connections at once; close a tab and reload\n",
    );
}

/// The viewer's page, embedded in the binary.
const INDEX_HTML: &str = include_str!("viewer/index.html");
const VIEWER_JS: &str = include_str!("viewer/viewer.js");

/// What [`route`] made of a connection.
pub enum Route {
    /// Answered (a page file, or a refusal); nothing more to do.
    Answered,
    /// A WebSocket upgrade that passed the rules: its handshake is still
    /// unread, for the socket to take.
    Socket,
}

/// Read a connection's request head and answer it by the rules of the
/// module doc: a page file, a refusal, or [`Route::Socket`].
pub fn route(stream: &TcpStream, rules: &HostRules) -> std::io::Result<Route> {
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    let head = match peek_head(stream) {
        Ok(h) => h,
        Err(status) => {
            respond(stream, status, "text/plain", b"bad request\n")?;
            return Ok(Route::Answered);
        }
    };
    // The Host must name the server, and a page's Origin be that same
    // host: the page served from here, not another one.
    if let Err((status, text)) = rules.check(&head, stream.local_addr()?.ip()) {
        drain(stream);
        respond(stream, status, "text/plain", text)?;
        return Ok(Route::Answered);
    }
    let upgrade = head
        .header("Upgrade")
        .is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    let (status, kind, body): (u16, &str, &[u8]) = match head.path.as_str() {
        "/ws" if upgrade => return Ok(Route::Socket),
        "/" | "/index.html" => (200, "text/html; charset=utf-8", INDEX_HTML.as_bytes()),
        "/viewer.js" => (200, "text/javascript; charset=utf-8", VIEWER_JS.as_bytes()),
        _ => (404, "text/plain", b"not found\n"),
    };
    drain(stream);
    respond(stream, status, kind, body)?;
    Ok(Route::Answered)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(lines: &str) -> Head {
        parse_head(format!("GET / HTTP/1.1\r\n{lines}").trim_end().as_bytes()).unwrap()
    }

    #[test]
    fn only_the_address_reached_and_names_allowed_are_a_host_it_answers_to() {
        let lo: IpAddr = "127.0.0.1".parse().unwrap();
        let lan: IpAddr = "192.168.1.5".parse().unwrap();
        // Loopback (the default).
        let loopback = HostRules::new("127.0.0.1", 8080, &[]);
        for ok in ["127.0.0.1:8080", "localhost:8080", "LocalHost:8080"] {
            assert!(loopback.allows(ok, lo), "{ok}");
        }
        for bad in [
            "127.0.0.1:8081",
            "evil.example:8080",
            "localhost",
            "",
            "[::1]:8080",
        ] {
            assert!(!loopback.allows(bad, lo), "{bad}");
        }
        // Every interface: the address the connection reached, as an IP
        // literal; a name only when allowed (DNS rebinding).
        let everywhere = HostRules::new("0.0.0.0", 8080, &["viewer.lab".into()]);
        assert!(everywhere.allows("192.168.1.5:8080", lan));
        assert!(everywhere.allows("viewer.lab:8080", lan));
        assert!(everywhere.allows("VIEWER.LAB:8080", lan));
        for bad in [
            "192.168.1.5:80",
            "192.168.1.6:8080",
            "evil.example:8080",
            "localhost:8080",
            "viewer.lab.evil.example:8080",
        ] {
            assert!(!everywhere.allows(bad, lan), "{bad}");
        }
        assert!(
            everywhere.allows("localhost:8080", lo),
            "loopback on the machine itself"
        );
        // IPv6, and an IPv4 client on an IPv6 socket.
        let v6 = HostRules::new("::", 9000, &[]);
        assert!(v6.allows("[fe80::1]:9000", "fe80::1".parse().unwrap()));
        assert!(v6.allows("10.0.0.2:9000", "::ffff:10.0.0.2".parse().unwrap()));
        assert!(!v6.allows("[fe80::2]:9000", "fe80::1".parse().unwrap()));
        // Port 80: no port in the Host.
        let web = HostRules::new("0.0.0.0", 80, &[]);
        assert!(web.allows("192.168.1.5", lan) && web.allows("192.168.1.5:80", lan));
        // A name given as --host is its own name.
        let named = HostRules::new("viewer.local", 9000, &[]);
        assert!(named.allows("viewer.local:9000", lan));
    }

    #[test]
    fn duplicate_or_missing_host_and_foreign_origins_are_refused() {
        let lo: IpAddr = "127.0.0.1".parse().unwrap();
        let r = HostRules::new("127.0.0.1", 8080, &[]);
        let status = |lines: &str| r.check(&head(lines), lo).err().map(|e| e.0);
        assert_eq!(status("Host: 127.0.0.1:8080\r\n"), None);
        assert_eq!(
            status("Host: 127.0.0.1:8080\r\nOrigin: http://127.0.0.1:8080\r\n"),
            None
        );
        assert_eq!(
            status("Host: 127.0.0.1:8080\r\nHost: evil.example:8080\r\n"),
            Some(400)
        );
        assert_eq!(
            status("Host: 127.0.0.1:8080\r\nhost: 127.0.0.1:8080\r\n"),
            Some(400)
        );
        assert_eq!(
            status("Host: 127.0.0.1:8080\r\nOrigin: http://127.0.0.1:8080\r\nOrigin: http://evil.example\r\n"),
            Some(400)
        );
        assert_eq!(status("Accept: */*\r\n"), Some(400), "no Host");
        assert_eq!(status("Host: evil.example:8080\r\n"), Some(403));
        assert_eq!(
            status("Host: 127.0.0.1:8080\r\nOrigin: http://evil.example\r\n"),
            Some(403)
        );
    }

    #[test]
    fn connections_beyond_the_cap_get_no_place_until_one_ends() {
        let slots = Slots::default();
        let held: Vec<Slot> = (0..MAX_CONNECTIONS)
            .map(|_| slots.take().unwrap())
            .collect();
        assert!(slots.take().is_none());
        drop(held);
        assert!(slots.take().is_some());
    }
}
