//! `coop ros2 bridge`: a site's messages on ROS 2 topics, the way rmw_zenoh lays them out, so
//! that `ros2 topic echo` shows them (docs/ros2.md); with `--from-ros`, what ROS 2 nodes
//! publish there forwarded to the site.

use std::io::Write;

use clap::{Args, Subcommand};
use coop::MessageKind;
use coop::codec::CodecId;
use coop::keys::{Site, Tiling};
use coop::ros2::layout::RMW_ZENOH_VERSIONS;
use coop::ros2::{Bridge, BridgeConfig, RosTopics};
use coop::transport::zenoh::ZenohTransport;

use super::CliError;
use super::net::{NetworkArgs, runtime, timeout};

#[derive(Debug, Args)]
pub(super) struct Ros2Args {
    #[command(subcommand)]
    command: Ros2Command,
}

#[derive(Debug, Subcommand)]
enum Ros2Command {
    /// Mirror the site's messages to ROS 2 topics as rmw_zenoh lays them out (and back, with
    /// --from-ros).
    Bridge(BridgeArgs),
}

#[derive(Debug, Args)]
struct BridgeArgs {
    /// The ROS 2 domain (ROS_DOMAIN_ID).
    #[arg(long, default_value_t = 0)]
    domain: u32,
    /// The topics' namespace [default: /coop/{site}]: topics {namespace}/cam, /denm, /cpm,
    /// /mcm and /ack_mcm.
    #[arg(long)]
    namespace: Option<String>,
    /// Also forward what ROS 2 nodes publish on those topics to the site (not what coop
    /// bridges publish there). Two bridges with --from-ros in one domain would each forward
    /// every ROS 2 message: run one.
    #[arg(long)]
    from_ros: bool,
    /// The codec of what --from-ros forwards: uper, bincode, json or cdr.
    #[arg(long, default_value = "uper")]
    codec: CodecId,
    /// The site's tile size in metres, when its stations publish CAMs and CPMs by tile.
    #[arg(long, value_name = "M")]
    tile_size: Option<u32>,
    /// Stop after this many seconds (by default, at Ctrl-C).
    #[arg(long)]
    timeout: Option<f64>,
    #[command(flatten)]
    network: NetworkArgs,
}

pub(super) fn run(args: &Ros2Args) -> Result<(), CliError> {
    match &args.command {
        Ros2Command::Bridge(bridge) => run_bridge(bridge),
    }
}

fn run_bridge(args: &BridgeArgs) -> Result<(), CliError> {
    let site = Site::new(args.network.site()).map_err(|e| CliError::Usage(e.to_string()))?;
    let namespace = args
        .namespace
        .clone()
        .unwrap_or_else(|| format!("/coop/{}", site.as_str()));
    let topics = RosTopics::new(args.domain, &namespace)
        .map_err(|e| CliError::Usage(format!("{e}; choose one with --namespace")))?;
    let tiling = args
        .tile_size
        .map(Tiling::new)
        .transpose()
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let timeout = timeout(args.timeout)?;
    // Forwarding unsigned copies would defeat a site's signatures, and the bridge cannot
    // verify them for ROS 2 either: it does not take the security options yet.
    if args.network.security(super::net::Role::Listener)?.is_some() {
        return Err(CliError::Usage(
            "coop ros2 bridge does not sign or verify: run it without --secure".to_owned(),
        ));
    }
    if args.codec.codec().is_none() {
        return Err(CliError::NoCodec(args.codec));
    }
    let config = BridgeConfig {
        site: site.clone(),
        topics: topics.clone(),
        from_ros: args.from_ros,
        codec: args.codec,
        tiling,
    };
    runtime()?.block_on(async {
        let transport = ZenohTransport::open(&args.network.zenoh_config()).await?;
        let bridge = Bridge::start(transport.session(), config)?;
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "coop ros2 bridge: site {} to ROS 2 domain {}{}, as {RMW_ZENOH_VERSIONS} lays it out",
            site.as_str(),
            topics.domain(),
            if args.from_ros { " and back" } else { "" },
        )?;
        for kind in MessageKind::ALL {
            writeln!(
                out,
                "  {:<24} {}",
                topics.topic(kind),
                topics.data_key(kind)
            )?;
        }
        out.flush()?;
        drop(out);
        match timeout {
            Some(timeout) => {
                tokio::select! {
                    () = tokio::time::sleep(timeout) => {}
                    _ = tokio::signal::ctrl_c() => {}
                }
            }
            None => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
        let counts = bridge.counts();
        eprintln!(
            "coop ros2 bridge: {} to ROS 2, {} from ROS 2; refused {} from the site, {} from ROS 2; \
             {} from other coop bridges not forwarded",
            counts.to_ros,
            counts.from_ros,
            counts.refused_from_site,
            counts.refused_from_ros,
            counts.from_bridges
        );
        drop(bridge);
        transport.close().await?;
        Ok(())
    })
}
