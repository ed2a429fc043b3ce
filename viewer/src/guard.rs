//! Who may use the viewer (docs/design.md, "Who may drive the viewer"). A page steers the
//! obstacle and switches pilots, so only the viewer's own page may: a request must name the
//! viewer's own address as its Host (a DNS rebinding names another) and, for the WebSocket,
//! come from a page of that same origin (any other site's page names its own). Served beyond
//! loopback, the viewer also asks for a random token that only its printed URL carries, as
//! notebook servers do. Pages at once and commands per second per page are capped, so that no
//! client can starve the others.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use axum::http::{HeaderMap, StatusCode, header};

/// Pages connected at once, at most.
pub const MAX_PAGES: usize = 32;
/// Commands a page may send per second, sustained (a steering page sends one a control step).
pub const COMMANDS_PER_SECOND: f64 = 100.0;
/// Commands a page may send at once after a quiet spell.
pub const COMMAND_BURST: f64 = 200.0;

/// The checks for one viewer.
#[derive(Debug)]
pub struct Guard {
    /// The Host values that name this viewer; empty where any does (a token guards it).
    hosts: Vec<String>,
    token: Option<String>,
    pages: AtomicUsize,
}

/// Why a request was refused: its status and a line that says why.
pub type Refusal = (StatusCode, &'static str);

impl Guard {
    /// The checks of a viewer listening on `addr`: a token where it is not loopback.
    pub fn new(addr: SocketAddr) -> std::io::Result<Self> {
        let port = addr.port();
        let (hosts, token) = if addr.ip().is_loopback() {
            let names = ["localhost".to_string(), "127.0.0.1".into(), "[::1]".into()];
            let mut hosts: Vec<String> = names.iter().map(|n| format!("{n}:{port}")).collect();
            hosts.push(addr.to_string());
            (hosts, None)
        } else {
            (Vec::new(), Some(token()?))
        };
        Ok(Self { hosts, token, pages: AtomicUsize::new(0) })
    }

    /// The token the page's URL must carry, if any.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// A request for one of the viewer's files: its Host names the viewer.
    pub fn check_host(&self, headers: &HeaderMap) -> Result<(), Refusal> {
        if self.hosts.is_empty() {
            return Ok(());
        }
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
        if self.hosts.iter().any(|h| h.eq_ignore_ascii_case(host)) {
            Ok(())
        } else {
            Err((StatusCode::FORBIDDEN, "this viewer serves its own address only\n"))
        }
    }

    /// A WebSocket upgrade: its Host, an Origin (where a browser sent one) of that same host,
    /// and the token (where there is one) in the query.
    pub fn check_socket(&self, headers: &HeaderMap, query: Option<&str>) -> Result<(), Refusal> {
        self.check_host(headers)?;
        if let Some(origin) = headers.get(header::ORIGIN) {
            let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
            let origin = origin.to_str().unwrap_or("");
            let own = ["http://", "https://"]
                .iter()
                .any(|s| origin.strip_prefix(s).is_some_and(|o| o.eq_ignore_ascii_case(host)));
            if !own {
                return Err((StatusCode::FORBIDDEN, "only the viewer's own page may connect\n"));
            }
        }
        if let Some(token) = &self.token {
            let given = query
                .into_iter()
                .flat_map(|q| q.split('&'))
                .find_map(|kv| kv.strip_prefix("token="))
                .unwrap_or("");
            if !same(given.as_bytes(), token.as_bytes()) {
                return Err((
                    StatusCode::FORBIDDEN,
                    "open the URL the viewer printed: its token is missing or wrong\n",
                ));
            }
        }
        Ok(())
    }

    /// A place for one more page, held until the returned slot drops; none when full.
    pub fn admit(self: &Arc<Self>) -> Result<Page, Refusal> {
        let before = self.pages.fetch_add(1, Ordering::AcqRel);
        let page = Page(self.clone());
        if before >= MAX_PAGES {
            return Err((StatusCode::SERVICE_UNAVAILABLE, "too many pages are connected\n"));
        }
        Ok(page)
    }
}

/// A connected page's place; dropping it frees the place.
#[derive(Debug)]
pub struct Page(Arc<Guard>);

impl Drop for Page {
    fn drop(&mut self) {
        self.0.pages.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A page's command budget: a token bucket of [`COMMAND_BURST`] refilled at
/// [`COMMANDS_PER_SECOND`].
#[derive(Debug)]
pub struct Budget {
    left: f64,
    at: Instant,
}

impl Default for Budget {
    fn default() -> Self {
        Self { left: COMMAND_BURST, at: Instant::now() }
    }
}

impl Budget {
    /// Whether one more command may go through now.
    pub fn take(&mut self) -> bool {
        self.take_at(Instant::now())
    }

    fn take_at(&mut self, now: Instant) -> bool {
        let refill = now.saturating_duration_since(self.at).as_secs_f64() * COMMANDS_PER_SECOND;
        (self.left, self.at) = ((self.left + refill).min(COMMAND_BURST), now);
        if self.left < 1.0 {
            return false;
        }
        self.left -= 1.0;
        true
    }
}

/// 128 random bits from the operating system, as hex.
fn token() -> std::io::Result<String> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes).map_err(std::io::Error::other)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Equal, in time that does not depend on where they differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(host: &str, origin: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, HeaderValue::from_str(host).unwrap());
        if let Some(o) = origin {
            h.insert(header::ORIGIN, HeaderValue::from_str(o).unwrap());
        }
        h
    }

    #[test]
    fn a_loopback_viewer_admits_its_own_host_and_origin_only() {
        let g = Guard::new("127.0.0.1:18765".parse().unwrap()).unwrap();
        assert!(g.token().is_none());
        for host in ["127.0.0.1:18765", "localhost:18765", "LOCALHOST:18765"] {
            assert!(g.check_host(&headers(host, None)).is_ok(), "{host}");
            let own = format!("http://{host}");
            assert!(g.check_socket(&headers(host, Some(&own)), None).is_ok(), "{host}");
        }
        for host in ["rebind.evil.com:18765", "127.0.0.1:9999", "localhost", ""] {
            assert_eq!(g.check_host(&headers(host, None)).unwrap_err().0, StatusCode::FORBIDDEN);
        }
        let evil = headers("127.0.0.1:18765", Some("http://evil.example.com"));
        assert_eq!(g.check_socket(&evil, None).unwrap_err().0, StatusCode::FORBIDDEN);
        let other_port = headers("127.0.0.1:18765", Some("http://127.0.0.1:8000"));
        assert!(g.check_socket(&other_port, None).is_err());
        // A client that is no browser sends no Origin: no page of another site is behind it.
        assert!(g.check_socket(&headers("127.0.0.1:18765", None), None).is_ok());
    }

    #[test]
    fn beyond_loopback_the_socket_asks_for_the_token() {
        let g = Guard::new("0.0.0.0:18766".parse().unwrap()).unwrap();
        let t = g.token().unwrap().to_string();
        assert_eq!(t.len(), 32);
        assert_ne!(t, Guard::new("0.0.0.0:18766".parse().unwrap()).unwrap().token().unwrap());
        let h = headers("colav-box:18766", Some("http://colav-box:18766"));
        assert!(g.check_socket(&h, Some(&format!("token={t}"))).is_ok());
        assert!(g.check_socket(&h, Some(&format!("x=1&token={t}"))).is_ok());
        assert!(g.check_socket(&h, None).is_err());
        assert!(g.check_socket(&h, Some("token=0123")).is_err());
        let wrong = t.chars().rev().collect::<String>();
        assert!(g.check_socket(&h, Some(&format!("token={wrong}"))).is_err());
    }

    #[test]
    fn pages_are_capped_and_their_places_freed() {
        let g = Arc::new(Guard::new("127.0.0.1:1".parse().unwrap()).unwrap());
        let pages: Vec<Page> = (0..MAX_PAGES).map(|_| g.admit().unwrap()).collect();
        assert_eq!(g.admit().unwrap_err().0, StatusCode::SERVICE_UNAVAILABLE);
        drop(pages);
        assert!(g.admit().is_ok());
        assert_eq!(g.pages.load(Ordering::Acquire), 0);
    }

    #[test]
    fn a_page_gets_its_burst_then_the_sustained_rate() {
        let t0 = Instant::now();
        let mut b = Budget { left: COMMAND_BURST, at: t0 };
        let burst = (0..1000).filter(|_| b.take_at(t0)).count();
        assert_eq!(burst, COMMAND_BURST as usize);
        let later = t0 + std::time::Duration::from_millis(100);
        let refilled = (0..1000).filter(|_| b.take_at(later)).count();
        assert_eq!(refilled, (COMMANDS_PER_SECOND * 0.1).round() as usize);
    }
}
