//! Which web pages may read the frame tree: the `Origin` check of the web view's HTTP routes
//! and of its Foxglove WebSocket server.
//!
//! Browsers apply no CORS to WebSockets, so without this any site the operator visits could
//! open `ws://127.0.0.1:8766` and read the whole tree live. A request is answered when it
//! carries no `Origin` (native tools: Foxglove's SDKs, scripts, `curl`), or its origin is
//! - the web view's own page (`http://HOST:PAGE_PORT`, `HOST` as the request names it),
//! - on this machine (`http(s)://localhost`, `127.0.0.1` or `[::1]`, any port),
//! - Foxglove's web app ([`FOXGLOVE_APP`]) or its desktop app (whose pages are `file://`
//!   files: Chromium sends `Origin: file://` for their WebSockets),
//! - or one given with `--allow-origin`.
//!
//! `Origin: null` (sandboxed frames, which any site can make) is refused.
//!
//! ```
//! use frametree_daemon::web::origin::Origins;
//! let origins = Origins::new(8765, &["https://studio.example.com".to_owned()]);
//! assert!(origins.allows(None, "127.0.0.1:8766"));
//! assert!(origins.allows(Some("https://app.foxglove.dev"), "127.0.0.1:8766"));
//! assert!(origins.allows(Some("http://robot.local:8765"), "robot.local:8766"));
//! assert!(origins.allows(Some("https://studio.example.com"), "127.0.0.1:8766"));
//! assert!(!origins.allows(Some("https://evil.example"), "127.0.0.1:8766"));
//! ```

/// Foxglove's web app.
pub const FOXGLOVE_APP: &str = "https://app.foxglove.dev";

/// The origin of pages loaded from files, as Chromium (and so Foxglove's Electron desktop
/// app) sends it.
pub const FILE_PAGES: &str = "file://";

/// The origins allowed to read the tree (see the module docs).
#[derive(Clone, Debug)]
pub struct Origins {
    page_port: u16,
    extra: Vec<String>,
}

/// An origin as compared: lower case, without a trailing `/`.
fn normal(origin: &str) -> String {
    let origin = origin.trim().to_ascii_lowercase();
    match origin.strip_suffix('/') {
        Some(bare) if !bare.ends_with(':') && !bare.ends_with('/') => bare.to_owned(),
        _ => origin,
    }
}

/// Whether `host` (without its port) is a name or address of this machine's loopback.
fn is_loopback_host(host: &str) -> bool {
    matches!(host, "localhost" | "[::1]")
        || host.parse::<std::net::Ipv4Addr>().is_ok_and(|ip| ip.is_loopback())
}

/// The host of `authority` (`HOST[:PORT]`, `HOST` possibly a bracketed IPv6 address).
fn host_of(authority: &str) -> &str {
    if authority.starts_with('[') {
        return authority.split_inclusive(']').next().unwrap_or(authority);
    }
    authority.rsplit_once(':').map_or(authority, |(host, _)| host)
}

impl Origins {
    /// The origins of a web view whose page is on port `page_port`, and `extra` ones
    /// (`--allow-origin`).
    pub fn new(page_port: u16, extra: &[String]) -> Origins {
        Origins { page_port, extra: extra.iter().map(|o| normal(o)).collect() }
    }

    /// Whether a request with `origin` (its `Origin` header, if any) to `host` (its `Host`
    /// header) is answered.
    pub fn allows(&self, origin: Option<&str>, host: &str) -> bool {
        let Some(origin) = origin else { return true };
        let origin = normal(origin);
        if origin == FOXGLOVE_APP || origin == FILE_PAGES || self.extra.contains(&origin) {
            return true;
        }
        let page = format!("http://{}:{}", host_of(&host.to_ascii_lowercase()), self.page_port);
        if origin == page {
            return true;
        }
        match origin.split_once("://") {
            Some(("http" | "https", authority)) => is_loopback_host(host_of(authority)),
            _ => false,
        }
    }

    /// Why a request with `origin` is refused (for the 403 answer).
    pub fn refusal(origin: &str) -> String {
        format!(
            "pages of {origin} may not read this frame tree (allowed: the web view's own page, \
             localhost, {FOXGLOVE_APP}, Foxglove's desktop app); to allow them, pass --allow-origin {origin}"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn native_tools_the_page_this_machine_and_foxglove_are_allowed_and_others_not() {
        let o = Origins::new(8765, &["HTTPS://Tools.Example.com/".to_owned()]);
        let host = "127.0.0.1:8766";
        for allowed in [
            None,
            Some("http://127.0.0.1:8765"),
            Some("http://localhost:3000"),
            Some("https://localhost"),
            Some("http://[::1]:8765"),
            Some("http://127.0.0.2:80"),
            Some("https://app.foxglove.dev"),
            Some("https://app.foxglove.dev/"),
            Some("file://"),
            Some("https://tools.example.com"),
        ] {
            assert!(o.allows(allowed, host), "{allowed:?}");
        }
        for refused in [
            "null",
            "https://evil.example",
            "http://localhost.evil.example",
            "http://127.0.0.1.evil.example",
            "https://app.foxglove.dev.evil.example",
            "ws://localhost:1",
            "http://robot.local:8765",
            "",
        ] {
            assert!(!o.allows(Some(refused), host), "{refused}");
        }
        assert!(o.allows(Some("http://robot.local:8765"), "robot.local:8766"), "the page's own, remote");
        assert!(!o.allows(Some("http://robot.local:9999"), "robot.local:8766"));
        assert!(Origins::refusal("https://evil.example").contains("--allow-origin https://evil.example"));
    }

    #[test]
    fn hosts_are_taken_apart_with_and_without_ports() {
        assert_eq!(host_of("localhost:80"), "localhost");
        assert_eq!(host_of("[::1]:80"), "[::1]");
        assert_eq!(host_of("[::1]"), "[::1]");
        assert_eq!(host_of("example.com"), "example.com");
    }
}
