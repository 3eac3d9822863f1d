//! Records, for the report's version line, the compiler and the versions of the crates the
//! figures depend on, as Cargo.lock pins them.

use std::process::Command;

fn main() {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(rustc)
        .arg("-V")
        .output()
        .ok()
        .and_then(|out| String::from_utf8(out.stdout).ok())
        .map_or_else(|| "rustc (unknown)".to_owned(), |v| v.trim().to_owned());
    println!("cargo:rustc-env=COOP_BENCH_RUSTC={version}");
    let lock = std::fs::read_to_string("../Cargo.lock").unwrap_or_default();
    for name in ["rasn", "zenoh", "bincode", "serde_json"] {
        let pinned = locked_version(&lock, name).unwrap_or_else(|| "?".to_owned());
        let key = name.to_uppercase();
        println!("cargo:rustc-env=COOP_BENCH_{key}={pinned}");
    }
    println!("cargo:rerun-if-changed=../Cargo.lock");
}

/// The version of package `name` in a Cargo.lock.
fn locked_version(lock: &str, name: &str) -> Option<String> {
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line == format!("name = \"{name}\"") {
            let version = lines.next()?.strip_prefix("version = \"")?;
            return Some(version.trim_end_matches('"').to_owned());
        }
    }
    None
}
