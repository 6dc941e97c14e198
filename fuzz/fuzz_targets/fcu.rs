//! `cargo +nightly fuzz run fcu`: see stencil::fuzzing::fcu and docs/security.md, "Fuzzing".
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| stencil::fuzzing::fcu(data));
