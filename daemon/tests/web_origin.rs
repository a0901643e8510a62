//! Which web pages may read the frame tree through `frametree web --foxglove`: a real
//! WebSocket client sends the `Origin` header a browser would. Pages of other sites are refused
//! with 403 before the upgrade (and on the HTTP routes); no Origin (native tools), localhost,
//! Foxglove's web and desktop apps and `--allow-origin` ones are served.

mod common;
mod web_common;

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::time::Duration;

use common::{Daemon, unique_root};
use futures_util::StreamExt;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::{Error, Message};
use web_common::Served;

/// Opens a Foxglove WebSocket to `addr` with `origin`: the server's first text message, or the
/// HTTP status it refused the handshake with.
fn connect(addr: SocketAddr, origin: Option<&str>) -> Result<String, u16> {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    runtime.block_on(async {
        let mut request = format!("ws://{addr}").into_client_request().unwrap();
        request.headers_mut().insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        if let Some(origin) = origin {
            request.headers_mut().insert("origin", origin.parse().unwrap());
        }
        let connected =
            tokio::time::timeout(Duration::from_secs(10), tokio_tungstenite::connect_async(request))
                .await
                .expect("an answer in time");
        let (mut ws, _) = match connected {
            Ok(ok) => ok,
            Err(Error::Http(response)) => return Err(response.status().as_u16()),
            Err(e) => panic!("neither served nor refused: {e}"),
        };
        loop {
            let next =
                tokio::time::timeout(Duration::from_secs(10), ws.next()).await.expect("a message in time");
            if let Message::Text(text) = next.expect("open").expect("a message") {
                return Ok(text.to_string());
            }
        }
    })
}

/// `GET /api/view` with `origin`: the status.
fn http_status(addr: SocketAddr, origin: Option<&str>) -> u16 {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let origin = origin.map(|o| format!("Origin: {o}\r\n")).unwrap_or_default();
    write!(s, "GET /api/view HTTP/1.0\r\nHost: {addr}\r\n{origin}\r\n").unwrap();
    let mut answer = String::new();
    let _ = s.read_to_string(&mut answer);
    answer.split_whitespace().nth(1).and_then(|c| c.parse().ok()).expect("a status line")
}

#[test]
fn only_the_pages_allowed_read_the_tree_and_native_tools_always_do() {
    let daemon = Daemon::start(&unique_root("web-origin"), &[]);
    let served = Served::start(&[
        "web",
        "--service",
        &daemon.root,
        "--listen",
        "127.0.0.1:0",
        "--foxglove",
        "127.0.0.1:0",
        "--allow-origin",
        "https://studio.example.com",
    ]);
    let ws = served.foxglove.expect("a Foxglove address");
    let page = format!("http://127.0.0.1:{}", served.http.port());

    for allowed in [
        None,
        Some(page.as_str()),
        Some("http://localhost:5173"),
        Some("https://app.foxglove.dev"),
        Some("file://"),
        Some("https://studio.example.com"),
    ] {
        let first = connect(ws, allowed).unwrap_or_else(|status| panic!("{allowed:?} refused: {status}"));
        assert!(first.contains("\"serverInfo\""), "{allowed:?}: {first}");
    }
    for refused in ["https://evil.example", "null", "http://localhost.evil.example"] {
        assert_eq!(connect(ws, Some(refused)), Err(403), "{refused}");
        assert_eq!(http_status(served.http, Some(refused)), 403, "{refused} on the page's API");
    }
    assert_eq!(http_status(served.http, None), 200);
    assert_eq!(http_status(served.http, Some(&page)), 200);
}
