//! Helpers of the web view's tests: a `frametree web` (or `demo --web`) child process and the
//! addresses it prints, a small HTTP/1.0 client (requests and a server-sent-events reader), and
//! a headless Chromium driven over the DevTools protocol.

#![allow(dead_code)] // each test file uses its own part

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::Message;

/// A child process printing where it serves (`frametree web`, `frametree demo --web`).
pub struct Served {
    child: Child,
    /// The page's address.
    pub http: SocketAddr,
    /// The Foxglove server's address, when asked for.
    pub foxglove: Option<SocketAddr>,
}

impl Served {
    /// Runs `frametree ARGS...` and waits (up to 20 s) for the addresses it prints.
    pub fn start(args: &[&str]) -> Served {
        let mut child = Command::new(env!("CARGO_BIN_EXE_frametree"))
            .args(args)
            .env_remove("FRAMETREE_SERVICE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn frametree");
        let wants_foxglove = args.contains(&"--foxglove");
        let (tx, rx) = mpsc::channel();
        let stdout = child.stdout.take().expect("stdout");
        // Reads every line, so a chatty child (the demo) never blocks on a full pipe.
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let addr = |line: &str, prefix: &str| -> Option<SocketAddr> {
            let rest = &line[line.find(prefix)? + prefix.len()..];
            rest.split(['/', ' ']).next()?.parse().ok()
        };
        let (mut http, mut foxglove) = (None, None);
        let deadline = Instant::now() + Duration::from_secs(20);
        while http.is_none() || (wants_foxglove && foxglove.is_none()) {
            let left = deadline.saturating_duration_since(Instant::now());
            let line =
                rx.recv_timeout(left).unwrap_or_else(|_| panic!("{args:?} did not print its addresses"));
            http = http.or_else(|| addr(&line, "http://"));
            foxglove = foxglove.or_else(|| addr(&line, "ws://"));
        }
        Served { child, http: http.unwrap(), foxglove }
    }

    /// The page's URL.
    pub fn url(&self) -> String {
        format!("http://{}/", self.http)
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An HTTP answer.
pub struct Answer {
    /// The status code.
    pub status: u16,
    /// The header lines, lower-cased names.
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: String,
}

impl Answer {
    /// A header's value.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

fn request(addr: SocketAddr, method: &str, path: &str, host: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "{method} {path} HTTP/1.0\r\nHost: {host}\r\n\r\n").unwrap();
    s
}

fn head(reader: &mut impl BufRead) -> (u16, Vec<(String, String)>) {
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    let status = line.split_whitespace().nth(1).and_then(|s| s.parse().ok()).expect("a status line");
    let mut headers = Vec::new();
    loop {
        line.clear();
        reader.read_line(&mut line).unwrap();
        let l = line.trim_end();
        if l.is_empty() {
            return (status, headers);
        }
        if let Some((n, v)) = l.split_once(':') {
            headers.push((n.trim().to_ascii_lowercase(), v.trim().to_owned()));
        }
    }
}

/// `METHOD path` over HTTP/1.0 (the body ends where the connection does).
pub fn http(addr: SocketAddr, method: &str, path: &str) -> Answer {
    http_as(addr, method, path, &addr.to_string())
}

/// `METHOD path` over HTTP/1.0 with the `Host` header `host`.
pub fn http_as(addr: SocketAddr, method: &str, path: &str, host: &str) -> Answer {
    let mut reader = BufReader::new(request(addr, method, path, host));
    let (status, headers) = head(&mut reader);
    let mut body = String::new();
    reader.read_to_string(&mut body).unwrap();
    Answer { status, headers, body }
}

/// `GET path`, its body parsed as JSON (status 200 expected).
pub fn get_json(addr: SocketAddr, path: &str) -> serde_json::Value {
    let a = http(addr, "GET", path);
    assert_eq!(a.status, 200, "GET {path}: {}", a.body);
    serde_json::from_str(&a.body).unwrap_or_else(|e| panic!("GET {path}: {e}: {}", a.body))
}

/// A server-sent-events stream.
pub struct Events {
    reader: BufReader<TcpStream>,
    /// The response's status and headers.
    pub status: u16,
    pub headers: Vec<(String, String)>,
}

impl Events {
    /// Opens `GET path` as an event stream.
    pub fn open(addr: SocketAddr, path: &str) -> Events {
        let mut reader = BufReader::new(request(addr, "GET", path, &addr.to_string()));
        let (status, headers) = head(&mut reader);
        Events { reader, status, headers }
    }

    /// The next event's data, parsed as JSON (`None`: the stream ended).
    pub fn next(&mut self) -> Option<serde_json::Value> {
        let mut data = String::new();
        let mut line = String::new();
        loop {
            line.clear();
            if self.reader.read_line(&mut line).ok()? == 0 {
                return None;
            }
            let l = line.trim_end_matches(['\r', '\n']);
            if let Some(d) = l.strip_prefix("data:") {
                data.push_str(d.trim_start());
            } else if l.is_empty() && !data.is_empty() {
                return Some(serde_json::from_str(&data).expect("an event's data is JSON"));
            }
        }
    }
}

/// The headless Chromium to test with: `FRAMETREE_CHROMIUM`, or the first of Debian's names on
/// the PATH. Panics with what to do when there is none: the browser test never passes silently.
pub fn chromium() -> PathBuf {
    if let Some(path) = std::env::var_os("FRAMETREE_CHROMIUM") {
        return PathBuf::from(path);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-headless-shell", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&path) {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return candidate;
            }
        }
    }
    panic!(
        "no headless Chromium found (looked for chromium, chromium-headless-shell, chromium-browser, \
         google-chrome on the PATH): install Debian's `chromium` (`apt-get install -y chromium`, as \
         .ci/run does) or set FRAMETREE_CHROMIUM to a Chromium binary"
    );
}

/// A headless Chromium with one page, driven over the DevTools protocol.
pub struct Browser {
    child: Child,
    profile: PathBuf,
    runtime: tokio::runtime::Runtime,
    page: tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>,
    next_id: u64,
}

impl Browser {
    /// Starts Chromium (a fresh profile in `profile`) and opens `url` in a 1400×1100 window.
    pub fn open(url: &str, profile: &Path) -> Browser {
        let binary = chromium();
        let mut child = Command::new(&binary)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-dev-shm-usage",
                "--hide-scrollbars",
                "--window-size=1400,1100",
                "--remote-debugging-port=0",
                "--remote-debugging-address=127.0.0.1",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", binary.display()));
        let stderr = child.stderr.take().expect("stderr");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(at) = line.find("ws://") {
                    let _ = tx.send(line[at..].trim().to_owned());
                }
            }
        });
        let browser_ws = rx
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("{} printed no DevTools address", binary.display()));
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let page = runtime.block_on(async {
            let (mut browser, _) = tokio_tungstenite::connect_async(&browser_ws).await.expect("DevTools");
            let target =
                call(&mut browser, 1, "Target.createTarget", serde_json::json!({ "url": url })).await;
            let id = target["targetId"].as_str().expect("a target id").to_owned();
            let host = browser_ws.trim_start_matches("ws://").split('/').next().unwrap().to_owned();
            let (page, _) = tokio_tungstenite::connect_async(format!("ws://{host}/devtools/page/{id}"))
                .await
                .expect("the page's DevTools");
            page
        });
        Browser { child, profile: profile.to_owned(), runtime, page, next_id: 1 }
    }

    /// Evaluates `expression` in the page: its value (JSON-serialisable), or the exception.
    pub fn try_eval(&mut self, expression: &str) -> Result<serde_json::Value, serde_json::Value> {
        self.next_id += 1;
        let params = serde_json::json!({ "expression": expression, "returnByValue": true });
        let answer = self.runtime.block_on(call(&mut self.page, self.next_id, "Runtime.evaluate", params));
        match answer.get("exceptionDetails") {
            Some(e) => Err(e.clone()),
            None => Ok(answer["result"]["value"].clone()),
        }
    }

    /// Evaluates `expression` in the page; its value (JSON-serialisable) is returned.
    pub fn eval(&mut self, expression: &str) -> serde_json::Value {
        self.try_eval(expression).unwrap_or_else(|e| panic!("{expression}: {e}"))
    }

    /// Polls `expression` until `done` accepts its value, for at most `within`.
    pub fn eval_until(
        &mut self,
        expression: &str,
        within: Duration,
        done: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let deadline = Instant::now() + within;
        loop {
            // Until the page has loaded, its elements may not exist yet.
            let v = self.try_eval(expression).unwrap_or_else(|e| e);
            if done(&v) {
                return v;
            }
            assert!(Instant::now() < deadline, "{expression} never became what was expected; last: {v}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A PNG screenshot of the page.
    pub fn screenshot(&mut self) -> Vec<u8> {
        self.next_id += 1;
        let params = serde_json::json!({ "format": "png" });
        let answer =
            self.runtime.block_on(call(&mut self.page, self.next_id, "Page.captureScreenshot", params));
        let data = answer["data"].as_str().expect("screenshot data");
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD.decode(data).expect("base64")
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// One DevTools call: sends it and returns its result, skipping the events in between.
async fn call<S>(ws: &mut S, id: u64, method: &str, params: serde_json::Value) -> serde_json::Value
where
    S: futures_util::Sink<Message>
        + futures_util::Stream<Item = Result<Message, tokio_tungstenite::tungstenite::Error>>
        + Unpin,
    <S as futures_util::Sink<Message>>::Error: std::fmt::Debug,
{
    let msg = serde_json::json!({ "id": id, "method": method, "params": params });
    ws.send(Message::text(msg.to_string())).await.expect("send to DevTools");
    let wait = async {
        while let Some(msg) = ws.next().await {
            let Ok(Message::Text(text)) = msg else { continue };
            let v: serde_json::Value = serde_json::from_str(&text).expect("DevTools JSON");
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
        panic!("DevTools closed during {method}");
    };
    tokio::time::timeout(Duration::from_secs(30), wait).await.unwrap_or_else(|_| panic!("{method} timed out"))
}
