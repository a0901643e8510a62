//! `frametree web`: the live view of a daemon's frame tree in the browser (and, with
//! `--foxglove`, in Foxglove), until SIGINT or SIGTERM. The flags of where to serve are shared
//! with `frametree demo --web`.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;

use super::Service;
use crate::web::{DEFAULT_FOXGLOVE, DEFAULT_LISTEN, WebOptions, WebServer};

/// Where the web view is served.
#[derive(Debug, Clone, Args)]
pub struct WebFlags {
    /// The address of the page (port 0: any free port).
    #[arg(long, default_value = DEFAULT_LISTEN, value_name = "ADDR")]
    pub listen: SocketAddr,
    /// Also serve the frames to Foxglove (WebSocket protocol, `foxglove.FrameTransforms` on
    /// /tf), on ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_FOXGLOVE)]
    pub foxglove: Option<SocketAddr>,
    /// Allow addresses other than loopback: anyone who can reach them sees the frame tree.
    #[arg(long)]
    pub allow_remote: bool,
    /// Also let web pages of ORIGIN (e.g. `https://studio.example.com`) read the tree, besides
    /// the view's own page, localhost and Foxglove's apps (repeatable). Clients that send no
    /// Origin (native tools) are always answered.
    #[arg(long, value_name = "ORIGIN")]
    pub allow_origin: Vec<String>,
}

impl WebFlags {
    /// Starts the web view of the daemon of `root` and prints where it is.
    ///
    /// # Errors
    /// [`crate::web::WebError`].
    pub fn start(&self, root: &str) -> anyhow::Result<WebServer> {
        let mut options = WebOptions::new(root, self.listen);
        options.foxglove = self.foxglove;
        options.allow_remote = self.allow_remote;
        options.allowed_origins.clone_from(&self.allow_origin);
        let server = WebServer::start(options)?;
        println!("web view of {root:?}: {}", server.url());
        if let Some(addr) = server.foxglove_addr() {
            println!("foxglove: ws://{addr} (Open connection > Foxglove WebSocket)");
        }
        Ok(server)
    }
}

/// Arguments of `frametree web`.
#[derive(Debug, Args)]
pub struct WebArgs {
    #[command(flatten)]
    service: Service,
    #[command(flatten)]
    flags: WebFlags,
}

/// Serves the view until SIGINT or SIGTERM.
///
/// # Errors
/// When an address cannot be bound or is not loopback without `--allow-remote`.
pub fn run(args: WebArgs) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let server = args.flags.start(&args.service.root)?;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(server);
    Ok(())
}
