//! coop's logs on stderr, through `tracing`, filtered by `RUST_LOG` (`warn` when it is unset
//! or unreadable): what the `coop` command installs, for an application to install the same.
//!
//! A process on Zenoh should install a `tracing` subscriber, this one or its own, before
//! it opens a station, even one that logs nothing. Zenoh's links depend on `quinn`, which
//! turns on `tracing`'s `log` feature; in a process where no subscriber was ever set, each
//! span on Zenoh's path of a sample then goes through `log`'s fallback where it would be
//! skipped, and every sample runs markedly more instructions (callgrind on coop-bench's
//! `cam_path` example); `coop-bench pubsub` prints the throughput of raw Zenoh and of coop
//! without a subscriber and with this one (BENCHMARKS.md, "Without a tracing
//! subscriber").

use std::ffi::OsStr;
use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

/// What is logged when `RUST_LOG` says nothing (or nothing readable).
pub const DEFAULT_FILTER: &str = "warn";

/// Why [`try_init`] installed nothing.
#[derive(Debug, thiserror::Error)]
#[error("a tracing subscriber was already installed in this process; it stays")]
pub struct AlreadyInstalled;

/// Installs coop's subscriber as the process's global one: `RUST_LOG`'s filter (or
/// [`DEFAULT_FILTER`]), formatted lines on stderr, coloured only where stderr is a terminal
/// and `NO_COLOR` is unset or empty (<https://no-color.org>): a log file or a pipe gets
/// plain text, which `grep` and log collectors read.
///
/// # Errors
/// [`AlreadyInstalled`] where the process has a global subscriber already (a second
/// call, or the application's own): that one keeps logging.
pub fn try_init() -> Result<(), AlreadyInstalled> {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(colours(
            std::io::stderr().is_terminal(),
            std::env::var_os("NO_COLOR").as_deref(),
        ))
        .try_init()
        .map_err(|_| AlreadyInstalled)
}

/// Whether log lines get ANSI colours: on a terminal, unless `NO_COLOR` holds some text.
fn colours(stderr_is_terminal: bool, no_color: Option<&OsStr>) -> bool {
    stderr_is_terminal && no_color.is_none_or(OsStr::is_empty)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_only_on_a_terminal_and_not_when_no_color_says_so() {
        assert!(colours(true, None));
        assert!(
            colours(true, Some(OsStr::new(""))),
            "an empty NO_COLOR is unset"
        );
        assert!(!colours(true, Some(OsStr::new("1"))));
        assert!(!colours(false, None), "a file or a pipe");
        assert!(!colours(false, Some(OsStr::new("1"))));
    }
}
