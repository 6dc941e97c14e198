//! The autopilot link's address: one parser, used by `stencil check` (through the config's
//! validation) and by the daemon when it opens the link, so the two cannot disagree. Pure.
//!
//! Forms (MAVProxy/ArduPilot style, and MAVSDK's URLs as aliases):
//! - `udpin:HOST:PORT`, `udpin://HOST:PORT`, `udp://HOST:PORT`, `udp://:PORT` — listen
//!   (MAVSDK's `udp://` listens; an empty host is 0.0.0.0);
//! - `udpout:HOST:PORT`, `udpout://HOST:PORT` — send to a fixed address;
//! - `tcpout:HOST:PORT`, `tcpout://HOST:PORT`, `tcp://HOST:PORT` — connect (ArduPilot SITL's
//!   5760, mavlink-router, MAVProxy outputs), reconnecting when the connection drops;
//! - `tcpin:HOST:PORT`, `tcpin://HOST:PORT` — accept one connection at a time;
//! - `serial:DEVICE:BAUD`, `serial://DEVICE:BAUD` (`serial:///dev/ttyACM0:921600`).

use std::fmt;
use std::net::{IpAddr, SocketAddr};

use thiserror::Error;

/// A parsed link address.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// Listen on this local address.
    UdpIn(SocketAddr),
    /// Send to `host:port` (a name is resolved when the link opens).
    UdpOut {
        host: String,
        port: u16,
    },
    TcpOut {
        host: String,
        port: u16,
    },
    TcpIn(SocketAddr),
    Serial {
        path: String,
        baud: u32,
    },
}

#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("link {spec:?}: {why} (expected udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT, tcpin:HOST:PORT or serial:DEVICE:BAUD; MAVSDK's udp://, udpin://, udpout://, tcp://, tcpout://, serial:// too)")]
pub struct EndpointError {
    pub spec: String,
    pub why: Why,
}

/// What is wrong with a link address.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum Why {
    #[error("no scheme")]
    NoScheme,
    #[error("unknown scheme")]
    UnknownScheme,
    #[error("udpbcast is not supported: give the autopilot's own address with udpout")]
    Broadcast,
    #[error("serial needs DEVICE:BAUD")]
    NoBaud,
    #[error("the baud rate is not a number")]
    BaudNotANumber,
    #[error("no serial device")]
    NoDevice,
    #[error("the baud rate must be 300 … 12 000 000")]
    BaudRange,
    #[error("needs HOST:PORT")]
    NoPort,
    #[error("{0:?} is not a port (1 … 65535)")]
    BadPort(String),
    #[error("port 0 is not a port an autopilot listens on")]
    PortZero,
    #[error("{0:?} is not an IP address to listen on")]
    NotListenAddress(String),
    #[error("{0:?} is not a host name or IP address")]
    NotHost(String),
}

/// Serial speeds a UART can be asked for, baud.
const BAUD: std::ops::RangeInclusive<u32> = 300..=12_000_000;

impl Endpoint {
    pub fn parse(spec: &str) -> Result<Self, EndpointError> {
        Self::parse_why(spec).map_err(|why| EndpointError { spec: spec.to_string(), why })
    }

    fn parse_why(spec: &str) -> Result<Self, Why> {
        let (scheme, rest) = spec.split_once(':').ok_or(Why::NoScheme)?;
        let rest = rest.strip_prefix("//").unwrap_or(rest);
        match scheme {
            "udpin" | "udp" => listen(rest).map(Endpoint::UdpIn),
            "tcpin" => listen(rest).map(Endpoint::TcpIn),
            "udpout" => remote(rest).map(|(host, port)| Endpoint::UdpOut { host, port }),
            "tcpout" | "tcp" => remote(rest).map(|(host, port)| Endpoint::TcpOut { host, port }),
            "serial" => {
                let (path, baud) = rest.rsplit_once(':').ok_or(Why::NoBaud)?;
                let baud: u32 = baud.parse().map_err(|_| Why::BaudNotANumber)?;
                if path.is_empty() {
                    return Err(Why::NoDevice);
                }
                if !BAUD.contains(&baud) {
                    return Err(Why::BaudRange);
                }
                Ok(Endpoint::Serial { path: path.to_string(), baud })
            }
            "udpbcast" => Err(Why::Broadcast),
            _ => Err(Why::UnknownScheme),
        }
    }
}

/// `HOST:PORT` to listen on: an IP literal (or empty for all interfaces, or `localhost`).
fn listen(s: &str) -> Result<SocketAddr, Why> {
    let (host, port) = split_port(s)?;
    let ip: IpAddr = match host {
        "" => IpAddr::from([0, 0, 0, 0]),
        "localhost" => IpAddr::from([127, 0, 0, 1]),
        h => h.trim_matches(['[', ']']).parse().map_err(|_| Why::NotListenAddress(h.to_string()))?,
    };
    Ok(SocketAddr::new(ip, port))
}

/// `HOST:PORT` of the other end: a name or an IP literal.
fn remote(s: &str) -> Result<(String, u16), Why> {
    let (host, port) = split_port(s)?;
    let host = host.trim_matches(['[', ']']);
    let name_ok = !host.is_empty()
        && host.len() <= 253
        && (host.parse::<IpAddr>().is_ok()
            || host
                .split('.')
                .all(|l| !l.is_empty() && l.len() <= 63 && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')));
    if !name_ok {
        return Err(Why::NotHost(host.to_string()));
    }
    Ok((host.to_string(), port))
}

fn split_port(s: &str) -> Result<(&str, u16), Why> {
    let (host, port) = s.rsplit_once(':').ok_or(Why::NoPort)?;
    let port: u16 = port.parse().map_err(|_| Why::BadPort(port.to_string()))?;
    if port == 0 {
        return Err(Why::PortZero);
    }
    Ok((host, port))
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::UdpIn(a) => write!(f, "udpin:{a}"),
            Endpoint::UdpOut { host, port } => write!(f, "udpout:{host}:{port}"),
            Endpoint::TcpOut { host, port } => write!(f, "tcpout:{host}:{port}"),
            Endpoint::TcpIn(a) => write!(f, "tcpin:{a}"),
            Endpoint::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn every_form_and_alias_parses_to_the_same_endpoint() {
        let cases = [
            ("udpin:0.0.0.0:14540", "udpin:0.0.0.0:14540"),
            ("udpin://0.0.0.0:14540", "udpin:0.0.0.0:14540"),
            ("udp://:14540", "udpin:0.0.0.0:14540"),
            ("udp://127.0.0.1:14540", "udpin:127.0.0.1:14540"),
            ("udpout:127.0.0.1:14580", "udpout:127.0.0.1:14580"),
            ("udpout://sitl.local:14580", "udpout:sitl.local:14580"),
            ("tcpout:127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            ("tcp://127.0.0.1:5760", "tcpout:127.0.0.1:5760"),
            ("tcpin:0.0.0.0:5760", "tcpin:0.0.0.0:5760"),
            ("serial:/dev/ttyAMA0:921600", "serial:/dev/ttyAMA0:921600"),
            ("serial:///dev/ttyACM0:921600", "serial:/dev/ttyACM0:921600"),
        ];
        for (spec, canonical) in cases {
            let e = Endpoint::parse(spec).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(e.to_string(), canonical, "{spec}");
            assert_eq!(Endpoint::parse(canonical), Ok(e), "{spec}: the canonical form parses back");
        }
    }

    #[test]
    fn what_no_link_can_open_is_refused_with_the_reason() {
        let cases = [
            ("tcpout:", "HOST:PORT"),
            ("tcpin:", "HOST:PORT"),
            ("udpbcast:0.0.0.0:14550", "not supported"),
            ("udpout:not-an-address", "HOST:PORT"),
            ("udpout:127.0.0.1:99999", "not a port"),
            ("udpin:0.0.0.0:0", "port 0"),
            ("udpin:example.com:14540", "not an IP address"),
            ("udpout:bad host:14540", "not a host name"),
            ("serial:/dev/ttyUSB0", "DEVICE:BAUD"),
            ("serial:/dev/ttyUSB0:fast", "not a number"),
            ("serial::57600", "no serial device"),
            ("serial:/dev/ttyUSB0:0", "300"),
            ("/dev/ttyUSB0", "no scheme"),
            ("http://x:1", "unknown scheme"),
        ];
        for (spec, why) in cases {
            let e = Endpoint::parse(spec).expect_err(spec).to_string();
            assert!(e.contains(why), "{spec}: {e}");
        }
    }

    proptest! {
        /// Whatever the string, the parser answers (no panic), and what it accepts prints to a
        /// canonical form that parses to the same endpoint.
        #[test]
        fn any_string_parses_or_is_refused_and_accepted_ones_round_trip(s in ".{0,40}") {
            if let Ok(e) = Endpoint::parse(&s) {
                prop_assert_eq!(Endpoint::parse(&e.to_string()), Ok(e));
            }
        }
    }
}
