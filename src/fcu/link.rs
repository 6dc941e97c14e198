//! The async shell of the autopilot link: `udpin:HOST:PORT` (listen; reply to the address the
//! autopilot session locked onto, as PX4 SITL's onboard link expects), `udpout:HOST:PORT` (send
//! to a fixed address; datagrams from anywhere else are dropped and counted) and
//! `serial:/dev/ttyXXX:BAUD` (a reader thread over `serialport` that reopens the port after an
//! error). Frames are the `mavlink` crate's (MAVLink 1 and 2 in, MAVLink 2 out).

use std::io;
use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkReader};
use thiserror::Error;
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

#[derive(Debug, Error)]
pub enum LinkError {
    #[error("link {0:?}: expected udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE:BAUD")]
    Spec(String),
    #[error("link {spec}: {source}")]
    Io { spec: String, source: io::Error },
}

/// One autopilot link.
pub enum Link {
    Udp { sock: UdpSocket, peer: Option<SocketAddr>, fixed: bool, foreign: u64 },
    Serial { rx: mpsc::Receiver<(MavHeader, MavMessage)>, tx: std::sync::mpsc::Sender<Vec<u8>> },
}

impl Link {
    pub async fn open(spec: &str) -> Result<Self, LinkError> {
        let io_err = |source| LinkError::Io { spec: spec.to_string(), source };
        let bad = || LinkError::Spec(spec.to_string());
        if let Some(addr) = spec.strip_prefix("udpin:") {
            let sock = UdpSocket::bind(addr).await.map_err(io_err)?;
            Ok(Link::Udp { sock, peer: None, fixed: false, foreign: 0 })
        } else if let Some(addr) = spec.strip_prefix("udpout:") {
            let peer: SocketAddr = tokio::net::lookup_host(addr).await.map_err(io_err)?.next().ok_or_else(bad)?;
            let local = if peer.ip().is_loopback() { "127.0.0.1:0" } else { "0.0.0.0:0" };
            let sock = UdpSocket::bind(local).await.map_err(io_err)?;
            Ok(Link::Udp { sock, peer: Some(peer), fixed: true, foreign: 0 })
        } else if let Some(rest) = spec.strip_prefix("serial:") {
            let (path, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
            let baud: u32 = baud.parse().map_err(|_| bad())?;
            Ok(serial(path.to_string(), baud))
        } else {
            Err(bad())
        }
    }

    /// The local address (UDP), for logs and tests.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match self {
            Link::Udp { sock, .. } => sock.local_addr().ok(),
            Link::Serial { .. } => None,
        }
    }

    /// The next frames (a datagram may hold several) and where they came from (`None`: the
    /// serial port). Malformed bytes are skipped.
    pub async fn recv(&mut self) -> (Option<SocketAddr>, Vec<(MavHeader, MavMessage)>) {
        match self {
            Link::Udp { sock, peer, fixed, foreign } => {
                let mut buf = [0u8; 2048];
                let Ok((n, from)) = sock.recv_from(&mut buf).await else { return (None, Vec::new()) };
                if *fixed && Some(from) != *peer {
                    *foreign += 1;
                    return (Some(from), Vec::new());
                }
                let mut r = MavlinkReader::new(&buf[..n]);
                (Some(from), std::iter::from_fn(|| r.read_any_message::<MavMessage>().ok()).collect())
            }
            Link::Serial { rx, .. } => match rx.recv().await {
                Some(f) => (None, vec![f]),
                None => std::future::pending().await,
            },
        }
    }

    /// Where a `udpin` link replies: the address the autopilot session trusts.
    pub fn set_peer(&mut self, to: Option<SocketAddr>) {
        if let Link::Udp { peer, fixed: false, .. } = self {
            *peer = to;
        }
    }

    /// Datagrams a `udpout` link dropped because they came from elsewhere.
    pub fn foreign(&self) -> u64 {
        match self {
            Link::Udp { foreign, .. } => *foreign,
            Link::Serial { .. } => 0,
        }
    }

    /// Sends one frame; silently nothing while a `udpin` link has not heard its peer yet.
    pub async fn send(&mut self, frame: &[u8]) {
        match self {
            Link::Udp { sock, peer: Some(p), .. } => {
                if let Err(e) = sock.send_to(frame, *p).await {
                    tracing::debug!(error = %e, "autopilot link send failed");
                }
            }
            Link::Udp { peer: None, .. } => {}
            Link::Serial { tx, .. } => {
                let _ = tx.send(frame.to_vec());
            }
        }
    }
}

/// A serial link: one thread reads frames, one writes; both reopen the port after an error.
fn serial(path: String, baud: u32) -> Link {
    let (frames_tx, rx) = mpsc::channel(256);
    let (tx, out_rx) = std::sync::mpsc::channel::<Vec<u8>>();
    let port: std::sync::Arc<std::sync::Mutex<Option<Box<dyn serialport::SerialPort>>>> = Default::default();
    let writer_port = port.clone();
    std::thread::spawn(move || {
        for frame in out_rx {
            if let Some(p) = writer_port.lock().ok().and_then(|mut g| g.as_mut().and_then(|p| p.try_clone().ok())) {
                let mut p = p;
                let _ = io::Write::write_all(&mut p, &frame);
            }
        }
    });
    std::thread::spawn(move || loop {
        match serialport::new(&path, baud).timeout(std::time::Duration::from_millis(200)).open() {
            Ok(p) => {
                let reader = match p.try_clone() {
                    Ok(r) => r,
                    Err(_) => continue,
                };
                if let Ok(mut g) = port.lock() {
                    *g = Some(p);
                }
                let mut r = MavlinkReader::new(reader);
                loop {
                    match r.read_any_message::<MavMessage>() {
                        Ok(f) => {
                            if frames_tx.blocking_send(f).is_err() {
                                return;
                            }
                        }
                        Err(mavlink::error::MessageReadError::Io(e)) if e.kind() != io::ErrorKind::TimedOut => break,
                        Err(_) => {}
                    }
                }
                tracing::warn!(path, "serial link error: reopening");
            }
            Err(e) => tracing::warn!(path, error = %e, "cannot open the serial port; retrying"),
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    });
    Link::Serial { rx, tx }
}
