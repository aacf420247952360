//! `floe serve`: the viewer's page and socket, over real connections. Its
//! own run of at most a few hundred particles; the browser test is
//! `viewer.rs`.

use floe::serve::{start, ServeOptions, Server};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::Message;

pub use super::serve_scene::SCENE;

pub fn server(name: &str) -> Server {
    let dir = super::scratch_dir(name);
    let scene = dir.join("pool.toml");
    std::fs::write(&scene, SCENE).unwrap();
    start(&ServeOptions {
        scene: Some(scene),
        port: 0,
        quiet: true,
        ..Default::default()
    })
    .unwrap()
}

/// Send raw bytes, return the status code of the answer (0: closed
/// without one).
fn raw(address: &str, request: &[u8]) -> u16 {
    let mut s = TcpStream::connect(address).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let _ = s.write_all(request);
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    let text = String::from_utf8_lossy(&answer);
    text.split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

fn get(address: &str, path: &str, extra: &str) -> u16 {
    raw(
        address,
        format!("GET {path} HTTP/1.1\r\nHost: {address}\r\n{extra}\r\n").as_bytes(),
    )
}

#[test]
fn the_server_serves_its_page_and_refuses_everything_else() {
    let server = server("serve_http");
    let a = server.address.clone();
    assert_eq!(get(&a, "/", ""), 200);
    assert_eq!(get(&a, "/viewer.js", ""), 200);
    assert_eq!(
        get(&a, "/index.html", &format!("Origin: http://{a}\r\n")),
        200
    );
    assert_eq!(get(&a, "/../Cargo.toml", ""), 404, "path traversal");
    assert_eq!(get(&a, "/%2e%2e/Cargo.toml", ""), 404);
    assert_eq!(get(&a, "/src/serve.rs", ""), 404);
    assert_eq!(
        raw(&a, b"GET / HTTP/1.1\r\nHost: evil.example:80\r\n\r\n"),
        403,
        "foreign Host"
    );
    assert_eq!(
        get(&a, "/", "Origin: http://evil.example\r\n"),
        403,
        "foreign Origin"
    );
    assert_eq!(
        raw(
            &a,
            format!("POST / HTTP/1.1\r\nHost: {a}\r\n\r\n").as_bytes()
        ),
        405
    );
    assert_eq!(raw(&a, b"\x00\x01garbage\r\n\r\n"), 400, "malformed");
    let huge = format!(
        "GET / HTTP/1.1\r\nHost: {a}\r\nX: {}\r\n\r\n",
        "y".repeat(20_000)
    );
    assert_eq!(raw(&a, huge.as_bytes()), 431, "oversized header");
    // A foreign page cannot open the socket.
    let mut req =
        tungstenite::client::IntoClientRequest::into_client_request(format!("ws://{a}/ws"))
            .unwrap();
    req.headers_mut()
        .insert("Origin", "http://evil.example".parse().unwrap());
    assert!(
        tungstenite::connect(req).is_err(),
        "a foreign Origin's socket"
    );
    // Still serving.
    assert_eq!(get(&a, "/", ""), 200);
    // A port in use: said so, with another to try.
    let port = a.rsplit(':').next().unwrap().parse().unwrap();
    let e = start(&ServeOptions {
        scene: Some(super::scratch_dir("serve_http").join("none.toml")),
        port,
        quiet: true,
        ..Default::default()
    });
    assert!(e.is_err(), "a missing scene file");
    let dir = super::scratch_dir("serve_http_busy");
    std::fs::write(dir.join("pool.toml"), SCENE).unwrap();
    let e = start(&ServeOptions {
        scene: Some(dir.join("pool.toml")),
        port,
        quiet: true,
        ..Default::default()
    })
    .err()
    .expect("the port is taken");
    assert!(e.0.contains("in use") && e.0.contains("--port"), "{e}");
    server.stop();
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

/// The next stats line and frame (acknowledging it).
fn next(ws: &mut Ws) -> (serde_json::Value, Vec<u8>) {
    let mut stats = None;
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        match ws.read().unwrap() {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] == "stats" {
                    stats = Some(v);
                }
            }
            Message::Binary(b) => {
                ws.send(Message::text(r#"{"type":"ack"}"#)).unwrap();
                return (stats.expect("stats before the frame"), b.to_vec());
            }
            _ => {}
        }
    }
    panic!("no frame within a minute");
}

/// The answer to a command (the first text that is not stats).
fn answer(ws: &mut Ws) -> serde_json::Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] != "stats" {
                    return v;
                }
            }
            Message::Binary(_) => ws.send(Message::text(r#"{"type":"ack"}"#)).unwrap(),
            _ => {}
        }
    }
}

/// Pause the run and wait until it has (its stats say it no longer
/// plays); the stats of the frame it holds.
fn pause(ws: &mut Ws) -> serde_json::Value {
    ws.send(Message::text(r#"{"type":"pause"}"#)).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let (s, _) = next(ws);
        if s["playing"] == false {
            return s;
        }
        assert!(Instant::now() < deadline, "still playing after a minute");
    }
}

/// Step `n` frames from the one of `s0` (the run paused); the stats of the
/// last.
fn step(ws: &mut Ws, s0: &serde_json::Value, n: u32) -> serde_json::Value {
    ws.send(Message::text(format!(r#"{{"type":"step","frames":{n}}}"#)))
        .unwrap();
    let mut last = s0.clone();
    while last["frame"].as_u64() < Some(s0["frame"].as_u64().unwrap() + n as u64) {
        last = next(ws).0;
    }
    last
}

/// From the paused frame of `s0`, take `n` frames one step at a time;
/// returns the air's heat per simulated second over them (W).
fn air_rate(ws: &mut Ws, s0: serde_json::Value, n: u32) -> f64 {
    let last = step(ws, &s0, n);
    let dt = last["time"].as_f64().unwrap() - s0["time"].as_f64().unwrap();
    (last["air_energy_j"].as_f64().unwrap() - s0["air_energy_j"].as_f64().unwrap()) / dt
}

#[test]
fn the_socket_streams_frames_and_takes_the_controls() {
    let server = server("serve_ws");
    let (mut ws, _) = tungstenite::connect(format!("ws://{}/ws", server.address)).unwrap();
    let (stats, frame) = next(&mut ws);
    let n = stats["particles"].as_u64().unwrap() as usize;
    assert_eq!(&frame[..4], b"FLOE");
    assert_eq!(
        u32::from_le_bytes(frame[8..12].try_into().unwrap()) as usize,
        n
    );
    assert_eq!(
        frame.len(),
        60 + n * 10,
        "header, positions, temperatures, phases, β"
    );
    // Paused, it moves only when stepped, by as many frames as asked.
    let paused = pause(&mut ws);
    let still = air_rate(&mut ws, paused, 2);
    assert!(
        still.abs() < 1.0,
        "water at the air's temperature gains nothing: {still} W"
    );
    // Warmer air: the water gains heat from it, per simulated second.
    ws.send(Message::text(
        r#"{"type":"controls","air_temperature":80.0}"#,
    ))
    .unwrap();
    assert_eq!(answer(&mut ws)["type"], "controls_ok");
    // The frame published with the new controls.
    let (changed, _) = next(&mut ws);
    assert_eq!(changed["controls"]["air_temperature"], 80.0);
    let warm = air_rate(&mut ws, changed, 3);
    println!("heat from the air: {still:.3} W at 20 °C, {warm:.1} W at 80 °C");
    assert!(warm > 1.0, "{warm} W");
    // The engine refuses what makes no sense, and says which control.
    ws.send(Message::text(
        r#"{"type":"controls","air_temperature":-500.0}"#,
    ))
    .unwrap();
    let e = answer(&mut ws);
    assert_eq!(e["type"], "error");
    assert!(e["message"].as_str().unwrap().contains("air"), "{e}");
    ws.send(Message::text("not json")).unwrap();
    assert_eq!(answer(&mut ws)["type"], "error");
    // Reset: frame 0 and the scene's own controls again.
    ws.send(Message::text(r#"{"type":"reset"}"#)).unwrap();
    let mut s = next(&mut ws).0;
    while s["frame"] != 0 {
        s = next(&mut ws).0;
    }
    assert_eq!(s["controls"]["air_temperature"], 20.0);
    // An oversized message closes this socket, not the server.
    let _ = ws.send(Message::text("x".repeat(200_000)));
    let closed = (0..100).any(|_| ws.read().is_err());
    assert!(closed, "the socket stayed open");
    let (mut again, _) = tungstenite::connect(format!("ws://{}/ws", server.address)).unwrap();
    let (stats, _) = next(&mut again);
    assert_eq!(stats["particles"].as_u64().unwrap() as usize, n);
    server.stop();
    // Without --out nothing was written: the scene file is alone.
    let files: Vec<_> = std::fs::read_dir(super::scratch_dir_path("serve_ws"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(files, ["pool.toml"], "serve wrote {files:?}");
}

#[test]
fn a_recorded_run_replays_frame_by_frame_and_refuses_controls() {
    let dir = super::scratch_dir("serve_view");
    let scene = dir.join("pool.toml");
    std::fs::write(&scene, SCENE.replace("frames = 30", "frames = 4")).unwrap();
    let out = dir.join("out");
    floe::run::run(&floe::run::RunOptions {
        scene: Some(scene),
        out: Some(out.clone()),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let server = start(&ServeOptions {
        port: 0,
        replay: Some(out),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{}/ws", server.address)).unwrap();
    ws.send(Message::text(r#"{"type":"pause"}"#)).unwrap();
    let mut s = next(&mut ws).0;
    while s["frame"] != 0 {
        ws.send(Message::text(r#"{"type":"reset"}"#)).unwrap();
        s = next(&mut ws).0;
    }
    assert_eq!(s["scene"]["replay"], true);
    assert_eq!(s["particles"], 120);
    ws.send(Message::text(
        r#"{"type":"controls","air_temperature":80.0}"#,
    ))
    .unwrap();
    let e = answer(&mut ws);
    assert!(
        e["message"].as_str().unwrap().contains("recorded run"),
        "{e}"
    );
    // Frame by frame to the last, where it stops.
    ws.send(Message::text(r#"{"type":"step","frames":10}"#))
        .unwrap();
    while s["last"] != true {
        s = next(&mut ws).0;
    }
    assert_eq!(s["frame"], 4);
    assert!((s["time"].as_f64().unwrap() - 4.0 / 30.0).abs() < 1e-9);
    server.stop();
}

/// The files floe's manifest in `out` lists, but the scene's copy (whose
/// `frames` a `floe run --frames` changes); sorted.
fn listed_outputs(out: &std::path::Path) -> Vec<String> {
    let mut files = floe::io::out_dir::listed(out).expect("a manifest");
    files.retain(|f| f != "scene.toml");
    files.sort();
    files
}

/// The frame numbers of `out/stats.jsonl`, in order.
fn stats_frames(out: &std::path::Path) -> Vec<u64> {
    std::fs::read_to_string(out.join("stats.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["frame"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

#[test]
fn with_out_the_live_run_writes_what_floe_run_writes_and_reset_starts_it_again() {
    let dir = super::scratch_dir("serve_out");
    // Both frame formats, so that every sink of the scene's [output] shows.
    let scene = dir.join("pool.toml");
    std::fs::write(
        &scene,
        format!("{SCENE}[output]\nformat = [\"vtu\", \"ply\"]\n"),
    )
    .unwrap();
    let live = dir.join("live");
    let server = start(&ServeOptions {
        scene: Some(scene.clone()),
        port: 0,
        out: Some(live.clone()),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{}/ws", server.address)).unwrap();
    // A frame or more past the first, then Reset: the folder starts again
    // at frame 0; two frames more, and stop.
    let paused = pause(&mut ws);
    step(&mut ws, &paused, 1);
    ws.send(Message::text(r#"{"type":"reset"}"#)).unwrap();
    let mut s = next(&mut ws).0;
    while s["frame"] != 0 {
        s = next(&mut ws).0;
    }
    step(&mut ws, &s, 2);
    server.stop();
    assert_eq!(stats_frames(&live), [0, 1, 2], "stats from the reset on");
    // `floe run` of the same frames writes the same files, frames alike.
    let run = dir.join("run");
    floe::run::run(&floe::run::RunOptions {
        scene: Some(scene),
        out: Some(run.clone()),
        frames: Some(2),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let files = listed_outputs(&live);
    assert_eq!(files, listed_outputs(&run));
    for name in ["frames.pvd", "frames/frame_00002.ply", "stats.jsonl"] {
        assert!(files.iter().any(|f| f == name), "{name} in {files:?}");
    }
    for f in files.iter().filter(|f| f.starts_with("frames/")) {
        let bytes = |out: &std::path::Path| std::fs::read(out.join(f)).unwrap();
        assert!(bytes(&live) == bytes(&run), "{f} differs");
    }
    assert!(live.join("scene.toml").exists());
    for k in 0..=2 {
        let points =
            floe::io::frames::read(&live.join(format!("frames/frame_{k:05}.vtu"))).unwrap();
        assert_eq!(points.x.len(), 120, "frame {k}");
    }
}

/// A server on every interface answering to `viewer.lab` besides its
/// addresses; the address to connect to on loopback.
fn public_server(name: &str) -> (Server, String) {
    let dir = super::scratch_dir(name);
    let scene = dir.join("pool.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let server = start(&ServeOptions {
        scene: Some(scene),
        port: 0,
        host: Some("0.0.0.0".into()),
        allow_hosts: vec!["viewer.lab".into()],
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let port = server.address.rsplit(':').next().unwrap().to_string();
    (server, format!("127.0.0.1:{port}"))
}

/// This machine's address on its default route, when it has one (no
/// packet is sent: a UDP socket only picks its source address).
fn lan_address() -> Option<std::net::IpAddr> {
    let s = std::net::UdpSocket::bind("0.0.0.0:0").ok()?;
    s.connect("10.255.255.255:9").ok()?;
    let ip = s.local_addr().ok()?.ip();
    (!ip.is_loopback() && !ip.is_unspecified()).then_some(ip)
}

#[test]
fn on_every_interface_only_its_own_addresses_and_allowed_names_are_answered() {
    let (server, a) = public_server("serve_public");
    let port = a.rsplit(':').next().unwrap();
    let host = |h: &str| {
        raw(
            &a,
            format!("GET / HTTP/1.1\r\nHost: {h}\r\n\r\n").as_bytes(),
        )
    };
    assert_eq!(host(&a), 200, "the address reached");
    assert_eq!(
        host(&format!("localhost:{port}")),
        200,
        "loopback's own name"
    );
    assert_eq!(host(&format!("viewer.lab:{port}")), 200, "--allow-host");
    // DNS rebinding: a foreign page's name resolving to this machine.
    assert_eq!(host(&format!("evil.example:{port}")), 403);
    assert_eq!(host(&format!("viewer.lab.evil.example:{port}")), 403);
    assert_eq!(
        host(&format!("127.0.0.1:{}", port.parse::<u16>().unwrap() + 1)),
        403
    );
    // Two Hosts or two Origins: malformed, whichever comes first.
    let twice = |extra: &str| {
        raw(
            &a,
            format!("GET / HTTP/1.1\r\nHost: {a}\r\n{extra}\r\n").as_bytes(),
        )
    };
    assert_eq!(twice(&format!("Host: evil.example:{port}\r\n")), 400);
    assert_eq!(twice(&format!("Host: {a}\r\n")), 400);
    assert_eq!(
        twice(&format!(
            "Origin: http://{a}\r\nOrigin: http://evil.example\r\n"
        )),
        400
    );
    assert_eq!(raw(&a, b"GET / HTTP/1.1\r\n\r\n"), 400, "no Host");
    // A socket from a foreign name is refused too.
    let mut req =
        tungstenite::client::IntoClientRequest::into_client_request(format!("ws://{a}/ws"))
            .unwrap();
    req.headers_mut()
        .insert("Host", format!("evil.example:{port}").parse().unwrap());
    assert!(tungstenite::connect(req).is_err());
    // Reached on this machine's other address, that address is the Host;
    // the loopback address is not (it is not the one reached).
    if let Some(ip) = lan_address() {
        let lan = std::net::SocketAddr::new(ip, port.parse().unwrap()).to_string();
        let at = |h: &str| {
            raw(
                &lan,
                format!("GET / HTTP/1.1\r\nHost: {h}\r\n\r\n").as_bytes(),
            )
        };
        assert_eq!(at(&lan), 200, "{lan}");
        assert_eq!(at(&a), 403, "{a} on {lan}");
    } else {
        eprintln!(
            "note: no address besides loopback here; the LAN half of the Host test is skipped"
        );
    }
    assert_eq!(host(&a), 200, "still serving");
    server.stop();
}

#[test]
fn at_most_sixteen_connections_are_served_at_once() {
    let (server, a) = public_server("serve_cap");
    // Sixteen connections that send nothing hold every place.
    let idle: Vec<TcpStream> = (0..16).map(|_| TcpStream::connect(&a).unwrap()).collect();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut status = get(&a, "/", "");
    while status != 503 && Instant::now() < deadline {
        // The accept loop may not have taken all sixteen yet.
        std::thread::sleep(Duration::from_millis(20));
        status = get(&a, "/", "");
    }
    assert_eq!(status, 503, "the seventeenth connection");
    drop(idle);
    let deadline = Instant::now() + Duration::from_secs(10);
    while get(&a, "/", "") != 200 {
        assert!(Instant::now() < deadline, "places not given back");
        std::thread::sleep(Duration::from_millis(20));
    }
    server.stop();
}
