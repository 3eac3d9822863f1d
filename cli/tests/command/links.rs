//! The site's link security from the command line: `coop pki init` and `coop pki cert` make
//! a CA and certificates that OpenSSL verifies, `coop pub` and `coop spy` carry signed
//! messages over mutual TLS with them, `coop acl` writes the roster's access control, and
//! a command with a missing or wrong TLS file does not start.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::support::free_port;

const MCM: &str = r#"{"station_id":2,"generation_time":45691,"station_type":"iav","current_position":{"x":4.2,"y":-1.35},"maneuver":{"id_intersection":1,"direction":"straight","entry_arm":2},"request_id":1,"phase":"request","eta":4.5,"task_priority":3,"urgency":0}"#;

fn coop(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coop"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("coop runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn succeeded(output: Output) -> String {
    assert!(output.status.success(), "{}", text(&output.stderr));
    text(&output.stdout)
}

/// Asserts that the command failed with `expected` in its error.
fn failed_with(output: &Output, expected: &str, what: &dyn std::fmt::Debug) {
    let error = text(&output.stderr);
    assert!(!output.status.success(), "{what:?} succeeded");
    assert!(error.contains(expected), "{what:?}: {error}");
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coop-cli-links-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    dir
}

/// Site "plant": a CA, station 2's signing key in a roster, TLS certificates for stations
/// 2 and 5 and router "main"; and a foreign CA of the same site name with a certificate of
/// station 2.
fn site(name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    let run = |args: &[&str]| succeeded(coop(&dir, args));
    run(&[
        "pki",
        "init",
        "--site",
        "plant",
        "--ca-out",
        "ca.crt",
        "--ca-key-out",
        "ca.key",
    ]);
    run(&[
        "pki",
        "issue",
        "--station",
        "2",
        "--roster",
        "roster.json",
        "--site",
        "plant",
        "--key-out",
        "s2.sign.pem",
    ]);
    for (flag, who, file) in [
        ("--station", "2", "s2"),
        ("--station", "5", "s5"),
        ("--router", "main", "router"),
    ] {
        run(&[
            "pki",
            "cert",
            flag,
            who,
            "--ca",
            "ca.crt",
            "--ca-key",
            "ca.key",
            "--cert-out",
            &format!("{file}.crt"),
            "--key-out",
            &format!("{file}.key"),
        ]);
    }
    run(&[
        "pki",
        "init",
        "--site",
        "plant",
        "--ca-out",
        "foreign.crt",
        "--ca-key-out",
        "foreign.key",
    ]);
    run(&[
        "pki",
        "cert",
        "--station",
        "2",
        "--ca",
        "foreign.crt",
        "--ca-key",
        "foreign.key",
        "--cert-out",
        "forged.crt",
        "--key-out",
        "forged.key",
    ]);
    dir
}

fn openssl(dir: &Path, args: &[&str]) -> Output {
    Command::new("openssl")
        .current_dir(dir)
        .args(args)
        .output()
        .expect("openssl runs")
}

#[test]
fn pki_init_and_cert_make_a_ca_and_certificates_that_openssl_verifies() {
    let dir = site("verify");
    let verified = openssl(
        &dir,
        &[
            "verify",
            "-CAfile",
            "ca.crt",
            "s2.crt",
            "s5.crt",
            "router.crt",
        ],
    );
    assert!(verified.status.success(), "{}", text(&verified.stdout));
    assert_eq!(
        text(&verified.stdout),
        "s2.crt: OK\ns5.crt: OK\nrouter.crt: OK\n"
    );
    for (file, name) in [
        ("s2.crt", "station-2.plant"),
        ("router.crt", "router-main.plant"),
        ("ca.crt", "coop site plant CA"),
        ("forged.crt", "station-2.plant"),
    ] {
        let subject = succeeded(openssl(&dir, &["x509", "-noout", "-subject", "-in", file]));
        assert_eq!(subject.trim(), format!("subject=CN = {name}"), "{file}");
    }
    // Same names, another CA: OpenSSL refuses the forged certificate as we do.
    let forged = openssl(&dir, &["verify", "-CAfile", "ca.crt", "forged.crt"]);
    assert!(!forged.status.success(), "{}", text(&forged.stdout));
    // The private keys are their owner's only, and OpenSSL reads them.
    #[cfg(unix)]
    for file in ["ca.key", "s2.key", "router.key"] {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(dir.join(file))
            .expect("key")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "{file}");
        succeeded(openssl(&dir, &["pkey", "-noout", "-in", file]));
    }
    // Refused, and nothing written: an existing output, a certificate that is not a CA,
    // a CA key that is not the CA's.
    let refusals: [(&[&str], &str); 3] = [
        (
            &[
                "--station",
                "7",
                "--ca",
                "ca.crt",
                "--ca-key",
                "ca.key",
                "--cert-out",
                "s2.crt",
                "--key-out",
                "s7.key",
            ],
            "exists",
        ),
        (
            &[
                "--station",
                "7",
                "--ca",
                "s2.crt",
                "--ca-key",
                "s2.key",
                "--cert-out",
                "s7.crt",
                "--key-out",
                "s7.key",
            ],
            "not a CA certificate",
        ),
        (
            &[
                "--station",
                "7",
                "--ca",
                "ca.crt",
                "--ca-key",
                "foreign.key",
                "--cert-out",
                "s7.crt",
                "--key-out",
                "s7.key",
            ],
            "not the key of the CA certificate",
        ),
    ];
    for (args, expected) in refusals {
        let mut all = vec!["pki", "cert"];
        all.extend_from_slice(args);
        failed_with(&coop(&dir, &all), expected, &args);
        assert!(
            !dir.join("s7.crt").exists() && !dir.join("s7.key").exists(),
            "{args:?}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The options of a station of `dir`'s site over mutual TLS with certificate `name`.
fn tls_args(name: &str) -> Vec<String> {
    [
        "--cert",
        &format!("{name}.crt"),
        "--key",
        &format!("{name}.key"),
        "--ca",
        "ca.crt",
    ]
    .map(str::to_owned)
    .to_vec()
}

fn publish_args(endpoint: &str, extra: &[String]) -> Vec<String> {
    let mut args: Vec<String> = [
        "pub",
        "mcm",
        "--json",
        MCM,
        "--site",
        "plant",
        "--count",
        "3",
        "--rate",
        "100",
        "--no-multicast",
        "--connect",
        endpoint,
        "--secure",
        "--signing-key",
        "s2.sign.pem",
        "--roster",
        "roster.json",
    ]
    .map(str::to_owned)
    .to_vec();
    args.extend_from_slice(extra);
    args
}

#[test]
fn pub_and_spy_carry_signed_messages_over_mutual_tls() {
    let dir = site("talk");
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let mut spy_args: Vec<String> = [
        "spy",
        "--site",
        "plant",
        "--no-multicast",
        "--listen",
        &endpoint,
        "--secure",
        "--roster",
        "roster.json",
        "--count",
        "3",
        "--timeout",
        "20",
    ]
    .map(str::to_owned)
    .to_vec();
    spy_args.extend(tls_args("s5"));
    let watching = Command::new(env!("CARGO_BIN_EXE_coop"))
        .current_dir(&dir)
        .args(&spy_args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spy starts");
    let args = publish_args(&endpoint, &tls_args("s2"));
    let sent = coop(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(sent.status.success(), "{}", text(&sent.stderr));
    let seen = watching.wait_with_output().expect("spy ends");
    let (out, err) = (text(&seen.stdout), text(&seen.stderr));
    assert!(seen.status.success(), "{err}");
    assert_eq!(
        out.lines()
            .filter(|l| l.contains(" MCM station 2 uper "))
            .count(),
        3,
        "{out}"
    );
    assert!(err.contains("3 messages, 0 refused"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_command_with_a_missing_or_wrong_tls_file_does_not_start() {
    let dir = site("closed");
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let own = |args: &[&str]| args.iter().map(|a| (*a).to_owned()).collect::<Vec<_>>();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (own(&[]), "--secure needs --cert, --key and --ca"),
        (
            own(&["--cert", "s2.crt", "--key", "s2.key"]),
            "--secure needs --cert, --key and --ca",
        ),
        (
            own(&["--no-tls", "--cert", "s2.crt"]),
            "--no-tls with --cert, --key or --ca",
        ),
        (
            own(&["--cert", "missing.crt", "--key", "s2.key", "--ca", "ca.crt"]),
            "missing.crt",
        ),
        (
            tls_args("s5"),
            "the certificate is \"station-5.plant\", not \"station-2.plant\"",
        ),
        (tls_args("forged"), "not signed by this CA"),
        (
            own(&["--cert", "s2.crt", "--key", "s5.key", "--ca", "ca.crt"]),
            "the private key is not the certificate's key",
        ),
        (
            own(&["--cert", "s2.crt", "--key", "s2.key", "--ca", "s2.crt"]),
            "not a CA certificate",
        ),
        (
            own(&[
                "--cert",
                "s2.crt",
                "--key",
                "s2.key",
                "--ca",
                "ca.crt",
                "--connect",
                "tcp/127.0.0.1:7447",
            ]),
            "every endpoint must be quic/… or tls/…",
        ),
    ];
    for (extra, expected) in cases {
        let args = publish_args(&endpoint, &extra);
        let output = coop(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
        failed_with(&output, expected, &extra);
    }
    // The spy opens its transport itself and checks its files itself.
    let mut spy_args = vec![
        "spy",
        "--no-multicast",
        "--secure",
        "--roster",
        "roster.json",
    ];
    spy_args.extend([
        "--cert",
        "forged.crt",
        "--key",
        "forged.key",
        "--ca",
        "ca.crt",
    ]);
    spy_args.extend(["--timeout", "1"]);
    failed_with(
        &coop(&dir, &spy_args),
        "not signed by this CA",
        &"a spy with a forged certificate",
    );
    // TLS files without --secure are not silently unused.
    let output = coop(
        &dir,
        &[
            "spy",
            "--no-multicast",
            "--cert",
            "s2.crt",
            "--key",
            "s2.key",
            "--ca",
            "ca.crt",
            "--timeout",
            "1",
        ],
    );
    failed_with(&output, "only with --secure", &"TLS files without --secure");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn acl_writes_the_access_control_of_the_roster_and_refuses_a_bad_roster() {
    let dir = site("acl");
    succeeded(coop(
        &dir,
        &[
            "pki",
            "issue",
            "--station",
            "4",
            "--type",
            "beacon",
            "--roster",
            "roster.json",
            "--key-out",
            "s4.sign.pem",
        ],
    ));
    let written = succeeded(coop(&dir, &["acl", "--roster", "roster.json"]));
    let config: serde_json::Value = serde_json::from_str(&written).expect("JSON");
    let roster = coop::security::Roster::from_json(
        &std::fs::read_to_string(dir.join("roster.json")).expect("roster"),
    )
    .expect("a roster");
    assert_eq!(
        config,
        coop::security::acl::zenoh_access_control(&roster).expect("acl")
    );
    let names: Vec<&str> = config["access_control"]["subjects"]
        .as_array()
        .expect("subjects")
        .iter()
        .map(|subject| subject["cert_common_names"][0].as_str().expect("a name"))
        .collect();
    assert_eq!(names, ["station-2.plant", "station-4.plant"]);
    // Zenoh takes it as a configuration file.
    std::fs::write(dir.join("acl.json5"), &written).expect("write");
    coop::ZenohConfig {
        file: Some(dir.join("acl.json5")),
        ..Default::default()
    }
    .to_zenoh()
    .expect("Zenoh reads the access control");
    let refused = coop(&dir, &["acl", "--roster", "ca.crt"]);
    failed_with(
        &refused,
        "--roster ca.crt: roster",
        &"a certificate as the roster",
    );
    std::fs::remove_dir_all(&dir).ok();
}
