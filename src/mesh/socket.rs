//! The mesh's UDP socket: bound to the configured address, sending every frame to each
//! configured peer address (fan-out on one machine, no root needed) or to a broadcast /
//! multicast address between hosts. Own frames that come back are dropped by system id.

use std::io;
use std::net::SocketAddr;

use tokio::net::UdpSocket;

pub struct MeshSocket {
    sock: UdpSocket,
    peers: Vec<SocketAddr>,
}

impl MeshSocket {
    pub async fn bind(bind: SocketAddr, send_to: &[SocketAddr]) -> io::Result<Self> {
        let sock = UdpSocket::bind(bind).await?;
        sock.set_broadcast(true)?;
        for a in send_to {
            if let (SocketAddr::V4(m), std::net::IpAddr::V4(ifc)) = (a, bind.ip()) {
                if m.ip().is_multicast() {
                    sock.join_multicast_v4(*m.ip(), ifc)?;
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

    pub async fn recv(&self, buf: &mut [u8]) -> io::Result<(usize, SocketAddr)> {
        self.sock.recv_from(buf).await
    }

    /// To every peer; errors (a peer not up yet) are ignored.
    pub async fn fan_out(&self, frame: &[u8]) {
        for p in &self.peers {
            let _ = self.sock.send_to(frame, p).await;
        }
    }

    pub async fn send_to(&self, frame: &[u8], to: SocketAddr) {
        let _ = self.sock.send_to(frame, to).await;
    }
}
