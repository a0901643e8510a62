//! The HTTP side (axum): the page and its script, embedded in the binary, and the read-only
//! API it reads. Only `GET` routes exist, so nothing a browser sends can change the tree.
//!
//! - `GET /`, `/app.js`, `/style.css`: the page.
//! - `GET /api/events?fixed=F&target=T&source=S`: the push stream (server-sent events), one
//!   JSON [`View`](super::view::View) per message, at most [`MAX_RATE_HZ`] a second and only when
//!   something changed; all three parameters are optional.
//! - `GET /api/view?...`: the same JSON once (it waits up to a second for the asked pair to be
//!   looked up).
//! - `GET /tree.svg`: the tree picture.
//!
//! Served on loopback, it answers only requests whose `Host` is that loopback address (or
//! `localhost`): a web page elsewhere that rebinds its own name to 127.0.0.1 (DNS rebinding)
//! cannot read the tree through the visitor's browser. A request whose `Origin` names a page
//! [`Origins`] does not allow is refused too, and no route sends CORS headers.

use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::{Query, Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use frametree::Stamp;
use serde::Deserialize;
use tokio::sync::watch;
use tokio::time::Instant;

use super::origin::Origins;
use super::poller::{MAX_WATCHED, Watch, Watched};
use super::view::{self, Interest, Snapshot};

/// The most messages a second one page receives.
pub const MAX_RATE_HZ: u32 = 30;

/// The longest frame name a request may name (the wire's own bound is shorter).
const MAX_NAME: usize = 256;

/// What the routes share.
#[derive(Clone)]
pub struct App {
    /// The newest snapshot.
    pub snapshots: watch::Receiver<Arc<Snapshot>>,
    /// What the pages watch.
    pub watched: Arc<Watched>,
}

/// The query of `/api/events` and `/api/view`.
#[derive(Debug, Default, Deserialize)]
struct Params {
    fixed: Option<String>,
    target: Option<String>,
    source: Option<String>,
}

impl Params {
    /// The page's interest, or why the request is refused.
    fn interest(self) -> Result<Interest, Response> {
        let non_empty = |s: Option<String>| s.filter(|s| !s.is_empty());
        let (fixed, target, source) = (non_empty(self.fixed), non_empty(self.target), non_empty(self.source));
        if [&fixed, &target, &source].iter().any(|s| s.as_ref().is_some_and(|s| s.len() > MAX_NAME)) {
            return Err((StatusCode::BAD_REQUEST, format!("frame names are at most {MAX_NAME} bytes"))
                .into_response());
        }
        let pair = match (target, source) {
            (Some(t), Some(s)) => Some((t, s)),
            (None, None) => None,
            _ => {
                return Err(
                    (StatusCode::BAD_REQUEST, "give both target and source, or neither").into_response()
                );
            }
        };
        Ok(Interest { fixed, pair })
    }
}

/// The `Host` values a loopback server answers: its address and `localhost`, with its port.
pub fn loopback_hosts(addr: std::net::SocketAddr) -> Vec<String> {
    let port = addr.port();
    vec![addr.to_string(), format!("localhost:{port}"), format!("127.0.0.1:{port}"), format!("[::1]:{port}")]
}

async fn only_hosts(State(hosts): State<Arc<Vec<String>>>, request: Request, next: Next) -> Response {
    let host = request.headers().get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    if hosts.iter().any(|h| h.eq_ignore_ascii_case(host)) {
        next.run(request).await
    } else {
        let why =
            format!("this view answers only to Host {} (pass --allow-remote to serve others)", hosts[0]);
        (StatusCode::FORBIDDEN, why).into_response()
    }
}

async fn only_origins(State(origins): State<Arc<Origins>>, request: Request, next: Next) -> Response {
    let headers = request.headers();
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    let refusal = match headers.get(header::ORIGIN).map(|o| o.to_str()) {
        None => None,
        Some(Ok(origin)) if origins.allows(Some(origin), host) => None,
        Some(origin) => Some(Origins::refusal(origin.unwrap_or("(not text)"))),
    };
    match refusal {
        Some(why) => (StatusCode::FORBIDDEN, why).into_response(),
        None => next.run(request).await,
    }
}

/// The router of every route; with `hosts`, only requests with one of those `Host` values
/// are answered; only requests from pages `origins` allows (or from no page) are.
pub fn router(app: App, hosts: Option<Vec<String>>, origins: Origins) -> Router {
    let router = Router::new()
        .route("/", get(|| async { asset("text/html; charset=utf-8", super::INDEX_HTML) }))
        .route("/app.js", get(|| async { asset("text/javascript; charset=utf-8", super::APP_JS) }))
        .route("/style.css", get(|| async { asset("text/css; charset=utf-8", super::STYLE_CSS) }))
        .route("/tree.svg", get(tree))
        .route("/api/view", get(once))
        .route("/api/events", get(events))
        .with_state(app)
        .layer(axum::middleware::from_fn_with_state(Arc::new(origins), only_origins));
    match hosts {
        Some(hosts) => router.layer(axum::middleware::from_fn_with_state(Arc::new(hosts), only_hosts)),
        None => router,
    }
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, content_type), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

async fn tree(State(app): State<App>) -> Response {
    let svg = Arc::clone(&app.snapshots.borrow().tree_svg);
    ([(header::CONTENT_TYPE, "image/svg+xml")], svg.to_string()).into_response()
}

/// The JSON of a view; its lookup says so when the pair could not be watched.
fn view_json(snapshot: &Snapshot, interest: &Interest, watch: &Watch, seq: u64, with_tree: bool) -> String {
    let unwatched = interest.pair.as_ref().filter(|_| watch.pair().is_none()).map(|(target, source)| {
        let why = format!("more than {MAX_WATCHED} pairs are watched by the open pages; close some");
        view::Lookup::new(target, source, Err(why))
    });
    let mut v = view::view(snapshot, interest, seq, with_tree, Stamp::now());
    if unwatched.is_some() {
        v.lookup = unwatched.as_ref();
    }
    serde_json::to_string(&v).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
}

/// A page's interest, watched while the returned [`Watch`] lives; or the refusal.
fn open(app: &App, params: Params) -> Result<(Interest, Watch), Response> {
    let interest = params.interest()?;
    let watch = app.watched.watch(interest.pair.clone());
    Ok((interest, watch))
}

async fn once(State(app): State<App>, Query(params): Query<Params>) -> Response {
    let (interest, watch) = match open(&app, params) {
        Ok(opened) => opened,
        Err(response) => return response,
    };
    let mut rx = app.snapshots.clone();
    let answered = |s: &Arc<Snapshot>| s.answers(watch.pair());
    let _ = tokio::time::timeout(Duration::from_secs(1), rx.wait_for(answered)).await;
    let snapshot = Arc::clone(&rx.borrow());
    ([(header::CONTENT_TYPE, "application/json")], view_json(&snapshot, &interest, &watch, 0, true))
        .into_response()
}

/// One page's stream: its watch lives as long as the stream, so the poller stops looking up
/// what no page shows any more.
struct Stream {
    snapshots: watch::Receiver<Arc<Snapshot>>,
    interest: Interest,
    watch: Watch,
    seq: u64,
    last_tree: Option<Arc<str>>,
    not_before: Instant,
}

async fn events(State(app): State<App>, Query(params): Query<Params>) -> Response {
    let (interest, watch) = match open(&app, params) {
        Ok(opened) => opened,
        Err(response) => return response,
    };
    let mut snapshots = app.snapshots.clone();
    snapshots.mark_changed();
    let stream = Stream { snapshots, interest, watch, seq: 0, last_tree: None, not_before: Instant::now() };
    let period = Duration::from_secs(1) / MAX_RATE_HZ;
    let events = futures_util::stream::unfold(stream, move |mut s| async move {
        // Coalescing: wait out the period since the last message, then take the newest snapshot
        // (the watch channel holds only that one), whatever came in between.
        tokio::time::sleep_until(s.not_before).await;
        s.snapshots.changed().await.ok()?;
        let snapshot = Arc::clone(&s.snapshots.borrow_and_update());
        s.not_before = Instant::now() + period;
        // Compared by content: the poller may draw the same picture again after a different
        // one this stream skipped (A, B, A), and the page already shows A.
        let with_tree = !s
            .last_tree
            .as_ref()
            .is_some_and(|t| Arc::ptr_eq(t, &snapshot.tree_svg) || **t == *snapshot.tree_svg);
        s.last_tree = Some(Arc::clone(&snapshot.tree_svg));
        let mut event = Event::default().data(view_json(&snapshot, &s.interest, &s.watch, s.seq, with_tree));
        if s.seq == 0 {
            // Where the page's EventSource reconnects to when this server goes away.
            event = event.retry(Duration::from_secs(1));
        }
        s.seq += 1;
        Some((Ok::<Event, Infallible>(event), s))
    });
    Sse::new(events).keep_alive(KeepAlive::new().interval(Duration::from_secs(10))).into_response()
}
