//! `coop pub` and `coop spy` as processes, peers on loopback with multicast off; with
//! `--secure`, signed messages pass, unsigned ones are refused with the reason, and a
//! command missing a security file does not start; `coop pki issue` makes the keys and
//! the roster.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::support::free_port;

const MCM: &str = r#"{"station_id":2,"generation_time":45691,"station_type":"iav","current_position":{"x":4.2,"y":-1.35},"maneuver":{"id_intersection":1,"direction":"straight","entry_arm":2},"request_id":1,"phase":"request","eta":4.5,"task_priority":3,"urgency":0}"#;

/// An Ed25519 key written by OpenSSL, and its public key (security/tests/keys).
const KEY: &str = include_str!("../../../security/tests/keys/station-7.pem");
const PUBLIC_HEX: &str = include_str!("../../../security/tests/keys/station-7.pub.hex");

fn coop() -> Command {
    Command::new(env!("CARGO_BIN_EXE_coop"))
}

fn spawn_spy(port: u16, extra: &[&str]) -> Child {
    coop()
        .args([
            "spy",
            "--no-multicast",
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("coop spy starts")
}

fn publish(port: u16, args: &[&str]) -> Output {
    coop()
        .arg("pub")
        .args(args)
        .args([
            "--no-multicast",
            "--connect",
            &format!("tcp/127.0.0.1:{port}"),
        ])
        .output()
        .expect("coop pub runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn spy_prints_what_pub_publishes_in_every_codec() {
    for codec in ["uper", "bincode", "json"] {
        let port = free_port();
        let spy = spawn_spy(
            port,
            &[
                "--json",
                "--count",
                "3",
                "--timeout",
                "20",
                "--site",
                "plant",
            ],
        );
        let published = publish(
            port,
            &[
                "mcm", "--json", MCM, "--codec", codec, "--count", "3", "--rate", "100", "--site",
                "plant",
            ],
        );
        assert!(published.status.success(), "{}", text(&published.stderr));
        let spied = spy.wait_with_output().expect("spy ends");
        assert!(spied.status.success(), "{codec}: {}", text(&spied.stderr));
        let lines: Vec<serde_json::Value> = text(&spied.stdout)
            .lines()
            .map(|line| serde_json::from_str(line).expect("a JSON line"))
            .collect();
        let messages: Vec<&serde_json::Value> = lines
            .iter()
            .filter(|l| l.get("message").is_some())
            .collect();
        assert_eq!(messages.len(), 3, "{codec}: {lines:?}");
        for line in &messages {
            assert_eq!(line["key"], "coop/v1/plant/intersection/1/mcm/2");
            assert_eq!(line["codec"], codec);
            assert_eq!(line["message"]["type"], "mcm");
            assert_eq!(line["message"]["request_id"], 1);
            assert_eq!(line["message"]["eta"], 4.5);
        }
        // The publisher's presence token is seen too.
        assert!(
            lines
                .iter()
                .any(|l| l["presence"] == "alive" && l["station_id"] == 2),
            "{lines:?}"
        );
        assert!(text(&spied.stderr).contains("3 messages, 0 refused"));
    }
}

#[test]
fn logs_to_a_pipe_are_plain_text() {
    // Zenoh logs the session's id at info level; stderr is a pipe here, as a log file is.
    let logged = coop()
        .args(["pub", "mcm", "--json", MCM, "--wait", "0", "--no-multicast"])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .env("RUST_LOG", "info")
        .env_remove("NO_COLOR")
        .output()
        .expect("coop pub runs");
    assert!(logged.status.success(), "{}", text(&logged.stderr));
    let stderr = text(&logged.stderr);
    assert!(
        stderr.contains("INFO") && stderr.contains("Using ZID"),
        "{stderr}"
    );
    assert!(
        !stderr.contains('\x1b'),
        "ANSI escapes in a pipe: {stderr:?}"
    );
}

#[test]
fn spy_prints_one_line_per_message_with_a_summary() {
    let port = free_port();
    let spy = spawn_spy(port, &["--count", "1", "--timeout", "20"]);
    let published = publish(port, &["mcm", "--json", MCM]);
    assert!(published.status.success(), "{}", text(&published.stderr));
    let spied = spy.wait_with_output().expect("spy ends");
    assert!(spied.status.success(), "{}", text(&spied.stderr));
    let out = text(&spied.stdout);
    let line = out
        .lines()
        .find(|l| l.contains(" MCM "))
        .expect("an MCM line");
    assert!(
        line.contains("coop/v1/default/intersection/1/mcm/2 MCM station 2 uper"),
        "{line}"
    );
    assert!(
        line.contains("request request 1 at intersection 1 from arm 2 going straight"),
        "{line}"
    );
}

#[test]
fn spy_fails_when_fewer_messages_than_count_come_in_time() {
    let started = Instant::now();
    let spied = spawn_spy(free_port(), &["--count", "1", "--timeout", "1"])
        .wait_with_output()
        .expect("spy ends");
    assert!(!spied.status.success());
    assert!(
        text(&spied.stderr).contains("timed out: 0 of 1 messages"),
        "{}",
        text(&spied.stderr)
    );
    assert!(started.elapsed() < Duration::from_secs(15));
    // Without --count a timeout is the normal end.
    let spied = spawn_spy(free_port(), &["--timeout", "0.5"])
        .wait_with_output()
        .expect("spy ends");
    assert!(spied.status.success(), "{}", text(&spied.stderr));
}

#[test]
fn pub_refuses_bad_messages_and_options_before_joining() {
    let port = free_port();
    let cases: [(&[&str], &str); 5] = [
        (&["mcm", "--json", "{not json"], "--json"),
        (&["cam", "--json", MCM], "--json"),
        (&["mcm", "--json", &MCM.replace("4.5", "4000")], "eta"),
        (&["mcm", "--json", MCM, "--rate", "0"], "--rate 0"),
        (&["mcm", "--json", MCM, "--site", "a/b"], "site"),
    ];
    for (args, expected) in cases {
        let output = publish(port, args);
        assert!(!output.status.success(), "{args:?}");
        let error = text(&output.stderr);
        assert!(error.contains(expected), "{args:?}: {error}");
    }
}

/// A Zenoh configuration file (JSON5) for a peer that listens on loopback only and finds
/// others by multicast scouting on the loopback interface: the LAN default, kept on lo.
fn multicast_on_loopback_config(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("zenoh-multicast-lo.json5");
    std::fs::write(
        &path,
        r#"{
  // peers discover each other by multicast, as on a LAN, but only on lo
  mode: "peer",
  listen: { endpoints: ["tcp/127.0.0.1:0"] },
  scouting: { multicast: { enabled: true, interface: "lo" } },
}"#,
    )
    .expect("write the config");
    path
}

#[test]
fn peers_configured_by_a_json5_file_find_each_other_by_multicast_scouting() {
    let dir = std::env::temp_dir().join(format!("coop-mc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = multicast_on_loopback_config(&dir);
    let config = config.to_str().expect("a UTF-8 path");
    // A site of its own, so that no other peer found by scouting can interfere.
    let site = format!("mc-{}", std::process::id());
    let spy = coop()
        .args([
            "spy",
            "--site",
            &site,
            "--count",
            "1",
            "--timeout",
            "20",
            "--zenoh-config",
            config,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spy starts");
    let published = coop()
        .args([
            "pub",
            "mcm",
            "--json",
            MCM,
            "--site",
            &site,
            "--wait",
            "10",
            "--zenoh-config",
            config,
        ])
        .output()
        .expect("pub runs");
    assert!(published.status.success(), "{}", text(&published.stderr));
    assert!(
        !text(&published.stderr).contains("no subscriber"),
        "{}",
        text(&published.stderr)
    );
    let spied = spy.wait_with_output().expect("spy ends");
    assert!(spied.status.success(), "{}", text(&spied.stderr));
    assert!(text(&spied.stdout).contains(&format!("coop/v1/{site}/intersection/1/mcm/2 MCM")));
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn a_missing_or_broken_zenoh_config_file_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("coop-badcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let broken = dir.join("broken.json5");
    std::fs::write(&broken, "{ mode: ").expect("write");
    for file in [dir.join("missing.json5"), broken] {
        let output = coop()
            .args([
                "spy",
                "--timeout",
                "1",
                "--zenoh-config",
                file.to_str().expect("path"),
            ])
            .output()
            .expect("spy runs");
        assert!(!output.status.success());
        let error = text(&output.stderr);
        assert!(
            error.contains("configuration") && error.contains(file.to_str().expect("path")),
            "{error}"
        );
    }
    std::fs::remove_dir_all(&dir).expect("clean up");
}

/// A fresh directory with station 2's key, a roster of site "plant" holding it, and a
/// roster where another station holds it.
fn files(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coop-secure-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp dir");
    std::fs::write(dir.join("key.pem"), KEY).expect("key");
    let roster = |id: u32| {
        format!(
            r#"{{"site": "plant", "stations": [{{"id": {id}, "type": "iav", "public_key": "{}"}}]}}"#,
            PUBLIC_HEX.trim()
        )
    };
    std::fs::write(dir.join("roster.json"), roster(2)).expect("roster");
    std::fs::write(dir.join("roster-of-3.json"), roster(3)).expect("roster");
    std::fs::write(dir.join("broken.json"), "{ \"site\": ").expect("file");
    dir
}

fn arg(dir: &Path, file: &str) -> String {
    dir.join(file).display().to_string()
}

/// `coop spy` on site "plant".
fn spy(port: u16, extra: &[&str]) -> Child {
    let mut args = vec!["--site", "plant"];
    args.extend_from_slice(extra);
    spawn_spy(port, &args)
}

/// `coop pub` of the MCM three times on site "plant".
fn publish_mcm(port: u16, extra: &[&str]) -> Output {
    let mut args = vec![
        "mcm", "--json", MCM, "--site", "plant", "--count", "3", "--rate", "100",
    ];
    args.extend_from_slice(extra);
    publish(port, &args)
}

/// `coop pub --secure` of three MCMs to `coop spy --secure` waiting for them; the spy's
/// stdout and stderr, once both succeeded.
fn signed_mcms_to_a_secure_spy(key: &str, roster: &str) -> (String, String) {
    let port = free_port();
    let spy_args = [
        "--secure",
        "--no-tls",
        "--roster",
        roster,
        "--count",
        "3",
        "--timeout",
        "20",
    ];
    let watching = spy(port, &spy_args);
    let sent = publish_mcm(
        port,
        &[
            "--secure",
            "--no-tls",
            "--signing-key",
            key,
            "--roster",
            roster,
        ],
    );
    assert!(sent.status.success(), "{}", text(&sent.stderr));
    let seen = watching.wait_with_output().expect("spy ends");
    let (out, err) = (text(&seen.stdout), text(&seen.stderr));
    assert!(seen.status.success(), "{err}");
    (out, err)
}

#[test]
fn a_secure_spy_shows_signed_messages_and_refuses_unsigned_ones_with_the_reason() {
    let dir = files("pass");
    let roster = arg(&dir, "roster.json");
    let key = arg(&dir, "key.pem");
    // Signed: all three shown.
    let (out, err) = signed_mcms_to_a_secure_spy(&key, &roster);
    assert_eq!(
        out.lines()
            .filter(|l| l.contains(" MCM station 2 uper "))
            .count(),
        3,
        "{out}"
    );
    assert!(err.contains("3 messages, 0 refused"), "{err}");
    // Unsigned: refused, each with the reason, and nothing shown.
    let port = free_port();
    let watching = spy(
        port,
        &[
            "--secure",
            "--no-tls",
            "--roster",
            &roster,
            "--timeout",
            "4",
        ],
    );
    let sent = publish_mcm(port, &[]);
    assert!(sent.status.success(), "{}", text(&sent.stderr));
    let seen = watching.wait_with_output().expect("spy ends");
    let (out, err) = (text(&seen.stdout), text(&seen.stderr));
    assert!(!out.contains(" MCM "), "{out}");
    assert!(err.contains("refused: unsigned"), "{err}");
    assert!(err.contains("0 messages, 3 refused"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_command_without_its_security_files_does_not_start() {
    let dir = files("closed");
    let (key, roster) = (arg(&dir, "key.pem"), arg(&dir, "roster.json"));
    let (missing, broken) = (arg(&dir, "missing.json"), arg(&dir, "broken.json"));
    let roster_of_3 = arg(&dir, "roster-of-3.json");
    let port = free_port();
    let cases: [(&[&str], &str); 7] = [
        (
            &["--secure", "--no-tls", "--signing-key", &key],
            "--secure needs --roster FILE",
        ),
        (
            &["--secure", "--no-tls", "--roster", &roster],
            "--secure needs --signing-key FILE",
        ),
        (
            &["--signing-key", &key, "--roster", &roster],
            "only with --secure",
        ),
        (
            &[
                "--secure",
                "--no-tls",
                "--signing-key",
                &key,
                "--roster",
                &missing,
            ],
            "missing.json",
        ),
        (
            &[
                "--secure",
                "--no-tls",
                "--signing-key",
                &key,
                "--roster",
                &broken,
            ],
            "broken.json: roster",
        ),
        (
            &[
                "--secure",
                "--no-tls",
                "--signing-key",
                &roster,
                "--roster",
                &roster,
            ],
            "--signing-key",
        ),
        (
            &[
                "--secure",
                "--no-tls",
                "--signing-key",
                &key,
                "--roster",
                &roster_of_3,
            ],
            "station 2 is not on the roster",
        ),
    ];
    for (args, expected) in cases {
        let output = publish_mcm(port, args);
        assert!(!output.status.success(), "{args:?}");
        let error = text(&output.stderr);
        assert!(error.contains(expected), "{args:?}: {error}");
    }
    // A spy needs the roster too.
    let watching = spy(port, &["--secure", "--no-tls", "--timeout", "1"])
        .wait_with_output()
        .expect("ends");
    assert!(!watching.status.success());
    assert!(text(&watching.stderr).contains("--secure needs --roster FILE"));
    std::fs::remove_dir_all(&dir).ok();
}

fn pki_issue(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coop"))
        .current_dir(dir)
        .args(["pki", "issue"])
        .args(args)
        .output()
        .expect("coop pki runs")
}

/// The public key of a PEM key file, in hex, as OpenSSL reads it.
fn openssl_public_hex(path: &Path) -> String {
    let der = Command::new("openssl")
        .args(["pkey", "-pubout", "-outform", "DER", "-in"])
        .arg(path)
        .output()
        .expect("openssl runs");
    assert!(der.status.success(), "{}", text(&der.stderr));
    coop::security::hex(&der.stdout[der.stdout.len() - 32..])
}

fn roster_keys(dir: &Path) -> Vec<(u64, String)> {
    let roster: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("roster.json")).expect("roster"))
            .expect("JSON");
    roster["stations"]
        .as_array()
        .expect("stations")
        .iter()
        .map(|s| {
            (
                s["id"].as_u64().unwrap_or(0),
                s["public_key"].as_str().unwrap_or("").to_owned(),
            )
        })
        .collect()
}

#[test]
fn pki_issue_makes_keys_openssl_reads_and_a_roster_that_lets_them_talk() {
    let dir = std::env::temp_dir().join(format!("coop-pki-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temp dir");
    let base = ["--roster", "roster.json"];
    let issue = |extra: &[&str]| pki_issue(&dir, &[&base[..], extra].concat());
    // A first station starts the roster; a second joins it.
    let made = issue(&["--station", "2", "--site", "plant", "--key-out", "s2.pem"]);
    assert!(made.status.success(), "{}", text(&made.stderr));
    assert!(
        text(&made.stdout).contains("station 2 (iav)"),
        "{}",
        text(&made.stdout)
    );
    let made = issue(&["--station", "3", "--type", "beacon", "--key-out", "s3.pem"]);
    assert!(made.status.success(), "{}", text(&made.stderr));
    let expected = vec![
        (2, openssl_public_hex(&dir.join("s2.pem"))),
        (3, openssl_public_hex(&dir.join("s3.pem"))),
    ];
    assert_eq!(roster_keys(&dir), expected);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(dir.join("s2.pem"))
            .expect("key")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "only its owner reads a key");
    }
    // Refused, and nothing changed: a station twice, a key file over another, another site.
    let cases: [(&[&str], &str); 4] = [
        (
            &["--station", "3", "--key-out", "again.pem"],
            "station 3 is listed twice",
        ),
        (&["--station", "4", "--key-out", "s3.pem"], "s3.pem"),
        (
            &["--station", "4", "--site", "other", "--key-out", "s4.pem"],
            "the roster is of site plant",
        ),
        (
            &["--station", "4", "--type", "tram", "--key-out", "s4.pem"],
            "--type tram",
        ),
    ];
    for (args, message) in cases {
        let refused = issue(args);
        assert!(!refused.status.success(), "{args:?}");
        assert!(
            text(&refused.stderr).contains(message),
            "{args:?}: {}",
            text(&refused.stderr)
        );
    }
    assert_eq!(roster_keys(&dir), expected);
    assert!(!dir.join("again.pem").exists() && !dir.join("s4.pem").exists());
    // A rotation: station 3 gets a new key.
    let rotated = issue(&["--station", "3", "--replace", "--key-out", "s3-new.pem"]);
    assert!(rotated.status.success(), "{}", text(&rotated.stderr));
    let keys = roster_keys(&dir);
    assert_eq!(keys[1], (3, openssl_public_hex(&dir.join("s3-new.pem"))));
    assert_ne!(keys[1], expected[1]);
    // The issued key and roster carry signed MCMs from pub to spy.
    let (key, roster) = (arg(&dir, "s2.pem"), arg(&dir, "roster.json"));
    let (_, err) = signed_mcms_to_a_secure_spy(&key, &roster);
    assert!(err.contains("3 messages, 0 refused"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_key_rotated_with_a_next_key_passes_old_and_new_until_promoted() {
    let dir = std::env::temp_dir().join(format!("coop-rotate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let pki = |args: &[&str]| {
        let output = Command::new(env!("CARGO_BIN_EXE_coop"))
            .current_dir(&dir)
            .arg("pki")
            .args(args)
            .output()
            .expect("coop pki runs");
        assert!(
            output.status.success(),
            "{args:?}: {}",
            text(&output.stderr)
        );
    };
    pki(&[
        "issue",
        "--station",
        "2",
        "--site",
        "plant",
        "--roster",
        "roster.json",
        "--key-out",
        "old.pem",
    ]);
    pki(&[
        "issue",
        "--station",
        "2",
        "--next",
        "--roster",
        "roster.json",
        "--key-out",
        "new.pem",
    ]);
    let roster = arg(&dir, "roster.json");
    // During the rotation: the station before its restart (old key) and after (new key).
    for key in ["old.pem", "new.pem"] {
        let (_, err) = signed_mcms_to_a_secure_spy(&arg(&dir, key), &roster);
        assert!(err.contains("3 messages, 0 refused"), "{key}: {err}");
    }
    pki(&["promote", "--station", "2", "--roster", "roster.json"]);
    let (_, err) = signed_mcms_to_a_secure_spy(&arg(&dir, "new.pem"), &roster);
    assert!(err.contains("3 messages, 0 refused"), "{err}");
    // The old key is out: a station holding it does not start.
    let old = publish_mcm(
        free_port(),
        &[
            "--secure",
            "--no-tls",
            "--signing-key",
            &arg(&dir, "old.pem"),
            "--roster",
            &roster,
        ],
    );
    assert!(!old.status.success());
    assert!(
        text(&old.stderr).contains("neither its key on the roster nor its next key"),
        "{}",
        text(&old.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}
