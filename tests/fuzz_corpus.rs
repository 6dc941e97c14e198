//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`) and the crash reproducers
//! (`fuzz/regressions/<target>/`) through the same entry points the `cargo fuzz` targets call
//! (`stencil::fuzzing`), with stable Rust: every input must run without a panic and without a
//! setpoint beyond the limits. A missing or empty corpus fails, so this cannot pass vacuously.

use std::path::{Path, PathBuf};

use stencil::fuzzing;

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut files: Vec<PathBuf> =
        entries.map(|e| e.expect("a directory entry").path()).filter(|p| p.is_file()).collect();
    files.sort();
    files
}

fn replay(target: &str, run: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let corpus = files(&root.join("corpus").join(target));
    assert!(corpus.len() >= 10, "fuzz/corpus/{target} is missing or nearly empty ({} files)", corpus.len());
    let regressions = files(&root.join("regressions").join(target));
    for path in corpus.iter().chain(&regressions) {
        let data = std::fs::read(path).expect("a corpus file");
        // The name in the panic message says which input broke the invariant.
        let outcome = std::panic::catch_unwind(|| run(&data));
        assert!(
            outcome.is_ok(),
            "{} broke the invariant (replay it with `cargo fuzz run {target} {}`)",
            path.display(),
            path.display()
        );
    }
    eprintln!("{target}: {} corpus files and {} regressions replayed", corpus.len(), regressions.len());
}

#[test]
fn the_mesh_corpus_replays() {
    replay("mesh", fuzzing::mesh);
}

#[test]
fn the_autopilot_link_corpus_replays() {
    replay("fcu", fuzzing::fcu);
}

#[test]
fn the_config_corpus_replays() {
    replay("config", fuzzing::config);
}
