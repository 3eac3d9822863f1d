//! The `coop` binary as scripts use it: stdin in, stdout out, a non-zero exit and a message
//! naming the line and the field on bad input.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn coop(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_coop"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("coop runs");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin)
        .expect("write stdin");
    child.wait_with_output().expect("coop ends")
}

const MCM: &str = r#"{"type":"mcm","station_id":2,"generation_time":45691,"station_type":"iav","current_position":{"x":4.2,"y":-1.35},"maneuver":{"id_intersection":1,"direction":"straight","entry_arm":2},"request_id":1,"phase":"request","eta":4.5,"task_priority":3,"urgency":0}"#;

#[test]
fn encode_then_decode_gives_the_messages_back_in_every_codec() {
    for codec in ["uper", "bincode", "json"] {
        let input = format!("{MCM}\n{MCM}\n");
        let encoded = coop(&["encode", "--codec", codec], input.as_bytes());
        assert!(
            encoded.status.success(),
            "{}",
            String::from_utf8_lossy(&encoded.stderr)
        );
        assert_eq!(encoded.stdout.iter().filter(|&&b| b == b'\n').count(), 2);
        let decoded = coop(&["decode", "--codec", codec], &encoded.stdout);
        assert!(
            decoded.status.success(),
            "{}",
            String::from_utf8_lossy(&decoded.stderr)
        );
        assert_eq!(String::from_utf8(decoded.stdout).unwrap(), input, "{codec}");
    }
}

#[test]
fn raw_mode_takes_one_message_of_bytes() {
    let pretty =
        serde_json::to_string_pretty(&serde_json::from_str::<serde_json::Value>(MCM).unwrap())
            .unwrap();
    let encoded = coop(&["encode", "--codec", "uper", "--raw"], pretty.as_bytes());
    assert!(
        encoded.status.success(),
        "{}",
        String::from_utf8_lossy(&encoded.stderr)
    );
    assert_eq!(encoded.stdout.len(), 27);
    assert_eq!(encoded.stdout[..2], [1, 4], "protocol version, MCM");
    let decoded = coop(&["decode", "--codec", "uper", "--raw"], &encoded.stdout);
    assert_eq!(
        String::from_utf8(decoded.stdout).unwrap(),
        format!("{MCM}\n")
    );
}

#[test]
fn bad_input_exits_non_zero_naming_line_and_field_after_the_good_lines() {
    let bad = MCM.replace("\"eta\":4.5", "\"eta\":70");
    let output = coop(&["encode"], format!("{MCM}\n{bad}\n{MCM}\n").as_bytes());
    assert_eq!(output.status.code(), Some(1));
    assert_eq!(String::from_utf8(output.stdout).unwrap().lines().count(), 1);
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("line 2: json: mcm.eta: Eta 70 s is outside 0..=65.535 s"),
        "{stderr}"
    );

    let output = coop(&["decode", "--codec", "bincode"], b"0104\n");
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("line 1: bincode: input ends inside mcm"),
        "{stderr}"
    );

    let output = coop(&["decode", "--codec", "per"], b"");
    assert_eq!(output.status.code(), Some(2), "a bad flag is a usage error");
}
