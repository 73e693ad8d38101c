//! The C board library (`boards/c`): its unit tests against the Rust
//! encoders' golden packets, then the same and the decoder fuzz harness
//! under AddressSanitizer + UBSan, built with the system's `cc` by its
//! Makefile (into target/, not the source tree).

use std::process::Command;

fn make(target: &str) -> std::process::Output {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out = std::path::Path::new(root).join("target/boards-c");
    Command::new("make")
        .args(["-C", "boards/c", target, &format!("OUT={}", out.display())])
        .current_dir(root)
        .output()
        .expect("make runs (build-essential: scripts/test installs it)")
}

#[test]
fn the_c_library_agrees_with_the_rust_encoders() {
    let o = make("test");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("14 packet types agree"), "{text}");
}

#[test]
fn the_c_tests_and_the_decoder_fuzz_pass_under_sanitizers() {
    let o = make("sanitize");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("fuzz_decoders: 200000 iterations"), "{text}");
}
