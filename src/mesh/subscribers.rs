//! Ground stations subscribed to a daemon's status. A subscription is a GCS HEARTBEAT from a
//! ground id; it lasts [`LEASE`] seconds and earns the subscriber as many bytes of status as
//! the heartbeat itself had (capped at [`MAX_CREDIT`]), so a reply is never larger in total
//! than the requests that caused it and a forged source address cannot make a daemon flood a
//! victim. At most [`MAX_SUBSCRIBERS`] at once; later ones are refused until a lease ends.
//! Pure: `now` and datagram sizes are passed in.

use std::net::SocketAddr;

pub const MAX_SUBSCRIBERS: usize = 8;
/// Seconds a subscription lasts without a new heartbeat.
pub const LEASE: f64 = 5.0;
/// Bytes of credit a subscriber may hold (one status burst with room to spare).
pub const MAX_CREDIT: usize = 1024;

#[derive(Clone, Debug)]
struct Subscriber {
    addr: SocketAddr,
    last: f64,
    credit: usize,
}

/// What hearing a subscription did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subscribed {
    Renewed,
    New,
    /// Already [`MAX_SUBSCRIBERS`]: refused.
    Full,
}

#[derive(Clone, Debug, Default)]
pub struct Subscribers {
    list: Vec<Subscriber>,
}

impl Subscribers {
    /// A subscription heartbeat of `bytes` from `addr`.
    pub fn hear(&mut self, now: f64, addr: SocketAddr, bytes: usize) -> Subscribed {
        self.expire(now);
        if let Some(s) = self.list.iter_mut().find(|s| s.addr == addr) {
            s.last = now;
            s.credit = (s.credit + bytes).min(MAX_CREDIT);
            return Subscribed::Renewed;
        }
        if self.list.len() >= MAX_SUBSCRIBERS {
            return Subscribed::Full;
        }
        self.list.push(Subscriber { addr, last: now, credit: bytes.min(MAX_CREDIT) });
        Subscribed::New
    }

    pub fn expire(&mut self, now: f64) {
        self.list.retain(|s| now - s.last < LEASE);
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// The subscribers that can afford a frame of `bytes`, charged for it.
    pub fn charge(&mut self, bytes: usize) -> Vec<SocketAddr> {
        self.list
            .iter_mut()
            .filter(|s| s.credit >= bytes)
            .map(|s| {
                s.credit -= bytes;
                s.addr
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn replies_never_exceed_the_requests_bytes() {
        let mut s = Subscribers::default();
        assert_eq!(s.hear(0.0, addr(1), 34), Subscribed::New);
        assert_eq!(s.charge(21), vec![addr(1)]);
        assert_eq!(s.charge(21), Vec::<SocketAddr>::new(), "13 bytes left");
        s.hear(0.1, addr(1), 34);
        assert_eq!(s.charge(40), vec![addr(1)]);
        for _ in 0..1000 {
            s.hear(0.2, addr(1), 34);
        }
        let sent: usize = std::iter::from_fn(|| (!s.charge(40).is_empty()).then_some(40)).sum();
        assert!(sent <= MAX_CREDIT, "credit is capped: {sent}");
    }

    #[test]
    fn subscribers_are_capped_and_leases_expire() {
        let mut s = Subscribers::default();
        for p in 0..MAX_SUBSCRIBERS as u16 {
            assert_eq!(s.hear(0.0, addr(p), 21), Subscribed::New);
        }
        assert_eq!(s.hear(0.0, addr(999), 21), Subscribed::Full);
        assert_eq!(s.hear(LEASE + 1.0, addr(999), 21), Subscribed::New, "the others' leases ended");
        assert_eq!(s.len(), 1);
    }
}
