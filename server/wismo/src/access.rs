//! Who may do what: the access token, the Origin check for WebSocket upgrades, and the request
//! limits, as middleware in front of `/api`.
//!
//! - Writes and robot control (every `/api` request that is not `GET`/`HEAD`) need
//!   `Authorization: Bearer <token>`; reads are open on a loopback bind and need the token too
//!   on any other. The token is compared in constant time.
//! - A WebSocket upgrade whose `Origin` is not this server is refused with 403 (a page of another
//!   site cannot watch or drive the arm through the user's browser); requests without an
//!   `Origin` (command-line clients) are not browsers and pass.
//! - No CORS headers are ever sent, so browsers keep other sites' scripts out.
//! - A request whose `Host` is not this server is refused with 403 on every route, pages and
//!   the viewer included ([`host_guard`]): a page of another site whose name the attacker points
//!   at 127.0.0.1 (DNS rebinding) is same-origin with itself, not with the workbench, and would
//!   otherwise read worlds, sessions and recordings. Allowed: `localhost`, `127.0.0.1`, `[::1]`,
//!   the bound address when it is not a wildcard, and names given with `--allowed-host`. A
//!   request without `Host` (an HTTP/1.0 client; browsers always send one) passes.
//!
//! The token comes from `$WISMO_TOKEN`, or from the token file (created at first start with 32
//! random bytes, owner-only permissions).

use std::io::{Read as _, Write as _};
use std::net::IpAddr;
use std::path::{Path, PathBuf};

use axum::extract::{Request, State};
use axum::http::{HeaderMap, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;

/// Shortest token accepted on a non-loopback bind.
pub const MIN_TOKEN_LEN: usize = 32;

/// Where a token came from (so that a token the user set is never printed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TokenSource {
    /// `$WISMO_TOKEN`.
    Environment,
    /// The token file, as it was.
    File,
    /// Generated now and written to the token file.
    Generated,
}

/// The access policy of one server.
#[derive(Clone, Debug)]
pub struct Access {
    token: String,
    /// Reads need the token too (any bind but loopback).
    guard_reads: bool,
    /// The names a request's `Host` may give (lower case, no port).
    hosts: Vec<String>,
}

impl Access {
    /// A policy with `token`; `guard_reads` also guards `GET`s. Requests must name a loopback
    /// host ([`Access::allow_hosts`] adds others).
    pub fn new(token: impl Into<String>, guard_reads: bool) -> Access {
        Access {
            token: token.into(),
            guard_reads,
            hosts: ["localhost", "127.0.0.1", "[::1]"]
                .map(str::to_owned)
                .to_vec(),
        }
    }

    /// Also allows the bound address `bind` (unless it is a wildcard, which names no host) and
    /// the host names `names` (`--allowed-host`; a port, if given, is ignored).
    pub fn allow_hosts(mut self, bind: IpAddr, names: &[String]) -> Access {
        if !bind.is_unspecified() {
            self.hosts.push(match bind {
                IpAddr::V4(a) => a.to_string(),
                IpAddr::V6(a) => format!("[{a}]"),
            });
        }
        self.hosts.extend(
            names
                .iter()
                .map(|n| host_name(n.trim()).to_ascii_lowercase()),
        );
        self.hosts.sort();
        self.hosts.dedup();
        self
    }

    /// The host names requests may give.
    pub fn allowed_hosts(&self) -> &[String] {
        &self.hosts
    }

    /// Whether a `Host` header value names this server.
    pub fn allows_host(&self, host: &str) -> bool {
        let name = host_name(host.trim());
        self.hosts.iter().any(|h| h.eq_ignore_ascii_case(name))
    }

    /// The token.
    pub fn token(&self) -> &str {
        &self.token
    }

    fn allows(&self, headers: &HeaderMap) -> bool {
        let Some(given) = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
        else {
            return false;
        };
        constant_time_eq(given.trim().as_bytes(), self.token.as_bytes())
    }
}

/// Equal in a time that depends on the lengths only, not on where the bytes differ.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    let mut diff = u8::from(a.len() != b.len());
    for i in 0..a.len().max(b.len()) {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= x ^ y;
    }
    // Keep the optimiser from turning the loop into an early exit.
    std::hint::black_box(diff) == 0
}

/// The default token file: `$XDG_CONFIG_HOME/wismo/token`, else `~/.config/wismo/token`.
pub fn default_token_file() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("wismo").join("token"))
}

/// The token: `from_env` (`$WISMO_TOKEN`) if set, else the file's, else a new one written to
/// `file`.
pub fn load_or_create_token(
    from_env: Option<String>,
    file: &Path,
) -> anyhow::Result<(String, TokenSource)> {
    if let Some(t) = from_env {
        let t = t.trim().to_owned();
        anyhow::ensure!(!t.is_empty(), "WISMO_TOKEN is set but empty");
        return Ok((t, TokenSource::Environment));
    }
    match std::fs::read_to_string(file) {
        Ok(t) if !t.trim().is_empty() => return Ok((t.trim().to_owned(), TokenSource::File)),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => anyhow::bail!("cannot read the token file {}: {e}", file.display()),
    }
    let token = random_token()?;
    write_private(file, &token)
        .map_err(|e| anyhow::anyhow!("cannot write the token file {}: {e}", file.display()))?;
    Ok((token, TokenSource::Generated))
}

fn random_token() -> anyhow::Result<String> {
    let mut bytes = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| anyhow::anyhow!("cannot read /dev/urandom for a token: {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Writes `text` to `file`, readable by the owner only (its folder too, when created).
fn write_private(file: &Path, text: &str) -> std::io::Result<()> {
    if let Some(dir) = file.parent() {
        let mut b = std::fs::DirBuilder::new();
        b.recursive(true);
        #[cfg(unix)]
        std::os::unix::fs::DirBuilderExt::mode(&mut b, 0o700);
        b.create(dir)?;
    }
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut o, 0o600);
    let mut f = o.open(file)?;
    f.write_all(text.as_bytes())?;
    f.write_all(b"\n")?;
    f.sync_all()
}

/// Middleware: the token for writes (and reads, when guarded), and the Origin check for
/// WebSocket upgrades.
pub async fn guard(State(access): State<Access>, mut request: Request, next: Next) -> Response {
    let authorized = access.allows(request.headers());
    let headers = request.headers();
    if headers
        .get(header::UPGRADE)
        .is_some_and(|u| u.as_bytes().eq_ignore_ascii_case(b"websocket"))
        && !same_origin(headers)
    {
        return ApiError(AppError::Forbidden(
            "WebSocket upgrades from another origin are refused".to_owned(),
        ))
        .into_response();
    }
    let read = matches!(*request.method(), Method::GET | Method::HEAD);
    if (!read || access.guard_reads) && !authorized {
        let mut response = ApiError(AppError::Unauthorized(if read {
            "this server needs `Authorization: Bearer <token>` (see the URL it printed at start)"
                .to_owned()
        } else {
            "writes and robot control need `Authorization: Bearer <token>` (see the URL the \
             server printed at start)"
                .to_owned()
        }))
        .into_response();
        response.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            header::HeaderValue::from_static("Bearer"),
        );
        return response;
    }
    // Handlers that take commands on a read (a session's event stream) ask whether the token
    // came with it.
    request.extensions_mut().insert(Authorized(authorized));
    next.run(request).await
}

/// The host of a `Host` value without its port: `localhost:8080` → `localhost`,
/// `[::1]:8080` → `[::1]`.
fn host_name(host: &str) -> &str {
    if host.starts_with('[') {
        return host.find(']').map_or(host, |end| &host[..=end]);
    }
    host.rsplit_once(':')
        .filter(|(_, port)| port.bytes().all(|b| b.is_ascii_digit()))
        .map_or(host, |(name, _)| name)
}

/// Middleware on every route: a request whose `Host` names another server is refused with 403
/// (see the module's documentation).
pub async fn host_guard(State(access): State<Access>, request: Request, next: Next) -> Response {
    let host = request
        .headers()
        .get(header::HOST)
        .map(|h| h.to_str().unwrap_or("\u{fffd}").to_owned())
        .or_else(|| request.uri().authority().map(|a| a.as_str().to_owned()));
    match host {
        Some(host) if !access.allows_host(&host) => ApiError(AppError::Forbidden(format!(
            "requests to this workbench must name it as {}, not `{host}` (a page elsewhere \
             cannot read or drive the arm through your browser); start the server with \
             `--allowed-host {}` to allow that name",
            access.hosts.join(", "),
            host_name(&host)
        )))
        .into_response(),
        _ => next.run(request).await,
    }
}

/// Whether a request carried the access token (a request extension set by [`guard`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Authorized(pub bool);

/// No `Origin` (not a browser), or an `Origin` whose authority is the request's `Host`.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let (Ok(origin), Some(host)) = (
        origin.to_str(),
        headers.get(header::HOST).and_then(|h| h.to_str().ok()),
    ) else {
        return false;
    };
    origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"))
        .is_some_and(|authority| authority.eq_ignore_ascii_case(host))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn hosts_are_loopback_names_the_bound_address_and_the_allowed_names() {
        let a = Access::new("t", false);
        for host in [
            "localhost",
            "localhost:8080",
            "LOCALHOST:1",
            "127.0.0.1:80",
            "[::1]:8080",
            "[::1]",
        ] {
            assert!(a.allows_host(host), "{host}");
        }
        for host in [
            "evil.example",
            "evil.example:8080",
            "localhost.evil.example",
            "127.0.0.2",
            "[::2]",
            "",
            "localhost:8080:1",
        ] {
            assert!(!a.allows_host(host), "{host}");
        }
        let b = Access::new("t", true).allow_hosts(
            "192.168.1.5".parse().unwrap(),
            &["Robot-Cell.lab:9000".to_owned()],
        );
        assert!(b.allows_host("192.168.1.5:8080"));
        assert!(b.allows_host("robot-cell.lab"));
        assert!(!b.allows_host("192.168.1.6"));
        let c = Access::new("t", true).allow_hosts("0.0.0.0".parse().unwrap(), &[]);
        assert!(!c.allows_host("0.0.0.0"), "a wildcard names no host");
        let d = Access::new("t", true).allow_hosts("fe80::1".parse().unwrap(), &[]);
        assert!(d.allows_host("[fe80::1]:8080"));
    }

    #[test]
    fn constant_time_eq_compares_whole_strings() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
        assert!(!constant_time_eq(b"", b"a"));
        assert!(constant_time_eq(b"", b""));
    }

    #[test]
    fn a_new_token_file_is_owner_only_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("cfg/wismo/token");
        let (t, source) = load_or_create_token(None, &file).unwrap();
        assert_eq!(source, TokenSource::Generated);
        assert_eq!(t.len(), 64);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(&file).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        assert_eq!(
            load_or_create_token(None, &file).unwrap(),
            (t.clone(), TokenSource::File)
        );
        let (e, source) = load_or_create_token(Some(" set ".into()), &file).unwrap();
        assert_eq!((e.as_str(), source), ("set", TokenSource::Environment));
        assert!(load_or_create_token(Some(String::new()), &file).is_err());
    }

    #[test]
    fn origins_must_be_this_server() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, "127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h));
        h.insert(header::ORIGIN, "http://127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h));
        h.insert(header::ORIGIN, "http://evil.example".parse().unwrap());
        assert!(!same_origin(&h));
        h.insert(header::ORIGIN, "null".parse().unwrap());
        assert!(!same_origin(&h));
    }
}
