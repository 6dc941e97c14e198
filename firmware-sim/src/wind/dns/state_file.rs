//! Saved DNS states: a text header (magic line + one JSON line naming grid, parameters, time and
//! a CRC-32 of the payload) followed by Γ̂ as little-endian f64 pairs. Floats that must survive
//! exactly (parameters, time, cached step) are also stored as bit patterns, so a reloaded state
//! continues bit-identically.

use std::path::Path;

use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::params::{DnsParams, ParamsError};
use super::vorticity::Dns;

const MAGIC: &str = "STENCIL-DNS-STATE";
const VERSION: u32 = 1;

/// A state file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    #[error("reading/writing the state file: {0}")]
    Io(#[from] std::io::Error),
    #[error("not a DNS state file (first line must be `{MAGIC} {VERSION}`)")]
    Magic,
    #[error("state file version {0} is not supported (this build reads {VERSION})")]
    Version(u32),
    #[error("malformed state header: {0}")]
    Header(String),
    #[error("state file parameters are invalid: {0}")]
    Params(#[from] ParamsError),
    #[error("state file was made with {field} = {found}, but this run asks for {expected}")]
    Mismatch { field: &'static str, found: String, expected: String },
    #[error("state payload is {found} bytes, the header implies {expected} (truncated or corrupt)")]
    Length { found: usize, expected: usize },
    #[error("state payload checksum {found:08x} ≠ header {expected:08x} (corrupt file)")]
    Checksum { found: u32, expected: u32 },
}

#[derive(Serialize, Deserialize)]
struct Header {
    n: usize,
    params: DnsParams,
    time: f64,
    steps: u64,
    /// Exact bit patterns: [nu_hypo, nu_hyper, k_inj, f0, cfl, dt_max, time, cached step or NaN].
    bits: Vec<String>,
    payload_bytes: usize,
    crc32: u32,
}

/// Serialises the state of `dns`.
pub fn encode(dns: &Dns) -> Vec<u8> {
    let payload: Vec<u8> =
        dns.omega().iter().flat_map(|c| [c.re.to_le_bytes(), c.im.to_le_bytes()]).flatten().collect();
    let p = dns.params();
    let floats =
        [p.nu_hypo, p.nu_hyper, p.k_inj, p.f0, p.cfl, p.dt_max, dns.time(), dns.cached_step().unwrap_or(f64::NAN)];
    let header = Header {
        n: p.n,
        params: p.clone(),
        time: dns.time(),
        steps: dns.steps(),
        bits: floats.iter().map(|f| format!("{:016x}", f.to_bits())).collect(),
        payload_bytes: payload.len(),
        crc32: crc32fast::hash(&payload),
    };
    let mut out =
        format!("{MAGIC} {VERSION}\n{}\n", serde_json::to_string(&header).expect("header serialises")).into_bytes();
    out.extend_from_slice(&payload);
    out
}

/// Restores a state; with `expect`, every parameter except `seed` and the time-step controls
/// (`cfl`, `dt_max`, which do not change the physics) must match.
pub fn decode(bytes: &[u8], expect: Option<&DnsParams>) -> Result<Dns, StateFileError> {
    let (line1, rest) = split_line(bytes).ok_or(StateFileError::Magic)?;
    let line1 = std::str::from_utf8(line1).map_err(|_| StateFileError::Magic)?;
    let version = line1.strip_prefix(MAGIC).map(str::trim).ok_or(StateFileError::Magic)?;
    let version: u32 = version.parse().map_err(|_| StateFileError::Magic)?;
    if version != VERSION {
        return Err(StateFileError::Version(version));
    }
    let (line2, payload) = split_line(rest).ok_or_else(|| StateFileError::Header("no header line".into()))?;
    let h: Header = serde_json::from_slice(line2).map_err(|e| StateFileError::Header(e.to_string()))?;
    let mut params = h.params;
    if h.bits.len() != 8 {
        return Err(StateFileError::Header(format!("expected 8 bit patterns, found {}", h.bits.len())));
    }
    let mut f = [0.0; 8];
    for (dst, s) in f.iter_mut().zip(&h.bits) {
        let b = u64::from_str_radix(s, 16).map_err(|e| StateFileError::Header(format!("bit pattern {s}: {e}")))?;
        *dst = f64::from_bits(b);
    }
    [params.nu_hypo, params.nu_hyper, params.k_inj, params.f0, params.cfl, params.dt_max] =
        [f[0], f[1], f[2], f[3], f[4], f[5]];
    if params.n != h.n {
        return Err(StateFileError::Header(format!("n = {} but params.n = {}", h.n, params.n)));
    }
    params.validate()?;
    if let Some(e) = expect {
        check_same(&params, e)?;
    }
    let spec_len = (params.n / 2 + 1) * params.n;
    let expected = spec_len * 16;
    if h.payload_bytes != expected || payload.len() != expected {
        return Err(StateFileError::Length { found: payload.len(), expected });
    }
    let crc = crc32fast::hash(payload);
    if crc != h.crc32 {
        return Err(StateFileError::Checksum { found: crc, expected: h.crc32 });
    }
    let omega: Vec<Complex64> = payload
        .chunks_exact(16)
        .map(|c| {
            let re = f64::from_le_bytes(c[..8].try_into().expect("8 bytes"));
            let im = f64::from_le_bytes(c[8..].try_into().expect("8 bytes"));
            Complex64::new(re, im)
        })
        .collect();
    let cached = if f[7].is_nan() { None } else { Some(f[7]) };
    Ok(Dns::from_parts(params, omega, f[6], h.steps, cached)?)
}

fn check_same(found: &DnsParams, want: &DnsParams) -> Result<(), StateFileError> {
    let mism =
        |field: &'static str, a: String, b: String| Err(StateFileError::Mismatch { field, found: a, expected: b });
    if found.n != want.n {
        return mism("n", found.n.to_string(), want.n.to_string());
    }
    for (field, a, b) in [
        ("nu_hypo", found.nu_hypo, want.nu_hypo),
        ("nu_hyper", found.nu_hyper, want.nu_hyper),
        ("k_inj", found.k_inj, want.k_inj),
        ("f0", found.f0, want.f0),
    ] {
        if a.to_bits() != b.to_bits() {
            return mism(field, format!("{a:e}"), format!("{b:e}"));
        }
    }
    if found.shell_width.to_bits() != want.shell_width.to_bits() {
        return mism("shell_width", found.shell_width.to_string(), want.shell_width.to_string());
    }
    if found.forcing != want.forcing {
        return mism("forcing", format!("{:?}", found.forcing), format!("{:?}", want.forcing));
    }
    Ok(())
}

fn split_line(b: &[u8]) -> Option<(&[u8], &[u8])> {
    let i = b.iter().position(|&c| c == b'\n')?;
    Some((&b[..i], &b[i + 1..]))
}

/// Writes `dns` to `path` (via a temporary file renamed into place).
pub fn save(dns: &Dns, path: &Path) -> Result<(), StateFileError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, encode(dns))?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// Reads a state from `path` (see [`decode`]).
pub fn load(path: &Path, expect: Option<&DnsParams>) -> Result<Dns, StateFileError> {
    decode(&std::fs::read(path)?, expect)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> DnsParams {
        DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, ..DnsParams::seed_paper() }
    }

    #[test]
    fn save_reload_continues_bit_identically() {
        let mut a = Dns::new(small()).unwrap();
        for _ in 0..5 {
            a.step_at_most(f64::INFINITY);
        }
        let mut b = decode(&encode(&a), Some(&small())).unwrap();
        assert_eq!(a.time().to_bits(), b.time().to_bits());
        for _ in 0..7 {
            a.step_at_most(f64::INFINITY);
            b.step_at_most(f64::INFINITY);
        }
        a.advance_to(a.time() + 0.123);
        b.advance_to(b.time() + 0.123);
        assert_eq!(a.steps(), b.steps());
        assert_eq!(a.time().to_bits(), b.time().to_bits());
        for (x, y) in a.omega().iter().zip(b.omega()) {
            assert_eq!(x.re.to_bits(), y.re.to_bits());
            assert_eq!(x.im.to_bits(), y.im.to_bits());
        }
    }

    #[test]
    fn rejects_mismatch_and_corruption() {
        let a = Dns::new(small()).unwrap();
        let bytes = encode(&a);
        let other = DnsParams { f0: 0.04, ..small() };
        assert!(matches!(decode(&bytes, Some(&other)), Err(StateFileError::Mismatch { field: "f0", .. })));
        let grid = DnsParams { n: 64, ..small() };
        assert!(matches!(decode(&bytes, Some(&grid)), Err(StateFileError::Mismatch { field: "n", .. })));
        let mut bad = bytes.clone();
        let last = bad.len() - 3;
        bad[last] ^= 0x10;
        assert!(matches!(decode(&bad, None), Err(StateFileError::Checksum { .. })));
        assert!(matches!(decode(&bytes[..bytes.len() - 16], None), Err(StateFileError::Length { .. })));
        assert!(matches!(decode(b"hello\nworld", None), Err(StateFileError::Magic)));
        let v2 = String::from_utf8_lossy(&bytes).replacen("STENCIL-DNS-STATE 1", "STENCIL-DNS-STATE 2", 1);
        assert!(matches!(
            decode(v2.as_bytes(), None),
            Err(StateFileError::Version(2)) | Err(StateFileError::Length { .. })
        ));
    }
}
