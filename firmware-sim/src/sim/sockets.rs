//! The simulators' sockets (the `run` shell's and the JSON backend's): an address resolved from
//! the config's host and port, bound non-blocking and handed to tokio, with one error type.

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;

use tokio::net::{TcpListener, UdpSocket};

#[derive(Debug, thiserror::Error)]
pub enum SocketError {
    #[error("binding {0}: {1}")]
    Bind(String, std::io::Error),
    #[error("address {0}: {1}")]
    Address(String, String),
}

/// The first address `host`:`port` names.
pub fn resolve(host: &str, port: u16) -> Result<SocketAddr, SocketError> {
    (host, port)
        .to_socket_addrs()
        .map_err(|e| SocketError::Address(format!("{host}:{port}"), e.to_string()))?
        .next()
        .ok_or_else(|| SocketError::Address(format!("{host}:{port}"), "no address".into()))
}

/// A UDP socket on `host`:`port` (0: any free port).
pub fn udp(host: &str, port: u16) -> Result<Arc<UdpSocket>, SocketError> {
    let addr = resolve(host, port)?;
    let bind = |e| SocketError::Bind(addr.to_string(), e);
    let s = std::net::UdpSocket::bind(addr).map_err(bind)?;
    s.set_nonblocking(true).map_err(bind)?;
    Ok(Arc::new(UdpSocket::from_std(s).map_err(bind)?))
}

/// A TCP listener on `host`:`port` (0: any free port).
pub fn tcp(host: &str, port: u16) -> Result<Arc<TcpListener>, SocketError> {
    let addr = resolve(host, port)?;
    let bind = |e| SocketError::Bind(addr.to_string(), e);
    let s = std::net::TcpListener::bind(addr).map_err(bind)?;
    s.set_nonblocking(true).map_err(bind)?;
    Ok(Arc::new(TcpListener::from_std(s).map_err(bind)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn binds_free_ports_and_names_a_bad_host() {
        let u = udp("127.0.0.1", 0).unwrap();
        assert_ne!(u.local_addr().unwrap().port(), 0);
        let t = tcp("127.0.0.1", 0).unwrap();
        assert_ne!(t.local_addr().unwrap().port(), 0);
        let e = udp("no-such-host.invalid", 1).unwrap_err().to_string();
        assert!(e.starts_with("address no-such-host.invalid:1: "), "{e}");
        let taken = u.local_addr().unwrap().port();
        let e = udp("127.0.0.1", taken).unwrap_err().to_string();
        assert!(e.starts_with(&format!("binding 127.0.0.1:{taken}: ")), "{e}");
    }
}
