//! The mesh's UDP socket: bound to the configured address, sending every frame to each
//! configured peer address (fan-out on one machine, no root needed) or to a broadcast /
//! multicast address between hosts. Own frames that come back are dropped by system id.
//!
//! The socket is *polled*, not awaited: the daemon drains it at each control and publish tick.
//! A swarm of N sends a daemon 20·(N−1) datagrams a second; waking for each one cost more CPU
//! than the whole control loop (docs/performance-daemon.md), while the control tick needs only
//! the newest report of each neighbour. The kernel's receive buffer holds them meanwhile.
//!
//! Reads and sends are batched: on Linux one `recvmmsg` reads up to [`BATCH`] waiting datagrams
//! and one `sendmmsg` sends a frame to up to [`BATCH`] addresses (a fan-out report to 15 peers
//! was 15 `sendto`s, a tick's drain 8 `recvfrom`s); elsewhere one call per datagram. The
//! buffers are allocated once ([`Batch`]). [`MeshSocket::calls`] counts the system calls made.

use std::io;
use std::net::{SocketAddr, UdpSocket};

/// Datagrams read, or addresses sent to, per system call.
pub const BATCH: usize = 32;
/// Bytes kept of one datagram (a MAVLink 2 frame is at most 280; the rest of a longer datagram
/// is cut, as a `recv_from` into a buffer this size would).
pub const DATAGRAM: usize = 2048;

/// Receive buffers for one batch, reused by every drain.
pub struct Batch {
    bufs: Box<[[u8; DATAGRAM]]>,
    /// Length and source of each datagram read by the last call.
    got: [(usize, SocketAddr); BATCH],
    n: usize,
}

impl Default for Batch {
    fn default() -> Self {
        let nobody = SocketAddr::from(([0, 0, 0, 0], 0));
        Self { bufs: vec![[0u8; DATAGRAM]; BATCH].into_boxed_slice(), got: [(0, nobody); BATCH], n: 0 }
    }
}

impl Batch {
    /// Datagrams read by the last [`MeshSocket::recv_batch`].
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The `i`-th datagram read, and where it came from.
    pub fn get(&self, i: usize) -> (&[u8], SocketAddr) {
        let (n, from) = self.got[i];
        (&self.bufs[i][..n.min(DATAGRAM)], from)
    }
}

pub struct MeshSocket {
    sock: UdpSocket,
    peers: Vec<SocketAddr>,
    /// System calls made to receive and to send.
    calls: u64,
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
        Ok(Self { sock, peers, calls: 0 })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.sock.local_addr()
    }

    /// System calls made so far to receive and to send.
    pub fn calls(&self) -> u64 {
        self.calls
    }

    /// Reads up to `max` (at most [`BATCH`]) waiting datagrams into `batch`; the number read
    /// (0 when the buffer is empty, or the socket failed: a UDP socket has no state to lose,
    /// the next tick tries again). Fewer than `max` means the buffer was empty.
    pub fn recv_batch(&mut self, batch: &mut Batch, max: usize) -> usize {
        let max = max.min(BATCH);
        let (n, calls) = sys::recv(&self.sock, &mut batch.bufs, &mut batch.got[..max]);
        self.calls += calls;
        batch.n = n;
        n
    }

    /// The next waiting datagram, or `None` when the buffer is empty (one call; tests).
    pub fn try_recv(&mut self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
        self.calls += 1;
        recv_one(&self.sock, buf)
    }

    /// To every peer; errors (a peer not up yet, a full send buffer) drop that datagram: the
    /// next publish replaces it. The number of datagrams sent.
    pub fn fan_out(&mut self, frame: &[u8]) -> usize {
        self.calls += sys::send(&self.sock, frame, &self.peers);
        self.peers.len()
    }

    /// To each of `to`, as [`Self::fan_out`]; the number of addresses.
    pub fn send_each(&mut self, frame: &[u8], to: impl IntoIterator<Item = SocketAddr>) -> usize {
        let mut chunk = [SocketAddr::from(([0, 0, 0, 0], 0)); BATCH];
        let (mut k, mut total) = (0, 0);
        for a in to {
            chunk[k] = a;
            k += 1;
            if k == BATCH {
                self.calls += sys::send(&self.sock, frame, &chunk);
                (total, k) = (total + k, 0);
            }
        }
        if k > 0 {
            self.calls += sys::send(&self.sock, frame, &chunk[..k]);
        }
        total + k
    }

    pub fn send_to(&mut self, frame: &[u8], to: SocketAddr) {
        self.send_each(frame, [to]);
    }
}

fn recv_one(sock: &UdpSocket, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
    match sock.recv_from(buf) {
        Ok(r) => Some(r),
        Err(e) => {
            if e.kind() != io::ErrorKind::WouldBlock {
                tracing::debug!(error = %e, "mesh receive failed");
            }
            None
        }
    }
}

/// `recvmmsg`/`sendmmsg`.
#[cfg(target_os = "linux")]
mod sys {
    use std::cell::RefCell;
    use std::io::{IoSlice, IoSliceMut};
    use std::net::{SocketAddr, UdpSocket};
    use std::os::fd::AsRawFd;

    use nix::errno::Errno;
    use nix::sys::socket::{recvmmsg, sendmmsg, ControlMessage, MsgFlags, MultiHeaders, SockaddrStorage};

    use super::{BATCH, DATAGRAM};

    thread_local! {
        // The kernel's message headers for a batch. They hold raw pointers (not `Send`), so
        // they live per thread rather than in the socket, which a daemon's future carries
        // between threads in tests; allocated once per thread.
        static RECV: RefCell<Option<MultiHeaders<SockaddrStorage>>> = const { RefCell::new(None) };
        static SEND: RefCell<Option<MultiHeaders<SockaddrStorage>>> = const { RefCell::new(None) };
    }

    fn std_addr(a: &SockaddrStorage) -> Option<SocketAddr> {
        a.as_sockaddr_in()
            .map(|v4| SocketAddr::V4((*v4).into()))
            .or_else(|| a.as_sockaddr_in6().map(|v6| SocketAddr::V6((*v6).into())))
    }

    /// Up to `got.len()` datagrams into `bufs`, their lengths and sources into `got`: (datagrams
    /// read, system calls made).
    pub fn recv(sock: &UdpSocket, bufs: &mut [[u8; DATAGRAM]], got: &mut [(usize, SocketAddr)]) -> (usize, u64) {
        RECV.with_borrow_mut(|headers| {
            let headers = headers.get_or_insert_with(|| MultiHeaders::preallocate(BATCH, None));
            let mut free = bufs.iter_mut();
            let mut slices: [[IoSliceMut; 1]; BATCH] =
                std::array::from_fn(|_| [IoSliceMut::new(free.next().expect("BATCH buffers"))]);
            let want = got.len();
            match recvmmsg(sock.as_raw_fd(), headers, slices.iter_mut().take(want), MsgFlags::MSG_DONTWAIT, None) {
                Ok(read) => {
                    let mut n = 0;
                    for (slot, m) in got.iter_mut().zip(read) {
                        let from = m.address.as_ref().and_then(std_addr);
                        *slot = (m.bytes, from.unwrap_or(SocketAddr::from(([0, 0, 0, 0], 0))));
                        n += 1;
                    }
                    (n, 1)
                }
                Err(e) => {
                    if e != Errno::EAGAIN {
                        tracing::debug!(error = %e, "mesh receive failed");
                    }
                    (0, 1)
                }
            }
        })
    }

    /// `frame` to every address of `to`; one that fails is skipped (`sendmmsg` stops at the
    /// first failure: the rest go in the next call). The system calls made.
    pub fn send(sock: &UdpSocket, frame: &[u8], to: &[SocketAddr]) -> u64 {
        SEND.with_borrow_mut(|headers| {
            let headers = headers.get_or_insert_with(|| MultiHeaders::preallocate(BATCH, None));
            let one = [IoSlice::new(frame)];
            let mut addrs = [None::<SockaddrStorage>; BATCH];
            let (mut start, mut calls) = (0, 0);
            while start < to.len() {
                let chunk = &to[start..(start + BATCH).min(to.len())];
                for (a, t) in addrs.iter_mut().zip(chunk) {
                    *a = Some(SockaddrStorage::from(*t));
                }
                let none: [ControlMessage; 0] = [];
                let r = sendmmsg(
                    sock.as_raw_fd(),
                    headers,
                    std::iter::repeat_n(&one, chunk.len()),
                    &addrs[..chunk.len()],
                    none,
                    MsgFlags::MSG_DONTWAIT,
                );
                calls += 1;
                let sent = r.map_or(0, |r| r.count());
                // `sent` went; the next one failed (or all went): skip it.
                start += (sent + 1).min(chunk.len());
            }
            calls
        })
    }
}

/// One call per datagram.
#[cfg(not(target_os = "linux"))]
mod sys {
    use std::net::{SocketAddr, UdpSocket};

    use super::DATAGRAM;

    pub fn recv(sock: &UdpSocket, bufs: &mut [[u8; DATAGRAM]], got: &mut [(usize, SocketAddr)]) -> (usize, u64) {
        let mut calls = 0;
        for (i, (buf, slot)) in bufs.iter_mut().zip(got.iter_mut()).enumerate() {
            calls += 1;
            match super::recv_one(sock, buf) {
                Some(r) => *slot = r,
                None => return (i, calls),
            }
        }
        (got.len(), calls)
    }

    pub fn send(sock: &UdpSocket, frame: &[u8], to: &[SocketAddr]) -> u64 {
        for p in to {
            let _ = sock.send_to(frame, p);
        }
        to.len() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagrams_wait_in_the_buffer_until_drained() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let mut a = MeshSocket::bind(any, &[], false).unwrap();
        let mut b = MeshSocket::bind(any, &[a.local_addr().unwrap()], false).unwrap();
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

    /// 70 datagrams from two senders: batches of at most `max`, in order, each with its
    /// length and source; a short batch means the buffer is empty.
    #[test]
    fn batches_read_every_waiting_datagram_with_its_source_in_order() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let mut a = MeshSocket::bind(any, &[], false).unwrap();
        let to = a.local_addr().unwrap();
        let (mut b, mut c) = (MeshSocket::bind(any, &[to], false).unwrap(), MeshSocket::bind(any, &[], false).unwrap());
        for k in 0..35u8 {
            b.fan_out(&[k; 5]);
            c.send_each(&vec![100 + k; 1 + k as usize], [to]);
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
        let mut batch = Batch::default();
        let (mut from_b, mut from_c) = (Vec::new(), Vec::new());
        let mut sizes = Vec::new();
        loop {
            let n = a.recv_batch(&mut batch, 20);
            sizes.push(n);
            for i in 0..n {
                let (d, from) = batch.get(i);
                if from == b.local_addr().unwrap() {
                    assert_eq!(d.len(), 5);
                    from_b.push(d[0]);
                } else {
                    assert_eq!(from, c.local_addr().unwrap());
                    assert_eq!(d.len(), 1 + (d[0] - 100) as usize);
                    from_c.push(d[0]);
                }
            }
            if n < 20 {
                break;
            }
        }
        assert_eq!(sizes, vec![20, 20, 20, 10]);
        assert_eq!(from_b, (0..35).collect::<Vec<u8>>());
        assert_eq!(from_c, (100..135).collect::<Vec<u8>>());
        assert_eq!(a.recv_batch(&mut batch, BATCH), 0);
    }

    /// One send to more addresses than a batch holds, one of them unreachable: every other
    /// address gets the frame.
    #[test]
    fn a_send_to_many_reaches_every_address_past_a_failing_one() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let mut rx: Vec<MeshSocket> = (0..40).map(|_| MeshSocket::bind(any, &[], false).unwrap()).collect();
        let mut to: Vec<SocketAddr> = rx.iter().map(|s| s.local_addr().unwrap()).collect();
        // An IPv6 address from an IPv4 socket fails (EAFNOSUPPORT) in the middle of a batch.
        to.insert(7, "[::1]:9".parse().unwrap());
        let mut tx = MeshSocket::bind(any, &[], false).unwrap();
        assert_eq!(tx.send_each(b"hi", to.iter().copied()), 41);
        std::thread::sleep(std::time::Duration::from_millis(100));
        let mut buf = [0u8; 8];
        for r in &mut rx {
            assert_eq!(r.try_recv(&mut buf).map(|(n, _)| &buf[..n]), Some(&b"hi"[..]));
        }
    }
}
