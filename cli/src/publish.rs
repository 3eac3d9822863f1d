//! `coop pub`: publish a message given as JSON on its key, once or at a rate.

use std::io::Read;
use std::time::Duration;

use clap::{Args, ValueEnum};
use coop::Station;
use coop::codec::{Codec, CodecId, Json};
use coop::keys::Topic;
use coop::{Message, MessageKind};

use super::CliError;
use super::net::{NetworkArgs, Role, runtime};

#[derive(Debug, Args)]
pub(super) struct PubArgs {
    /// The message type.
    #[arg(value_enum)]
    kind: KindArg,
    /// The message as JSON (its "type" may be left out), or `-` to read it from stdin.
    #[arg(long)]
    json: String,
    /// The wire codec: uper, bincode, json or cdr.
    #[arg(long, default_value = "uper")]
    codec: CodecId,
    /// How many times to publish it.
    #[arg(long, default_value_t = 1)]
    count: u64,
    /// Publications per second when --count is more than one.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Wait up to this many seconds for a subscriber before the first publication
    /// (peers learn of each other's subscriptions shortly after connecting); 0 to not wait.
    #[arg(long, default_value_t = 2.0)]
    wait: f64,
    #[command(flatten)]
    network: NetworkArgs,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum KindArg {
    Cam,
    Denm,
    Cpm,
    Mcm,
    #[value(name = "ack_mcm", alias = "ack-mcm", alias = "ack")]
    AckMcm,
}

impl From<KindArg> for MessageKind {
    fn from(kind: KindArg) -> Self {
        match kind {
            KindArg::Cam => Self::Cam,
            KindArg::Denm => Self::Denm,
            KindArg::Cpm => Self::Cpm,
            KindArg::Mcm => Self::Mcm,
            KindArg::AckMcm => Self::AckMcm,
        }
    }
}

/// The message of `--json`, of the kind asked for.
fn parse_message(kind: MessageKind, text: &str) -> Result<Message, CliError> {
    let invalid = |reason: String| CliError::Input { line: 1, reason };
    let mut value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| invalid(format!("--json: {e}")))?;
    if let Some(object) = value.as_object_mut() {
        object
            .entry("type")
            .or_insert_with(|| serde_json::Value::from(kind.name()));
    }
    let bytes = serde_json::to_vec(&value).map_err(|e| invalid(e.to_string()))?;
    Json.decode_expecting(&bytes, kind)
        .map_err(|e| invalid(format!("--json: {e}")))
}

pub(super) fn run(args: &PubArgs) -> Result<(), CliError> {
    let text = if args.json == "-" {
        let mut text = String::new();
        std::io::stdin().read_to_string(&mut text)?;
        text
    } else {
        args.json.clone()
    };
    let message = parse_message(args.kind.into(), &text)?;
    super::codec_of(args.codec)?;
    if !(args.rate > 0.0 && args.rate.is_finite()) {
        return Err(CliError::Usage(format!(
            "--rate {}: a positive number",
            args.rate
        )));
    }
    if !(args.wait >= 0.0 && args.wait.is_finite()) {
        return Err(CliError::Usage(format!(
            "--wait {}: seconds, 0 or more",
            args.wait
        )));
    }
    let security = args.network.security(Role::Sender)?;
    runtime()?.block_on(async {
        let station = Station::builder(args.network.site(), message.station_id())
            .station_type(message.station_type())
            .codec(args.codec)
            .security(security)
            .zenoh(args.network.zenoh_config())
            .build()
            .await?;
        let topic = Topic::of(&message);
        let key = topic.key(station.site());
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(args.wait);
        while args.wait > 0.0 && !station.has_subscribers(&topic)? {
            if tokio::time::Instant::now() >= deadline {
                eprintln!(
                    "coop pub: no subscriber on {key} after {} s; publishing anyway",
                    args.wait
                );
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let mut ticks = tokio::time::interval(Duration::from_secs_f64(1.0 / args.rate));
        for _ in 0..args.count {
            ticks.tick().await;
            station.publish(&message)?;
        }
        // Let the last samples leave before the session closes.
        tokio::time::sleep(Duration::from_millis(100)).await;
        eprintln!(
            "coop pub: {} × {} on {key} ({})",
            args.count,
            message.kind(),
            args.codec
        );
        station.close().await?;
        Ok(())
    })
}
