//! `cargo +nightly fuzz run mesh`: see stencil::fuzzing::mesh and docs/security.md, "Fuzzing".
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| stencil::fuzzing::mesh(data));
