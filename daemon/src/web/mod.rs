//! The live view of the frame tree: a page in the browser (`frametree web`, `frametree demo
//! --web`) and a Foxglove WebSocket server (`--foxglove`).
//!
//! The parts: [`poller`] (the one thread holding a daemon client; it reads the daemon as any
//! client does, at most 30 times a second), [`view`] (what is shown, as data), [`server`] (the
//! axum routes: the embedded page and the read-only API with its push stream) and
//! [`foxglove`](mod@foxglove) (`foxglove.FrameTransforms` in the Foxglove WebSocket protocol).
//! They meet in a tokio `watch` channel holding the newest snapshot. [`WebServer`] starts and
//! stops them all. Both servers answer only the web pages [`origin`] allows.

pub mod foxglove;
pub mod origin;
pub mod poller;
pub mod server;
pub mod view;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;

use poller::{Poller, PollerError, Watched};
use view::Snapshot;

/// The page.
pub const INDEX_HTML: &str = include_str!("assets/index.html");
/// The page's script.
pub const APP_JS: &str = include_str!("assets/app.js");
/// The page's style.
pub const STYLE_CSS: &str = include_str!("assets/style.css");

/// The default address of the page.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";
/// The default address of the Foxglove WebSocket server (Foxglove's own default port).
pub const DEFAULT_FOXGLOVE: &str = "127.0.0.1:8766";

/// What to serve, and where.
#[derive(Clone, Debug)]
pub struct WebOptions {
    /// The service root of the daemon to show.
    pub root: String,
    /// The address of the page (port 0: any free port).
    pub listen: SocketAddr,
    /// The address of the Foxglove WebSocket server, if one is wanted.
    pub foxglove: Option<SocketAddr>,
    /// Whether addresses other than loopback may be bound.
    pub allow_remote: bool,
    /// Web origins allowed besides the page's own, localhost and Foxglove's apps
    /// (`--allow-origin`).
    pub allowed_origins: Vec<String>,
    /// How often the daemon is read.
    pub period: Duration,
}

impl WebOptions {
    /// The page on `listen` for the daemon of `root`, no Foxglove server, loopback only, read
    /// 30 times a second.
    pub fn new(root: &str, listen: SocketAddr) -> WebOptions {
        WebOptions {
            root: root.to_owned(),
            listen,
            foxglove: None,
            allow_remote: false,
            allowed_origins: Vec::new(),
            period: Duration::from_secs(1) / server::MAX_RATE_HZ,
        }
    }
}

/// Why the web view could not start.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    /// The address is not loopback and remote access was not allowed.
    #[error(
        "{addr} is not a loopback address: binding it shows the frame tree to the network; pass --allow-remote to do so"
    )]
    NotLoopback {
        /// The address.
        addr: SocketAddr,
    },
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The async runtime could not start.
    #[error("cannot start the async runtime: {0}")]
    Runtime(#[source] std::io::Error),
    /// The polling thread could not start.
    #[error(transparent)]
    Poller(#[from] PollerError),
}

/// The running web view; dropping it stops the servers and the poller.
pub struct WebServer {
    http: SocketAddr,
    foxglove: Option<(foxglove::FoxgloveServer, SocketAddr)>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    poller: Option<Poller>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl WebServer {
    /// Binds the addresses, starts polling the daemon (which need not be up yet) and serving.
    ///
    /// # Errors
    /// [`WebError`]; nothing is left running then.
    pub fn start(options: WebOptions) -> Result<WebServer, WebError> {
        for addr in std::iter::once(options.listen).chain(options.foxglove) {
            if !options.allow_remote && !addr.ip().is_loopback() {
                return Err(WebError::NotLoopback { addr });
            }
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("frametree-web")
            .enable_all()
            .build()
            .map_err(WebError::Runtime)?;
        let bind = |addr: SocketAddr| {
            let listener = runtime
                .block_on(tokio::net::TcpListener::bind(addr))
                .map_err(|source| WebError::Bind { addr, source })?;
            let bound = listener.local_addr().map_err(|source| WebError::Bind { addr, source })?;
            Ok::<_, WebError>((listener, bound))
        };
        let (listener, http) = bind(options.listen)?;
        let origins = origin::Origins::new(http.port(), &options.allowed_origins);

        let mut initial = Snapshot::unavailable(&options.root, "the daemon was not read yet".into());
        initial.polled = false;
        let (tx, rx) = watch::channel(Arc::new(initial));
        let foxglove = match options.foxglove {
            Some(addr) => {
                let (listener, bound) = bind(addr)?;
                let name = format!("frametree {}", options.root);
                let hosts = (!options.allow_remote).then(|| server::loopback_hosts(bound));
                let gate = foxglove::Gate { origins: origins.clone(), hosts };
                let _entered = runtime.enter();
                Some((foxglove::start(listener, &name, rx.clone(), gate), bound))
            }
            None => None,
        };
        let watched = Arc::new(Watched::default());
        let poller = Poller::start(&options.root, options.period, Arc::clone(&watched), tx)?;
        let (shutdown, stopped) = tokio::sync::oneshot::channel::<()>();
        let hosts = (!options.allow_remote).then(|| server::loopback_hosts(http));
        let app = server::router(server::App { snapshots: rx, watched }, hosts, origins);
        runtime.spawn(async move {
            let serve = axum::serve(listener, app).with_graceful_shutdown(async {
                let _ = stopped.await;
            });
            if let Err(e) = serve.await {
                tracing::error!("the web view stopped serving: {e}");
            }
        });
        Ok(WebServer {
            http,
            foxglove,
            shutdown: Some(shutdown),
            poller: Some(poller),
            runtime: Some(runtime),
        })
    }

    /// The address the page is served on.
    pub fn http_addr(&self) -> SocketAddr {
        self.http
    }

    /// The address of the Foxglove WebSocket server, if one runs.
    pub fn foxglove_addr(&self) -> Option<SocketAddr> {
        self.foxglove.as_ref().map(|(_, addr)| *addr)
    }

    /// The page's URL.
    pub fn url(&self) -> String {
        format!("http://{}/", self.http)
    }
}

impl Drop for WebServer {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        drop(self.foxglove.take());
        // The poller owns the snapshots' sender: stopping it ends every page's stream.
        drop(self.poller.take());
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_timeout(Duration::from_secs(1));
        }
    }
}
