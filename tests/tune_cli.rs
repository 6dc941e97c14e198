//! `stencil tune` and `stencil check --autopilot` end to end: the real binary, real files.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_stencil"));
    c.env("RUST_BACKTRACE", "0");
    c
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn tune_prints_a_snippet_that_is_a_valid_swarm_file_section() {
    let out = bin()
        .args(["tune", "--config"])
        .arg(repo("configs/demo-ring16.toml"))
        .args(["--wind-rms", "1", "--l-over-r", "5"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("effort goal") && text.contains("floppy:") && text.contains("rigid:"), "{text}");
    let snippet = &text[text.find("[floppy]").expect("snippet")..];
    let v: toml::Value = toml::from_str(snippet).unwrap();
    for model in ["floppy", "rigid"] {
        let h = v[model]["h_x"].as_float().unwrap();
        assert!(h < 0.0 && h > -100.0, "{model}: {h}");
    }
    // The snippet replaces the example's gains: the result is still a valid swarm file.
    let base = std::fs::read_to_string(repo("configs/demo-ring16.toml")).unwrap();
    let mut file: toml::Table = toml::from_str(&base).unwrap();
    for model in ["floppy", "rigid"] {
        file[model]["h_x"] = v[model]["h_x"].clone();
    }
    let control = file["control"].as_table_mut().unwrap();
    control.insert("damping".into(), v["control"]["damping"].clone());
    control.insert("affine_hold".into(), v["control"]["affine_hold"].clone());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tuned.toml");
    std::fs::write(&path, toml::to_string(&file).unwrap()).unwrap();
    let check = bin().args(["check", "--autopilot", "px4", "--config"]).arg(&path).output().unwrap();
    let stdout = String::from_utf8(check.stdout).unwrap();
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
    assert!(stdout.matches("of its stability limit").count() == 2, "{stdout}");
}

#[test]
fn check_warns_about_gains_outside_the_stable_region() {
    let base = std::fs::read_to_string(repo("configs/demo-ring16.toml")).unwrap();
    let stiff = base.replacen("h_x = -0.3", "h_x = -30.0", 1);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stiff.toml");
    std::fs::write(&path, stiff).unwrap();
    let out = bin().args(["check", "--autopilot", "px4", "--config"]).arg(&path).output().unwrap();
    assert!(out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("rigid h_X = -30,") && err.contains("outside the stable region"), "{err}");
}

#[test]
fn tune_rejects_a_bad_log_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("id.csv");
    std::fs::write(&log, "t,ax_cmd,ay_cmd,x,y,vx,vy\n0,0,0,0,0,0,0\n0.02,0,0,oops,0,0,0\n").unwrap();
    let out =
        bin().args(["tune", "--config"]).arg(repo("configs/demo-ring16.toml")).arg("--log").arg(&log).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("id.csv") && err.contains("log line 3"), "{err}");
}
