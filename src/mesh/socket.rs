//! The mesh's UDP socket: bound to the configured address, sending every frame to each
//! configured peer address (fan-out on one machine, no root needed) or to a broadcast /
//! multicast address between hosts. Own frames that come back are dropped by system id.
//!
//! The socket is *polled*, not awaited: the daemon drains it at each control and publish tick.
//! A swarm of N sends a daemon 20·(N−1) datagrams a second; waking for each one cost more CPU
//! than the whole control loop (docs/performance-daemon.md), while the control tick needs only
//! the newest report of each neighbour. The kernel's receive buffer holds them meanwhile.

use std::io;
use std::net::{SocketAddr, UdpSocket};

pub struct MeshSocket {
    sock: UdpSocket,
    peers: Vec<SocketAddr>,
}

impl MeshSocket {
    /// `shared`: SO_REUSEADDR, so that daemons on one host share the port of a multicast or
    /// broadcast mesh (`mesh.shared_port`).
    pub fn bind(bind: SocketAddr, send_to: &[SocketAddr], shared: bool) -> io::Result<Self> {
        let s = socket2::Socket::new(socket2::Domain::for_address(bind), socket2::Type::DGRAM, None)?;
        s.set_reuse_address(shared)?;
        // The socket is drained at the control rate: its buffer must hold a drain interval of a
        // large swarm's reports with margin for a scheduling stall (64 drones: 1260 datagrams/s;
        // the default ~210 kB holds ~0.2 s). Best effort: the kernel caps it at rmem_max.
        let _ = s.set_recv_buffer_size(1 << 20);
        s.bind(&bind.into())?;
        let sock: UdpSocket = s.into();
        sock.set_nonblocking(true)?;
        sock.set_broadcast(true)?;
        for a in send_to {
            if let (SocketAddr::V4(m), std::net::IpAddr::V4(ifc)) = (a, bind.ip()) {
                if m.ip().is_multicast() {
                    sock.join_multicast_v4(m.ip(), &ifc)?;
                }
            }
        }
        let me = sock.local_addr()?;
        let peers = send_to.iter().copied().filter(|a| *a != me).collect();
        Ok(Self { sock, peers })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.sock.local_addr()
    }

    /// The next waiting datagram, or `None` when the buffer is empty (or the socket failed:
    /// a UDP socket has no state to lose, the next tick tries again).
    pub fn try_recv(&self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
        match self.sock.recv_from(buf) {
            Ok(r) => Some(r),
            Err(e) => {
                if e.kind() != io::ErrorKind::WouldBlock {
                    tracing::debug!(error = %e, "mesh receive failed");
                }
                None
            }
        }
    }

    /// To every peer; errors (a peer not up yet, a full send buffer) drop the frame: the next
    /// publish replaces it. The number of datagrams sent.
    pub fn fan_out(&self, frame: &[u8]) -> usize {
        for p in &self.peers {
            let _ = self.sock.send_to(frame, p);
        }
        self.peers.len()
    }

    pub fn send_to(&self, frame: &[u8], to: SocketAddr) {
        let _ = self.sock.send_to(frame, to);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagrams_wait_in_the_buffer_until_drained() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let a = MeshSocket::bind(any, &[], false).unwrap();
        let b = MeshSocket::bind(any, &[a.local_addr().unwrap()], false).unwrap();
        let mut buf = [0u8; 64];
        assert!(a.try_recv(&mut buf).is_none(), "nothing sent yet");
        for k in 0..5u8 {
            b.fan_out(&[k; 3]);
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        let got: Vec<u8> = std::iter::from_fn(|| a.try_recv(&mut buf).map(|(n, _)| buf[..n][0])).collect();
        assert_eq!(got, vec![0, 1, 2, 3, 4]);
        assert!(a.try_recv(&mut buf).is_none());
    }
}
