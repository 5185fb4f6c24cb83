//! Opening a Rerun stream (`--rerun off|save=|connect|spawn`) and the viewer layout sent with it.

use rerun::RecordingStream;
use std::path::PathBuf;
use std::str::FromStr;

use crate::error::{Error, Result};

/// Where the Rerun stream goes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RerunMode {
    /// No stream; telemetry costs nothing.
    #[default]
    Off,
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Stream to a running viewer (gRPC); `None` is the viewer's standard local address.
    Connect(Option<String>),
    /// Start a local viewer (`rerun` on the PATH) and stream to it.
    Spawn,
}

impl FromStr for RerunMode {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "off" => Ok(RerunMode::Off),
            "spawn" => Ok(RerunMode::Spawn),
            "connect" => Ok(RerunMode::Connect(None)),
            _ => {
                if let Some(path) = s.strip_prefix("save=") {
                    if path.is_empty() {
                        return Err(Error::InvalidConfig(
                            "--rerun save= needs a path, e.g. save=run.rrd".into(),
                        ));
                    }
                    Ok(RerunMode::Save(PathBuf::from(path)))
                } else if let Some(addr) = s.strip_prefix("connect=") {
                    Ok(RerunMode::Connect(Some(addr.to_string())))
                } else {
                    Err(Error::InvalidConfig(format!(
                        "--rerun `{s}`: expected off, save=<path.rrd>, connect, connect=<addr> or spawn"
                    )))
                }
            }
        }
    }
}

/// The viewer's standard local gRPC address.
pub const DEFAULT_VIEWER_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Opens the stream. `Save` checks that the file can be written (an error, before anything
/// runs); an unreachable or missing viewer gives one warning and `None` (the run goes on).
pub fn open(mode: &RerunMode, application: &'static str) -> Result<Option<RecordingStream>> {
    let builder = rerun::RecordingStreamBuilder::new(application);
    match mode {
        RerunMode::Off => Ok(None),
        RerunMode::Save(path) => {
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
            }
            std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
            builder
                .save(path)
                .map(Some)
                .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
        }
        RerunMode::Connect(url) => {
            let url = url
                .clone()
                .unwrap_or_else(|| DEFAULT_VIEWER_URL.to_string());
            if !viewer_listening(&url) {
                eprintln!("warning: no Rerun viewer answers at {url}; going on without telemetry");
                return Ok(None);
            }
            match builder.connect_grpc_opts(url.clone()) {
                Ok(rec) => Ok(Some(rec)),
                Err(e) => {
                    eprintln!(
                        "warning: cannot stream to the Rerun viewer at {url} ({e}); going on without telemetry"
                    );
                    Ok(None)
                }
            }
        }
        RerunMode::Spawn => match builder.spawn() {
            Ok(rec) => Ok(Some(rec)),
            Err(e) => {
                eprintln!(
                    "warning: cannot start a Rerun viewer ({e}); is `rerun` installed (`cargo install rerun-cli` or `pip install rerun-sdk`)? Going on without telemetry"
                );
                Ok(None)
            }
        },
    }
}

/// Whether something accepts TCP connections at the host and port of a `rerun+http://` URL.
fn viewer_listening(url: &str) -> bool {
    let rest = url
        .split("://")
        .nth(1)
        .unwrap_or(url)
        .split('/')
        .next()
        .unwrap_or("");
    use std::net::ToSocketAddrs;
    let Ok(mut addrs) = rest.to_socket_addrs() else {
        return false;
    };
    addrs.any(|a| {
        std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(300)).is_ok()
    })
}

/// An open stream for one run: where it goes and under which entity-path prefix.
#[derive(Clone)]
pub struct TelemetrySink {
    /// The stream.
    pub rec: RecordingStream,
    /// Entity-path prefix (empty, or ending with `/`).
    pub root: String,
}
