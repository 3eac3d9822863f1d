//! `coop spy`: decode and print the live traffic under a key expression, any codec (told by
//! each sample's encoding), with the stations coming and going.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use clap::Args;
use coop::codec::{Codec, Json};
use coop::keys::Topic;
use coop::receive::{Decoded, ReceiveError, decode_sample, decode_signed, parse_key};
use coop::security::{Verifier, check_certificate};
use coop::transport::zenoh::ZenohTransport;
use coop::transport::{Delivery, PresenceEvent, Transport};
use coop::units::Timestamp;
use serde_json::json;
use tokio::sync::mpsc;

use super::CliError;
use super::net::{NetworkArgs, Role, clock_time, runtime, timeout, unix_now};
use super::summary::summary;

#[derive(Debug, Args)]
pub(super) struct SpyArgs {
    /// What to watch (a Zenoh key expression); by default every coop key of --site, or of
    /// every site when --site is not given.
    key_expr: Option<String>,
    /// Print JSON lines (time, key, codec, size, message) instead of text.
    #[arg(long)]
    json: bool,
    /// Stop after this many messages.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this many seconds; with --count, fail if fewer messages came.
    #[arg(long)]
    timeout: Option<f64>,
    #[command(flatten)]
    network: NetworkArgs,
}

/// Samples waiting to be printed, at most.
const QUEUE: usize = 65_536;

/// What the transport's threads hand to the printing task.
enum Seen {
    Sample {
        key: String,
        encoding: String,
        payload: Vec<u8>,
        at: Duration,
    },
    Presence {
        key: String,
        alive: bool,
        at: Duration,
    },
}

pub(super) fn run(args: &SpyArgs) -> Result<(), CliError> {
    let key_expr = match (&args.key_expr, &args.network.site) {
        (Some(expr), _) => expr.clone(),
        (None, Some(site)) => format!("{}/{site}/**", coop::keys::PREFIX),
        (None, None) => format!("{}/**", coop::keys::PREFIX),
    };
    let timeout = timeout(args.timeout)?;
    // With --secure: only what the roster's stations signed is shown; the rest is refused
    // with the reason.
    let security = args.network.security(Role::Listener)?;
    let zenoh_config = args.network.zenoh_config();
    // The spy opens its transport itself, not through a station: it checks its TLS files
    // itself (any certificate of the roster's site).
    if let (Some(security), Some(tls)) = (&security, &zenoh_config.tls) {
        check_certificate(
            tls,
            security.roster.site(),
            None,
            std::time::SystemTime::now(),
        )
        .map_err(|e| CliError::Security(e.to_string()))?;
    }
    let verifier = security.map(|security| {
        let now = Timestamp::from_duration(unix_now());
        Verifier::new(security.roster, security.freshness, now)
    });
    runtime()?.block_on(async {
        let transport = ZenohTransport::open(&zenoh_config).await?;
        // Bounded, so that a flood faster than the terminal costs drops (counted), not memory.
        let (sender, mut seen) = mpsc::channel(QUEUE);
        let dropped = Arc::new(AtomicU64::new(0));
        let samples = sender.clone();
        let overflow = Arc::clone(&dropped);
        let _subscription = transport.subscribe(
            &key_expr,
            Arc::new(move |d: Delivery<'_>| {
                let sample = Seen::Sample {
                    key: d.key.to_owned(),
                    encoding: d.encoding.to_owned(),
                    payload: d.payload.to_vec(),
                    at: d.received_at,
                };
                if let Err(mpsc::error::TrySendError::Full(_)) = samples.try_send(sample) {
                    overflow.fetch_add(1, Ordering::Relaxed);
                }
            }),
        )?;
        let _presence = transport.watch_presence(
            &key_expr,
            Arc::new(move |e: PresenceEvent<'_>| {
                let _ = sender.try_send(Seen::Presence {
                    key: e.key.to_owned(),
                    alive: e.alive,
                    at: unix_now(),
                });
            }),
        )?;
        let mut printer = Printer {
            json: args.json,
            out: std::io::stdout().lock(),
            messages: 0,
            refused: 0,
            verifier,
        };
        let deadline = timeout.map(|t| tokio::time::Instant::now() + t);
        let outcome = loop {
            if args.count.is_some_and(|count| printer.messages >= count) {
                break Ok(());
            }
            let next = async {
                match deadline {
                    Some(deadline) => tokio::time::timeout_at(deadline, seen.recv()).await.ok(),
                    None => Some(seen.recv().await),
                }
            };
            tokio::select! {
                event = next => match event {
                    Some(Some(event)) => printer.print(event)?,
                    Some(None) => break Ok(()),
                    None => break match args.count {
                        Some(count) => Err(CliError::Timeout(format!(
                            "{} of {count} messages in {} s",
                            printer.messages,
                            args.timeout.unwrap_or_default()
                        ))),
                        None => Ok(()),
                    },
                },
                _ = tokio::signal::ctrl_c() => break Ok(()),
            }
        };
        printer.out.flush()?;
        eprintln!(
            "coop spy: {} messages, {} refused, {} dropped (output too slow)",
            printer.messages,
            printer.refused,
            dropped.load(Ordering::Relaxed)
        );
        transport.close().await?;
        outcome
    })
}

struct Printer<W> {
    json: bool,
    out: W,
    messages: u64,
    refused: u64,
    verifier: Option<Verifier>,
}

impl<W: Write> Printer<W> {
    fn print(&mut self, seen: Seen) -> Result<(), CliError> {
        match seen {
            Seen::Sample {
                key,
                encoding,
                payload,
                at,
            } => match self.open(&key, &encoding, &payload, at) {
                Ok(decoded) => {
                    self.messages += 1;
                    self.message(&key, payload.len(), at, &decoded)
                }
                Err(error) => {
                    self.refused += 1;
                    eprintln!("{} {key} refused: {error}", clock_time(at));
                    Ok(())
                }
            },
            Seen::Presence { key, alive, at } => self.presence(&key, alive, at),
        }
    }

    /// The message of a sample: verified first with --secure.
    fn open(
        &mut self,
        key: &str,
        encoding: &str,
        payload: &[u8],
        at: Duration,
    ) -> Result<Decoded, ReceiveError> {
        match &mut self.verifier {
            None => decode_sample(key, encoding, payload),
            Some(verifier) => {
                let now = Timestamp::from_duration(at);
                decode_signed(verifier, now, parse_key(key)?, encoding, payload)
            }
        }
    }

    fn message(
        &mut self,
        key: &str,
        size: usize,
        at: Duration,
        decoded: &Decoded,
    ) -> Result<(), CliError> {
        let message = &decoded.message;
        if self.json {
            let body: serde_json::Value =
                serde_json::from_slice(&Json.encode(message)).map_err(|e| CliError::Input {
                    line: 0,
                    reason: e.to_string(),
                })?;
            let line = json!({
                "time": at.as_secs_f64(),
                "key": key,
                "codec": decoded.codec.name(),
                "size": size,
                "message": body,
            });
            writeln!(self.out, "{line}")?;
        } else {
            writeln!(
                self.out,
                "{} {key} {} station {} {} {size} B {}",
                clock_time(at),
                message.kind().name().to_uppercase(),
                message.station_id(),
                decoded.codec,
                summary(message)
            )?;
        }
        Ok(self.out.flush()?)
    }

    fn presence(&mut self, key: &str, alive: bool, at: Duration) -> Result<(), CliError> {
        let state = if alive { "alive" } else { "gone" };
        let station = match Topic::parse(key) {
            Ok((
                _,
                Topic::Alive {
                    station_type,
                    station,
                },
            )) => Some((station_type, station)),
            _ => None,
        };
        if self.json {
            let mut line = json!({ "time": at.as_secs_f64(), "key": key, "presence": state });
            if let Some((station_type, station)) = station {
                line["station_id"] = json!(station.0);
                line["station_type"] = json!(station_type.to_string());
            }
            writeln!(self.out, "{line}")?;
        } else {
            let who = station
                .map(|(t, s)| format!("{t} station {s}"))
                .unwrap_or_else(|| "token".to_owned());
            writeln!(
                self.out,
                "{} {key} {} {who}",
                clock_time(at),
                state.to_uppercase()
            )?;
        }
        Ok(self.out.flush()?)
    }
}
