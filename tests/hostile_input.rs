//! Issue 28, item 4, end to end with the real binary: a weak signing key is refused by
//! `stencil check` and by the daemon (which never starts), and `stencil forces` refuses
//! absurd coordinates with an error naming the point instead of printing null χ and X; and
//! (item 6) `stencil check` warns when the mesh exceeds `mesh.link_kbps`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_stencil"));
    c.env("RUST_BACKTRACE", "1");
    c
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// configs/demo-ring16.toml with `line` added to its [mesh] section.
fn swarm_with(dir: &Path, name: &str, line: &str) -> PathBuf {
    let base = std::fs::read_to_string(repo("configs/demo-ring16.toml")).unwrap();
    assert!(base.contains("[mesh]\n"));
    let path = dir.join(name);
    std::fs::write(&path, base.replacen("[mesh]\n", &format!("[mesh]\n{line}\n"), 1)).unwrap();
    path
}

const WEAK: [(&str, &str); 4] = [
    ("all zeros", "0000000000000000000000000000000000000000000000000000000000000000"),
    ("repeated bytes", "abababababababababababababababababababababababababababababababab"),
    ("a repeated block", "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef"),
    ("16 bytes", "00112233445566778899aabbccddeeff"),
];

#[test]
fn stencil_check_refuses_a_weak_key_in_key_hex_and_in_key_file() {
    let dir = tempfile::tempdir().unwrap();
    for (what, hex) in WEAK {
        std::fs::write(dir.path().join("weak.key"), format!("{hex}\n")).unwrap();
        for (field, line) in
            [("mesh.key_hex", format!("key_hex = \"{hex}\"")), ("mesh.key_file", "key_file = \"weak.key\"".into())]
        {
            let path = swarm_with(dir.path(), "weak.toml", &line);
            let out = bin().arg("check").arg("--config").arg(&path).output().unwrap();
            let err = String::from_utf8(out.stderr).unwrap();
            assert_eq!(out.status.code(), Some(2), "{what} in {field}: {err}");
            assert!(err.contains(field), "{what}: names {field}: {err}");
            let reason = if hex.len() == 64 { "weak key" } else { "64 hexadecimal digits" };
            assert!(err.contains(reason), "{what}: {err}");
            assert!(!err.contains("panicked") && !err.contains(hex), "{what}: no panic, the key not echoed: {err}");
        }
    }
    // A key from `stencil keygen` checks.
    let key = dir.path().join("good.key");
    assert!(bin().arg("keygen").arg("--out").arg(&key).output().unwrap().status.success());
    let path = swarm_with(dir.path(), "good.toml", "key_file = \"good.key\"");
    let out = bin().arg("check").arg("--config").arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_daemon_refuses_to_start_with_a_weak_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = swarm_with(dir.path(), "weak.toml", &format!("key_hex = \"{}\"", WEAK[0].1));
    let t0 = Instant::now();
    let out = bin()
        .args(["daemon", "--slot", "0", "--duration", "5"])
        .args(["--fcu-link", &format!("udpin:127.0.0.1:{}", free_udp_port())])
        .args(["--mesh-bind", &format!("127.0.0.1:{}", free_udp_port())])
        .arg("--state-dir")
        .arg(dir.path())
        .arg("--config")
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success(), "the daemon ran with an all-zero key: {err}");
    assert!(err.contains("mesh.key_hex") && err.contains("weak key"), "{err}");
    assert!(!err.contains("signed=true"), "it started its mesh: {err}");
    assert!(t0.elapsed() < Duration::from_secs(4), "refused at once, not after its --duration");
}

fn ring(n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            vec![a.cos(), a.sin()]
        })
        .collect()
}

fn forces(cfg: &str, input: &serde_json::Value) -> (Option<i32>, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("positions.json");
    std::fs::write(&file, input.to_string()).unwrap();
    let out = bin().arg("forces").arg("--config").arg(repo(cfg)).arg("--positions").arg(&file).output().unwrap();
    (out.status.code(), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn stencil_forces_refuses_absurd_coordinates_naming_the_point() {
    for cfg in ["configs/ring32-floppy.toml", "configs/ring32-rigid.toml"] {
        for bad in [1e154, -1e154, 1e30, 3.4e38, 1.7e308, 2e9] {
            let mut pos = ring(32);
            pos[7][1] = bad;
            let (code, out, err) = forces(cfg, &serde_json::json!({ "positions": pos }));
            assert_eq!(code, Some(1), "{cfg} {bad:e}: refused, got {out}");
            assert!(out.is_empty(), "{cfg} {bad:e}: nothing printed: {out}");
            assert!(err.contains("point 7") && err.contains("within ±1e9"), "{cfg} {bad:e}: {err}");
            assert!(!err.contains("panicked"), "{err}");
        }
        // Every reply that is printed is finite: the largest coordinate taken still gives numbers.
        let mut pos = ring(32);
        pos[7][1] = 1e9;
        let (code, out, err) = forces(cfg, &serde_json::json!({ "positions": pos }));
        assert_eq!(code, Some(0), "{cfg}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert!(v["X"].as_f64().is_some_and(f64::is_finite), "{cfg}: X = {}", v["X"]);
    }
    let mut ghosts = vec![vec![0.0, 0.0]; 64];
    ghosts[3][0] = -1e200;
    let (code, _, err) =
        forces("configs/ring32-rigid.toml", &serde_json::json!({ "positions": ring(32), "ghosts": ghosts }));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("ghosts") && err.contains("point 3"), "{err}");
}

/// Issue 28, item 6: `stencil check` warns when the mesh's computed load exceeds the declared
/// radio (configs/demo-ring16.toml: 16 drones on a unicast fan-out at 20 Hz ≈ 3.3 Mbit/s).
#[test]
fn stencil_check_warns_when_the_mesh_exceeds_the_declared_link() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("k.key");
    assert!(bin().arg("keygen").arg("--out").arg(&key).output().unwrap().status.success());
    for (kbps, warns) in [(250.0, true), (3000.0, true), (3400.0, false), (54_000.0, false)] {
        let path = swarm_with(dir.path(), "link.toml", &format!("key_file = \"k.key\"\nlink_kbps = {kbps:?}"));
        let out = bin().arg("check").arg("--config").arg(&path).output().unwrap();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(out.status.success(), "{kbps}: a warning, not an error: {err}");
        assert_eq!(err.contains("more than mesh.link_kbps"), warns, "{kbps}: {err}");
        if warns {
            assert!(err.contains("≈ 3348 kbit/s"), "{err}");
        }
    }
    let path = swarm_with(dir.path(), "bad.toml", "link_kbps = -1.0");
    let out = bin().arg("check").arg("--config").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("mesh.link_kbps"));
}
