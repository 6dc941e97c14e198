//! `stencil view` in a real headless browser: Debian's Chromium (`.ci/setup` installs it),
//! driven over its DevTools protocol, against `stencil-sim demo --view` (6 drones on loopback).
//! The page loads with no console error, shows every drone within 2 s of the demo's form-up,
//! updates (two screenshots differ), and a click on "rigid" during the floppy phase switches
//! the swarm (checked with `stencil status --json`, the daemons' heartbeats). Fails — does not
//! skip — when Chromium is missing. (The demo's own verdict is not judged here: its later
//! `stencil mode rigid` finds the swarm already rigid, so its switch check fails by design.)

mod rig;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

const N: usize = 6;

fn chromium() -> PathBuf {
    for c in [std::env::var("CHROMIUM").unwrap_or_default(), "chromium".into(), "chromium-browser".into()] {
        if c.is_empty() {
            continue;
        }
        if let Ok(o) = Command::new("sh").args(["-c", &format!("command -v {c}")]).output() {
            let p = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if o.status.success() && !p.is_empty() {
                return PathBuf::from(p);
            }
        }
    }
    panic!("Chromium is missing: run .ci/setup (it installs Debian's `chromium`), or set CHROMIUM");
}

/// A DevTools session on one page.
struct Cdp {
    ws: tungstenite::WebSocket<TcpStream>,
    id: u64,
    events: Vec<Value>,
}

impl Cdp {
    fn connect(url: &str) -> Self {
        let hostport = url.trim_start_matches("ws://").split('/').next().unwrap().to_string();
        let stream = TcpStream::connect(&hostport).unwrap();
        stream.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        let (ws, _) = tungstenite::client(url, stream).expect("DevTools websocket");
        Self { ws, id: 0, events: Vec::new() }
    }

    fn read(&mut self) -> Option<Value> {
        match self.ws.read() {
            Ok(tungstenite::Message::Text(t)) => serde_json::from_str(t.as_str()).ok(),
            Ok(_) => None,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                None
            }
            Err(e) => panic!("DevTools connection: {e}"),
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        self.id += 1;
        let id = self.id;
        self.ws
            .send(tungstenite::Message::Text(
                json!({ "id": id, "method": method, "params": params }).to_string().into(),
            ))
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if let Some(v) = self.read() {
                if v["id"].as_u64() == Some(id) {
                    assert!(v.get("error").is_none(), "{method}: {v}");
                    return v["result"].clone();
                }
                if v.get("method").is_some() {
                    self.events.push(v);
                }
            }
        }
        panic!("{method}: no answer in 20 s");
    }

    fn eval(&mut self, expr: &str) -> Value {
        self.call("Runtime.evaluate", json!({ "expression": expr, "returnByValue": true }))["result"]["value"].clone()
    }

    fn screenshot(&mut self) -> String {
        self.call("Page.captureScreenshot", json!({ "format": "png" }))["data"].as_str().unwrap().to_string()
    }

    /// Console errors and uncaught exceptions seen so far.
    fn errors(&mut self) -> Vec<Value> {
        while let Some(v) = self.read() {
            if v.get("method").is_some() {
                self.events.push(v);
            }
        }
        self.events
            .iter()
            .filter(|e| match e["method"].as_str() {
                Some("Runtime.exceptionThrown") => true,
                Some("Runtime.consoleAPICalled") => e["params"]["type"] == "error",
                Some("Log.entryAdded") => e["params"]["entry"]["level"] == "error",
                _ => false,
            })
            .cloned()
            .collect()
    }
}

/// The body of a GET (empty on any error: the caller retries). Chromium's DevTools server keeps
/// the connection open, so the body is read by its Content-Length.
fn http_get(hostport: &str, path: &str) -> String {
    let get = || -> std::io::Result<String> {
        let s = TcpStream::connect(hostport)?;
        s.set_read_timeout(Some(Duration::from_secs(5)))?;
        write!(&s, "GET {path} HTTP/1.1\r\nHost: {hostport}\r\nConnection: close\r\n\r\n")?;
        let mut r = BufReader::new(s);
        let mut len = 0usize;
        loop {
            let mut l = String::new();
            if r.read_line(&mut l)? == 0 || l.trim().is_empty() {
                break;
            }
            if let Some((k, v)) = l.split_once(':') {
                if k.eq_ignore_ascii_case("content-length") {
                    len = v.trim().parse().unwrap_or(0);
                }
            }
        }
        let mut body = vec![0u8; len];
        r.read_exact(&mut body)?;
        Ok(String::from_utf8_lossy(&body).into_owned())
    };
    get().unwrap_or_default()
}

/// A child process ended (SIGTERM by pid, then SIGKILL) when the test ends, pass or panic.
struct Ends(Child);

impl Drop for Ends {
    fn drop(&mut self) {
        end(&mut self.0);
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn models(stencil: &Path, swarm: &Path) -> Vec<Option<String>> {
    let o = Command::new(stencil).args(["status", "--once", "--json", "--config"]).arg(swarm).output().unwrap();
    let rows: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap_or_default();
    rows.iter().map(|r| r["model"].as_str().map(String::from)).collect()
}

/// Ends a child by its pid: SIGTERM (the demo then ends its own children), then SIGKILL.
fn end(child: &mut Child) {
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(10) {
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn the_view_shows_the_demo_live_in_chromium_and_a_click_switches_the_swarm() {
    let chromium = chromium();
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(sim.exists(), "{} is missing: run `cargo test --workspace --release`", sim.display());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let port = free_port();
    let mut demo = Ends(
        Command::new(&sim)
            .args([
                "demo",
                "--no-probe-flight",
                "--vehicles",
                &N.to_string(),
                "--duration",
                "15",
                "--view",
                &port.to_string(),
                "--out",
            ])
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    let (tx, rx) = mpsc::channel::<(Instant, String)>();
    let stdout = demo.0.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("demo: {line}");
            let _ = tx.send((Instant::now(), line));
        }
    });
    let wait_for = |what: &str, secs: u64| -> Instant {
        let deadline = Instant::now() + Duration::from_secs(secs);
        while Instant::now() < deadline {
            if let Ok((t, l)) = rx.recv_timeout(Duration::from_millis(200)) {
                if l.contains(what) {
                    return t;
                }
            }
        }
        panic!("the demo did not print {what:?} within {secs} s");
    };
    wait_for("stencil view: http://", 60);
    let url = format!("http://127.0.0.1:{port}/");

    let profile = dir.path().join("chromium-profile");
    let mut browser = Ends(
        Command::new(&chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--remote-debugging-port=0",
                "--window-size=1400,900",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(&url)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut err = BufReader::new(browser.0.stderr.take().unwrap());
    let mut devtools = String::new();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(30) {
        let mut l = String::new();
        if err.read_line(&mut l).unwrap_or(0) == 0 {
            break;
        }
        if let Some(u) = l.trim().strip_prefix("DevTools listening on ") {
            devtools = u.to_string();
            break;
        }
    }
    assert!(!devtools.is_empty(), "Chromium printed no DevTools address");
    std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
    let hostport = devtools.trim_start_matches("ws://").split('/').next().unwrap().to_string();
    let page_ws = {
        let t = Instant::now();
        loop {
            let list: Value = serde_json::from_str(&http_get(&hostport, "/json/list")).unwrap_or_default();
            let page = list.as_array().and_then(|l| {
                l.iter().find(|p| p["type"] == "page")?.get("webSocketDebuggerUrl")?.as_str().map(String::from)
            });
            if let Some(p) = page {
                break p;
            }
            assert!(t.elapsed() < Duration::from_secs(10), "no page target: {list}");
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    let mut cdp = Cdp::connect(&page_ws);
    for m in ["Runtime.enable", "Log.enable", "Page.enable"] {
        cdp.call(m, json!({}));
    }
    // Load it again with the console watched from the first byte.
    cdp.call("Page.navigate", json!({ "url": url }));

    let formed = wait_for("flying floppy (Model A)", 150);
    let shown = loop {
        let d = cdp.eval("document.body.dataset.drones || '0'");
        if d == json!(N.to_string()) {
            break Instant::now();
        }
        assert!(formed.elapsed() < Duration::from_secs(2), "the page showed {d} of {N} drones 2 s after form-up");
        std::thread::sleep(Duration::from_millis(100));
    };
    println!("page shows {N} drones {:.2} s after form-up", shown.saturating_duration_since(formed).as_secs_f64());
    assert_eq!(cdp.eval("document.body.dataset.model"), json!("floppy"));
    let a = cdp.screenshot();
    let b = rig::wait::until(Duration::from_secs(5), rig::wait::POLL, || cdp.screenshot(), |b| *b != a);
    assert_ne!(a, b, "every screenshot for 5 s is the first one: the page does not update");
    let frames = cdp.eval("Number(document.body.dataset.frames)").as_f64().unwrap();
    assert!(frames >= 10.0, "{frames} frames drawn");

    // The click: floppy → rigid through the page's own button (signed ground commands).
    let swarm = out.join("swarm.toml");
    assert!(models(&stencil, &swarm).iter().all(|m| m.as_deref() == Some("floppy")));
    assert_eq!(cdp.eval("document.getElementById('btn-rigid') !== null"), json!(true));
    let clicked = Instant::now();
    cdp.eval("document.getElementById('btn-rigid').click()");
    let switched = loop {
        let m = models(&stencil, &swarm);
        if m.len() == N && m.iter().all(|m| m.as_deref() == Some("rigid")) {
            break clicked.elapsed();
        }
        assert!(clicked.elapsed() < Duration::from_secs(8), "the swarm did not switch after the click: {m:?}");
    };
    println!("every daemon's heartbeat shows rigid {:.2} s after the click", switched.as_secs_f64());
    assert!(formed.elapsed() < Duration::from_secs(15), "the demo's own switch may have come first");
    let t = Instant::now();
    while cdp.eval("document.body.dataset.lastCommand || ''") != json!("rigid:true") {
        assert!(t.elapsed() < Duration::from_secs(8), "the page did not report the command confirmed");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(cdp.eval("document.body.dataset.model"), json!("rigid"));
    // A picture for docs/ when asked (base64 PNG text: `base64 -d FILE > view.png`).
    if let Ok(p) = std::env::var("STENCIL_VIEW_SCREENSHOT_B64") {
        std::thread::sleep(Duration::from_secs(3));
        std::fs::write(p, cdp.screenshot()).unwrap();
    }
    let errors = cdp.errors();
    assert!(errors.is_empty(), "console errors: {errors:?}");
    drop(browser);

    // The demo lands and writes its flight log; bounded.
    let t = Instant::now();
    while demo.0.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(150) {
            panic!("the demo did not finish in 150 s");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let log = std::fs::read_to_string(out.join("flight.jsonl")).unwrap();
    assert!(log.lines().next().unwrap().contains("stencil-flight-log/1"));
    assert!(
        log.lines().any(|l| l.contains("\"kind\":\"command\"") && l.contains("\"rigid\"")),
        "the click is in the log"
    );
}
