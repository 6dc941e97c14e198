//! `cargo +nightly fuzz run config`: see stencil::fuzzing::config and docs/security.md, "Fuzzing".
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| stencil::fuzzing::config(data));
