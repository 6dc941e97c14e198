//! The async shell of the autopilot link ([`Endpoint`] says which): `udpin` (listen; reply to
//! the address the autopilot session locked onto, as PX4 SITL's onboard link expects),
//! `udpout` (send to a fixed address; datagrams from anywhere else are dropped and counted),
//! `serial` (a reader thread over `serialport` that reopens the port after an error), `tcpout`
//! (a reader thread that reconnects every second while the connection is down) and `tcpin`
//! (accepts one connection at a time). Frames are the `mavlink` crate's (MAVLink 1 and 2 in,
//! MAVLink 2 out).

use std::io;
use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkReader};
use thiserror::Error;
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

use super::endpoint::{Endpoint, EndpointError};

#[derive(Debug, Error)]
pub enum LinkError {
    #[error(transparent)]
    Spec(#[from] EndpointError),
    #[error("link {0:?}: the name resolves to no address")]
    Unresolved(String),
    #[error("link {spec}: {error}")]
    Io { spec: String, error: io::Error },
}

/// One autopilot link.
pub enum Link {
    Udp {
        sock: UdpSocket,
        peer: Option<SocketAddr>,
        fixed: bool,
        foreign: u64,
        /// The receive buffer, reused (not zeroed again for every datagram).
        buf: Box<[u8; 2048]>,
    },
    /// A byte stream (serial port or TCP) served by threads.
    Stream { rx: mpsc::Receiver<(MavHeader, MavMessage)>, tx: std::sync::mpsc::Sender<Vec<u8>> },
}

impl Link {
    pub async fn open(spec: &str) -> Result<Self, LinkError> {
        let io_err = |error| LinkError::Io { spec: spec.to_string(), error };
        match Endpoint::parse(spec)? {
            Endpoint::UdpIn(addr) => {
                let sock = UdpSocket::bind(addr).await.map_err(io_err)?;
                Ok(Link::Udp { sock, peer: None, fixed: false, foreign: 0, buf: Box::new([0; 2048]) })
            }
            Endpoint::UdpOut { host, port } => {
                let peer = tokio::net::lookup_host((host.as_str(), port))
                    .await
                    .map_err(io_err)?
                    .next()
                    .ok_or_else(|| LinkError::Unresolved(spec.to_string()))?;
                let local = if peer.ip().is_loopback() { "127.0.0.1:0" } else { "0.0.0.0:0" };
                let sock = UdpSocket::bind(local).await.map_err(io_err)?;
                Ok(Link::Udp { sock, peer: Some(peer), fixed: true, foreign: 0, buf: Box::new([0; 2048]) })
            }
            Endpoint::Serial { path, baud } => Ok(serial(path, baud)),
            Endpoint::TcpOut { host, port } => Ok(tcp_out(host, port)),
            Endpoint::TcpIn(addr) => {
                let listener = std::net::TcpListener::bind(addr).map_err(io_err)?;
                Ok(tcp_in(listener))
            }
        }
    }

    /// The local address (UDP), for logs and tests.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match self {
            Link::Udp { sock, .. } => sock.local_addr().ok(),
            Link::Stream { .. } => None,
        }
    }

    /// The next frames (a datagram may hold several) and where they came from (`None`: the
    /// serial port). Malformed bytes are skipped.
    pub async fn recv(&mut self) -> (Option<SocketAddr>, Vec<(MavHeader, MavMessage)>) {
        let mut frames = Vec::new();
        let from = self.recv_into(&mut frames).await;
        (from, frames)
    }

    /// [`Self::recv`] into `frames` (cleared first), which the daemon's loop reuses.
    pub async fn recv_into(&mut self, frames: &mut Vec<(MavHeader, MavMessage)>) -> Option<SocketAddr> {
        frames.clear();
        match self {
            Link::Udp { sock, peer, fixed, foreign, buf } => {
                let Ok((n, from)) = sock.recv_from(&mut buf[..]).await else { return None };
                if *fixed && Some(from) != *peer {
                    *foreign += 1;
                    return Some(from);
                }
                // One frame's read-ahead (280 bytes), not the default 16 KiB, allocated per datagram.
                let mut r = MavlinkReader::with_capacity(1, &buf[..n]);
                frames.extend(std::iter::from_fn(|| r.read_any_message::<MavMessage>().ok()));
                Some(from)
            }
            Link::Stream { rx, .. } => match rx.recv().await {
                Some(f) => {
                    frames.push(f);
                    None
                }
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
            Link::Stream { .. } => 0,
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
            Link::Stream { tx, .. } => {
                let _ = tx.send(frame.to_vec());
            }
        }
    }
}

/// One end of a byte stream: what reads frames and what writes them.
type Halves = (Box<dyn io::Read + Send>, Box<dyn io::Write + Send>);

/// A stream link: one thread (re)opens the stream with `open` and reads frames until it
/// fails, one writes; frames written while the stream is down are dropped (the daemon's
/// setpoints are streamed, a stale one is worth nothing).
fn stream_link(name: String, mut open: impl FnMut() -> io::Result<Halves> + Send + 'static) -> Link {
    let (frames_tx, rx) = mpsc::channel(256);
    let (tx, out_rx) = std::sync::mpsc::channel::<Vec<u8>>();
    let writer: std::sync::Arc<std::sync::Mutex<Option<Box<dyn io::Write + Send>>>> = Default::default();
    let w = writer.clone();
    std::thread::spawn(move || {
        for frame in out_rx {
            if let Ok(mut g) = w.lock() {
                if let Some(out) = g.as_mut() {
                    if io::Write::write_all(out, &frame).is_err() {
                        *g = None;
                    }
                }
            }
        }
    });
    std::thread::spawn(move || loop {
        match open() {
            Ok((reader, out)) => {
                if let Ok(mut g) = writer.lock() {
                    *g = Some(out);
                }
                tracing::info!(link = %name, "autopilot link open");
                let mut r = MavlinkReader::new(reader);
                loop {
                    match r.read_any_message::<MavMessage>() {
                        Ok(f) => {
                            if frames_tx.blocking_send(f).is_err() {
                                return;
                            }
                        }
                        Err(mavlink::error::MessageReadError::Io(e))
                            if !matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock) =>
                        {
                            break
                        }
                        Err(_) => {}
                    }
                }
                if let Ok(mut g) = writer.lock() {
                    *g = None;
                }
                tracing::warn!(link = %name, "autopilot link closed: reopening");
            }
            Err(e) => tracing::warn!(link = %name, error = %e, "cannot open the autopilot link; retrying"),
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    });
    Link::Stream { rx, tx }
}

/// A serial port, reopened after an error.
fn serial(path: String, baud: u32) -> Link {
    stream_link(format!("serial:{path}:{baud}"), move || {
        let p = serialport::new(&path, baud).timeout(std::time::Duration::from_millis(200)).open()?;
        let reader = p.try_clone()?;
        Ok((Box::new(reader) as Box<dyn io::Read + Send>, Box::new(p) as Box<dyn io::Write + Send>))
    })
}

/// A TCP client (ArduPilot SITL's 5760, mavlink-router, MAVProxy outputs), reconnecting.
fn tcp_out(host: String, port: u16) -> Link {
    stream_link(format!("tcpout:{host}:{port}"), move || {
        let s = std::net::TcpStream::connect((host.as_str(), port))?;
        s.set_nodelay(true)?;
        Ok((Box::new(s.try_clone()?) as Box<dyn io::Read + Send>, Box::new(s) as Box<dyn io::Write + Send>))
    })
}

/// A TCP server taking one connection at a time.
fn tcp_in(listener: std::net::TcpListener) -> Link {
    let name = listener.local_addr().map_or_else(|_| "tcpin".to_string(), |a| format!("tcpin:{a}"));
    stream_link(name, move || {
        let (s, _) = listener.accept()?;
        s.set_nodelay(true)?;
        Ok((Box::new(s.try_clone()?) as Box<dyn io::Read + Send>, Box::new(s) as Box<dyn io::Write + Send>))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::time::Duration;

    fn heartbeat_frame(sysid: u8) -> Vec<u8> {
        let mut buf = Vec::new();
        let h = MavHeader { system_id: sysid as u32, component_id: 1, sequence: 0 };
        let msg = MavMessage::HEARTBEAT(mavlink::dialects::ardupilotmega::HEARTBEAT_DATA::default());
        mavlink::write_v2_msg(&mut buf, h, &msg).expect("encodes");
        buf
    }

    async fn next_sysid(link: &mut Link) -> u8 {
        loop {
            let (_, frames) = tokio::time::timeout(Duration::from_secs(5), link.recv()).await.expect("a frame in 5 s");
            if let Some((h, _)) = frames.first() {
                return h.system_id as u8;
            }
        }
    }

    /// ArduPilot SITL's TCP port, played by a real listener: frames both ways, and after the
    /// autopilot drops the connection the link connects again by itself.
    #[tokio::test]
    async fn tcpout_carries_frames_both_ways_and_reconnects_after_a_drop() {
        let server = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = server.local_addr().unwrap().port();
        let mut link = Link::open(&format!("tcpout:127.0.0.1:{port}")).await.unwrap();
        for round in 1..=2u8 {
            let (mut s, _) = server.accept().unwrap();
            s.write_all(&heartbeat_frame(round)).unwrap();
            assert_eq!(next_sysid(&mut link).await, round);
            link.send(&heartbeat_frame(200 + round)).await;
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            let mut got = [0u8; 12];
            s.read_exact(&mut got).unwrap();
            assert_eq!(got[5], 200 + round, "the companion's frame reached the autopilot (sysid byte)");
            drop(s);
        }
    }

    #[tokio::test]
    async fn tcpin_takes_a_connection_and_a_bad_spec_is_refused() {
        let probe = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = probe.local_addr().unwrap().port();
        drop(probe);
        let mut link = Link::open(&format!("tcpin:127.0.0.1:{port}")).await.unwrap();
        let mut c = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        c.write_all(&heartbeat_frame(7)).unwrap();
        assert_eq!(next_sysid(&mut link).await, 7);
        assert!(matches!(Link::open("udpbcast:0.0.0.0:14550").await, Err(LinkError::Spec(_))));
        assert!(matches!(Link::open("tcpout:").await, Err(LinkError::Spec(_))));
    }
}
