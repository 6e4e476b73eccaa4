//! The front door of nod's local pages (`nod tune`, `nod study serve`): who may talk to a
//! server that moves a head or collects ratings, and a server loop that survives slow and
//! hostile clients ([`serve`]).
//!
//! A page on another site can make the browser connect to a loopback port; DNS rebinding can
//! make that site's name resolve to 127.0.0.1; another user of the same machine can connect
//! too. Hence three checks, each refused with its reason ([`Refused`]): the `Host` header must
//! name this server by an address (or `localhost`), not by a name someone else controls; the
//! request must carry the session's secret [`Token`], which only the person who started nod
//! saw; and a WebSocket's `Origin` must be the page's own.

mod serve;

pub use serve::{Limits, serve};

use std::net::{IpAddr, SocketAddr};

/// A secret of 128 random bits from the operating system, as 32 hex digits.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never into a log by accident.
        f.write_str("Token(…)")
    }
}

impl Token {
    /// A new token from the OS's random source.
    pub fn random() -> Result<Self, getrandom::Error> {
        let mut bytes = [0u8; 16];
        getrandom::fill(&mut bytes)?;
        Ok(Self(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// A token read back from a file (a study's key), if it is one.
    pub fn parse(text: &str) -> Option<Self> {
        (text.len() == 32 && text.bytes().all(|b| b.is_ascii_hexdigit()))
            .then(|| Self(text.to_ascii_lowercase()))
    }

    /// The token's text (for the URL the user is shown).
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is this token, compared in time that does not depend on where they
    /// differ.
    pub fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
    }
}

/// Why a request was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// `Host` names something other than this server's address (DNS rebinding looks so).
    #[error(
        "Host {0:?} is not this server: open the address nod printed (an IP address or localhost)"
    )]
    Host(String),
    /// No token, or the wrong one.
    #[error("no valid token: open the URL nod printed, with its ?token=…")]
    Token,
    /// A WebSocket or a POST from a page of another origin.
    #[error("Origin {0:?} is not this server's page")]
    Origin(String),
    /// A WebSocket without `Origin` (not a browser), refused unless allowed.
    #[error(
        "no Origin header: a script sends the page's own (Origin: http://HOST:PORT, as in the \
         URL nod printed), or nod is started with --allow-no-origin"
    )]
    NoOrigin,
}

impl Token {
    /// A request's `?token=` must be this one.
    pub fn check(&self, query: Option<&str>) -> Result<(), Refused> {
        match query.and_then(|q| query_value(q, "token")) {
            Some(t) if self.matches(t) => Ok(()),
            _ => Err(Refused::Token),
        }
    }
}

/// Who may talk to one server: by which name, from which page.
#[derive(Debug, Clone)]
pub struct Guard {
    bound: SocketAddr,
    allow_no_origin: bool,
}

impl Guard {
    /// The guard of a server listening on `bound`.
    pub fn new(bound: SocketAddr, allow_no_origin: bool) -> Self {
        Self {
            bound,
            allow_no_origin,
        }
    }

    /// The URL of `path_and_query` on this server, by the address listened on (loopback for
    /// an unspecified one: the person at the robot opens it there).
    pub fn url(&self, path_and_query: &str) -> String {
        format!("http://{}{path_and_query}", self.shown())
    }

    /// `host:port` as the URL gives it.
    pub fn shown(&self) -> String {
        let ip = match self.bound.ip() {
            IpAddr::V4(a) if a.is_unspecified() => IpAddr::from([127, 0, 0, 1]),
            IpAddr::V6(a) if a.is_unspecified() => IpAddr::from([0, 0, 0, 0, 0, 0, 0, 1]),
            ip => ip,
        };
        SocketAddr::new(ip, self.bound.port()).to_string()
    }

    /// A warning when the server can be reached from other machines, saying by whom.
    pub fn exposure(&self) -> Option<String> {
        let ip = self.bound.ip();
        (!ip.is_loopback()).then(|| {
            format!(
                "listening on {ip}, not loopback: anyone who can reach this machine's port {} on \
                 that network can try to connect; only the token keeps them out, and the \
                 traffic (the token too) is not encrypted",
                self.bound.port()
            )
        })
    }

    /// `Host` must be this server by address: the bound address (any address when bound to
    /// all), `localhost` or a loopback address when reachable on loopback, and the bound port.
    pub fn check_host(&self, host: Option<&str>) -> Result<(), Refused> {
        let refused = || Refused::Host(host.unwrap_or("").to_string());
        let host = host.ok_or_else(refused)?;
        let (name, port) = split_host(host).ok_or_else(refused)?;
        if port != self.bound.port() {
            return Err(refused());
        }
        let bound = self.bound.ip();
        let on_loopback = bound.is_loopback() || bound.is_unspecified();
        let ok = if name.eq_ignore_ascii_case("localhost") {
            on_loopback
        } else {
            match name.parse::<IpAddr>() {
                Ok(ip) => {
                    bound.is_unspecified()
                        || ip == bound
                        || (ip.is_loopback() && bound.is_loopback())
                }
                Err(_) => false,
            }
        };
        if ok { Ok(()) } else { Err(refused()) }
    }

    /// A WebSocket's (or a POST's) `Origin` must be the page's own, `http://` + the request's
    /// `Host` (checked before). Without one: refused unless allowed (`--allow-no-origin`).
    pub fn check_origin(&self, origin: Option<&str>, host: &str) -> Result<(), Refused> {
        match origin {
            Some(o) if o.eq_ignore_ascii_case(&format!("http://{host}")) => Ok(()),
            Some(o) => Err(Refused::Origin(o.to_string())),
            None if self.allow_no_origin => Ok(()),
            None => Err(Refused::NoOrigin),
        }
    }
}

/// Marks a response of a local page: not cached, not framed by another page (a click on a
/// framed tuning page would move the head), not sent on as a referrer (URLs hold tokens),
/// not sniffed as another type.
pub fn harden(headers: &mut axum::http::HeaderMap) {
    use axum::http::{HeaderValue, header};
    for (name, value) in [
        (header::CACHE_CONTROL, "no-store"),
        (header::REFERRER_POLICY, "no-referrer"),
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
    ] {
        headers.insert(name, HeaderValue::from_static(value));
    }
}

/// `name:port` (`[v6]:port`; no port means 80) of a Host header.
fn split_host(host: &str) -> Option<(&str, u16)> {
    let (name, port) = if let Some(rest) = host.strip_prefix('[') {
        let (name, after) = rest.split_once(']')?;
        match after {
            "" => (name, None),
            p => (name, Some(p.strip_prefix(':')?)),
        }
    } else {
        match host.rsplit_once(':') {
            Some((n, p)) => (n, Some(p)),
            None => (host, None),
        }
    };
    let port = match port {
        Some(p) => p.parse().ok()?,
        None => 80,
    };
    (!name.is_empty()).then_some((name, port))
}

/// The value of `key` in a query string (`a=1&token=…`), as sent: nod's values need no
/// decoding.
pub fn query_value<'q>(query: &'q str, key: &str) -> Option<&'q str> {
    query
        .split('&')
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: &str = "00112233445566778899aabbccddeeff";

    fn guard(bound: &str) -> Guard {
        Guard::new(bound.parse().expect("addr"), false)
    }

    #[test]
    fn tokens_are_random_and_compared_whole() {
        let (a, b) = (Token::random().expect("a"), Token::random().expect("b"));
        assert_ne!(a, b);
        assert_eq!(a.as_str().len(), 32);
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(&a.as_str()[..31]));
        assert!(!a.matches(""));
        assert_eq!(Token::parse(a.as_str()), Some(a.clone()));
        assert_eq!(Token::parse("xyz"), None);
        assert_eq!(format!("{a:?}"), "Token(…)");
    }

    #[test]
    fn only_this_servers_address_is_a_host() {
        let g = guard("127.0.0.1:8100");
        for ok in ["127.0.0.1:8100", "localhost:8100", "LOCALHOST:8100"] {
            assert_eq!(g.check_host(Some(ok)), Ok(()), "{ok}");
        }
        for bad in [
            "evil.example:8100",
            "127.0.0.1:8101",
            "127.0.0.1",
            "192.168.1.5:8100",
            "localhost.evil.example:8100",
            "",
            "[::1",
            ":8100",
        ] {
            assert!(g.check_host(Some(bad)).is_err(), "{bad}");
        }
        assert!(g.check_host(None).is_err());
        // Bound to every address: any address names it, a domain name does not.
        let all = guard("0.0.0.0:8000");
        assert_eq!(all.check_host(Some("192.168.1.5:8000")), Ok(()));
        assert_eq!(all.check_host(Some("[::1]:8000")), Ok(()));
        assert!(all.check_host(Some("rebind.evil.example:8000")).is_err());
        assert!(all.exposure().is_some() && g.exposure().is_none());
        assert_eq!(all.shown(), "127.0.0.1:8000");
        // Bound to one LAN address: that address only.
        let lan = guard("192.168.1.5:8000");
        assert_eq!(lan.check_host(Some("192.168.1.5:8000")), Ok(()));
        assert!(lan.check_host(Some("localhost:8000")).is_err());
        assert!(lan.check_host(Some("127.0.0.1:8000")).is_err());
        let v6 = guard("[::1]:80");
        assert_eq!(v6.check_host(Some("[::1]")), Ok(()));
        assert_eq!(v6.check_host(Some("localhost")), Ok(()));
    }

    #[test]
    fn the_token_and_the_origin_are_checked() {
        let g = guard("127.0.0.1:8100");
        let t = Token::parse(T).expect("token");
        assert_eq!(t.check(Some(&format!("token={T}"))), Ok(()));
        assert_eq!(t.check(Some(&format!("x=1&token={T}"))), Ok(()));
        assert_eq!(t.check(Some("token=00")), Err(Refused::Token));
        assert_eq!(t.check(Some("tokens=1")), Err(Refused::Token));
        assert_eq!(t.check(None), Err(Refused::Token));
        assert_eq!(g.url("/?token=x"), "http://127.0.0.1:8100/?token=x");
        let host = "127.0.0.1:8100";
        assert_eq!(g.check_origin(Some("http://127.0.0.1:8100"), host), Ok(()));
        for bad in ["http://evil.example", "null", "http://127.0.0.1:8101"] {
            assert_eq!(
                g.check_origin(Some(bad), host),
                Err(Refused::Origin(bad.into()))
            );
        }
        assert_eq!(g.check_origin(None, host), Err(Refused::NoOrigin));
        let scripts = Guard::new(host.parse().expect("addr"), true);
        assert_eq!(scripts.check_origin(None, host), Ok(()));
        assert!(
            scripts
                .check_origin(Some("http://evil.example"), host)
                .is_err()
        );
    }
}
