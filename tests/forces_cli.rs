//! `stencil forces` and `stencil check` end to end: the real binary, real files.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_stencil"));
    c.env("RUST_BACKTRACE", "0");
    c
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn ring_positions(n: usize, wobble: f64) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let r = 1.0 + wobble * (3.0 * a).sin();
            vec![r * a.cos() + 0.5, r * a.sin() - 0.25]
        })
        .collect()
}

fn run_forces(config: &Path, positions: &Value, extra: &[&str]) -> (bool, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("positions.json");
    std::fs::write(&file, positions.to_string()).unwrap();
    let out =
        bin().arg("forces").arg("--config").arg(config).arg("--positions").arg(&file).args(extra).output().unwrap();
    (out.status.success(), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn forces_prints_every_bot_and_matches_the_library() {
    let cfg = repo("configs/ring32-floppy.toml");
    let pos = ring_positions(32, 0.03);
    let (ok, out, err) = run_forces(&cfg, &serde_json::json!({ "positions": pos }), &[]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let bots = v["bots"].as_array().unwrap();
    assert_eq!(bots.len(), 32);
    assert_eq!(v["model"], "floppy");

    let (_, swarm) = stencil::config::SwarmFile::open(&cfg).unwrap();
    let stencil::config::AnySwarm::D2(s) = swarm else { panic!("2-D") };
    let pts: Vec<_> = pos.iter().map(|p| stencil::formation::Point::<2>::new(p[0], p[1])).collect();
    let mut ev = stencil::formation::Evaluation::default();
    s.evaluate(&pts, &mut ev);
    assert!((v["X"].as_f64().unwrap() - ev.x).abs() <= 1e-12 * ev.x.abs());
    assert!(ev.x > 0.0);
    for (b, f) in bots.iter().zip(&ev.force) {
        let got = b["force"].as_array().unwrap();
        assert!((got[0].as_f64().unwrap() - f[0]).abs() < 1e-9 && (got[1].as_f64().unwrap() - f[1]).abs() < 1e-9);
    }
}

#[test]
fn rigid_without_ghosts_fits_them_so_a_rigidly_moved_ring_feels_nothing() {
    let cfg = repo("configs/ring32-rigid.toml");
    let (ok, out, err) = run_forces(&cfg, &serde_json::json!({ "positions": ring_positions(32, 0.0) }), &[]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(v["X"].as_f64().unwrap() < 1e-20);
    assert_eq!(v["ghosts"].as_array().unwrap().len(), 64);
    // The same positions in Model A through --model, and a deformed ring feels a force.
    let (ok, out, _) =
        run_forces(&cfg, &serde_json::json!({ "positions": ring_positions(32, 0.05) }), &["--model", "rigid"]);
    assert!(ok);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(v["X"].as_f64().unwrap() > 1e-6);
}

#[test]
fn unknown_positions_use_the_reduced_neighbourhood_and_are_reported() {
    let cfg = repo("configs/ring32-floppy.toml");
    let mut pos: Vec<Value> = ring_positions(32, 0.03).into_iter().map(|p| serde_json::json!(p)).collect();
    pos[5] = Value::Null;
    let (ok, out, err) = run_forces(&cfg, &serde_json::json!({ "positions": pos }), &[]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let b5 = &v["bots"][5];
    assert!(b5["force"].is_null() && b5["chi"].is_null());
    assert!(b5["error"].as_str().unwrap().contains("own position is unknown"));
    assert!(v["bots"][4]["force"].is_array(), "a neighbour of the lost bot still gets a force");
}

#[test]
fn bad_input_is_a_clear_error_naming_what_is_wrong() {
    let cfg = repo("configs/ring32-floppy.toml");
    let (ok, _, err) = run_forces(&cfg, &serde_json::json!({ "positions": ring_positions(31, 0.0) }), &[]);
    assert!(!ok && err.contains("expected 32 positions, got 31"), "{err}");
    let mut nan = ring_positions(32, 0.0);
    nan[7][1] = f64::NAN;
    // JSON has no NaN: a client that sends one sends null or a string; a string is rejected.
    let mut v = serde_json::json!({ "positions": nan });
    v["positions"][7][1] = Value::String("NaN".into());
    let (ok, _, err) = run_forces(&cfg, &v, &[]);
    assert!(!ok && err.contains("not a positions file"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 32\nradius = -1.0\n[floppy]\nh_x = -1.0\n[rigid]\nh_x = -1.0\n").unwrap();
    let out = bin().arg("check").arg("--config").arg(&broken).output().unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success() && err.contains("field `pattern`") && err.contains("radius"), "{err}");

    std::fs::write(&broken, "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 32\nradius = 1.0\n[floppy]\nh_x = -1.0\nh_y = 2\n[rigid]\nh_x = -1.0\n").unwrap();
    let out = bin().arg("check").arg("--config").arg(&broken).output().unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success() && err.contains("h_y"), "{err}");
}

#[test]
fn every_shipped_swarm_file_checks() {
    for f in ["configs/ring32-floppy.toml", "configs/ring32-rigid.toml", "configs/cube26-3d.toml"] {
        let out = bin().arg("check").arg("--config").arg(repo(f)).output().unwrap();
        assert!(out.status.success(), "{f}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// Every bad swarm file of issue 11 is refused by `stencil check` with one line naming the
/// field, exit code 2, and no panic or backtrace even with RUST_BACKTRACE=1.
#[test]
fn bad_swarm_files_exit_2_naming_the_field_without_a_backtrace() {
    let base = std::fs::read_to_string(repo("configs/demo-ring16.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str); 10] = [
        ("h_x = -0.5", "h_x = 0.5", "floppy.h_x"),
        ("h_x = -0.5", "h_x = 0.0", "floppy.h_x"),
        ("bots = 16", "bots = 1000000000000", "pattern.bots"),
        ("bots = 16", "bots = 300", "254 vehicles"),
        ("link = \"udpin:127.0.0.1:14540\"", "link = \"tcpout:\"", "fcu.link"),
        ("link = \"udpin:127.0.0.1:14540\"", "link = \"udpout:127.0.0.1:99999\"", "fcu.link"),
        ("link = \"udpin:127.0.0.1:14540\"", "link = \"udpbcast:0.0.0.0:14550\"", "fcu.link"),
        ("max_horizontal_accel = 3.0", "max_horizontal_accel = 1e300", "max_horizontal_accel"),
        ("[limits]", "[limits]\nmin_separation = 5.0", "limits.min_separation"),
        ("[mesh]", "[mesh]\nground_ids = []", "mesh.ground_ids"),
    ];
    for (i, (from, to, field)) in cases.iter().enumerate() {
        assert!(base.contains(from), "configs/demo-ring16.toml has {from:?}");
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, base.replacen(from, to, 1)).unwrap();
        let out = bin().env("RUST_BACKTRACE", "1").arg("check").arg("--config").arg(&path).output().unwrap();
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(field), "{to}: {err}");
        assert!(!err.contains("backtrace") && !err.contains("panicked"), "{to}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{to}: one line: {err}");
    }
}
