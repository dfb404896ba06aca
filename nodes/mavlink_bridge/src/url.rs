//! MAVROS-style connection URLs (`fcu_url`, `gcs_url`), parsed the way libmavconn parses them.
//!
//! Followed: `mavlink/mavros` 2.12.0, `libmavconn/src/interface.cpp`
//! (`MAVConnInterface::open_url_no_connect`, `url_parse_host`, `url_parse_query`, `url_parse_udp`,
//! `url_parse_tcp_client`, `url_parse_tcp_server`, `url_parse_serial`), the defaults in
//! `libmavconn/include/mavconn/{udp,tcp,serial}.hpp`, and the URL table in `mavros/README.md` and
//! `libmavconn/README.md`:
//!
//! | form | meaning | defaults |
//! |---|---|---|
//! | `udp://[bind_host][:port]@[remote_host[:port]][/?ids=sys,comp]` | UDP | bind `0.0.0.0:14555`, remote port 14550; empty remote host = learn the peer from the first datagram |
//! | `udp-b://[bind_host][:port]@[:port][/?ids=…]` | UDP, broadcast until a peer is heard | as `udp://` |
//! | `udp-pb://[bind_host][:port]@[:port][/?ids=…]` | UDP, permanent broadcast | as `udp://` |
//! | `tcp://[server_host][:port][/?ids=…]` | TCP client | `localhost:5760` |
//! | `tcp-l://[bind_host][:port][/?ids=…]` | TCP server | `0.0.0.0:5760` |
//! | `serial:///path/to/device[:baud][?ids=…]` | serial | `/dev/ttyACM0`, 57600 baud |
//! | `serial-hwfc:///path/to/device[:baud][?ids=…]` | serial, RTS/CTS flow control | as `serial://` |
//! | `/path/to/device[:baud]` | serial (no `://` at all) | as `serial://` |
//!
//! As in libmavconn: the scheme and the host part are lower-cased; host and port split at the
//! first `:`; an omitted host or port takes the default; for UDP the part before the first `@`
//! is the bind side, the part after it the remote side; `?ids=sys,comp` sets *our own* system and
//! component id on that link (overriding the `system_id`/`component_id` parameters). For network
//! schemes libmavconn only sees a query after a `/` (`udp://:14540@:14557/?ids=1,191`).
//!
//! Where libmavconn silently does something surprising, this parser refuses the URL and says
//! why, so a mistyped `fcu_url` fails at start-up instead of flying on a wrong link:
//! - a port or baud that is not all digits (`std::stoi` would take `"14557x"` as 14557 and throw
//!   on `"abc"`), a port over 65535, a zero remote/server port or a zero baud;
//! - a host made only of digits (`udp://:14551@14555` means host "14555" to libmavconn, which the
//!   resolver reads as the IPv4 address 0.0.56.219 — the `:` was forgotten);
//! - a query where libmavconn would ignore it (`udp://…:14557?ids=1,2` with no `/`, or after a
//!   bare device path), a query other than `ids=sys,comp`, ids that are not 1..=255;
//! - a remote host on `udp-b://`/`udp-pb://` (libmavconn replaces it with broadcast);
//! - a path after a network URL other than `/`, a host part in a serial URL
//!   (`serial://dev/ttyUSB0` would open `/ttyUSB0`), whitespace anywhere;
//! - a bare form that does not start with `/` (libmavconn would try to open `localhost:14550`
//!   as a serial device).
//!
//! One extension: a bracketed IPv6 host, `[::1]:14555` (libmavconn splits at the first `:` and so
//! cannot take IPv6 at all).
//!
//! Nothing here resolves host names or opens anything.

use std::fmt;
use std::net::{Ipv4Addr, Ipv6Addr};
use std::str::FromStr;

use thiserror::Error;

/// UDP bind port when the URL gives none: `MAVConnUDP::DEFAULT_BIND_PORT` (libmavconn `udp.hpp`).
pub const DEFAULT_UDP_BIND_PORT: u16 = 14555;
/// UDP remote port when the URL gives none: `MAVConnUDP::DEFAULT_REMOTE_PORT` (the GCS port).
pub const DEFAULT_UDP_REMOTE_PORT: u16 = 14550;
/// Bind host when the URL gives none (UDP and TCP server): IPv4 ANY, as `url_parse_udp` and
/// `url_parse_tcp_server` pass it (the header's `DEFAULT_BIND_HOST = "localhost"` is never used
/// by URL parsing).
pub const DEFAULT_BIND_HOST: &str = "0.0.0.0";
/// TCP client server host when the URL gives none (`url_parse_tcp_client`).
pub const DEFAULT_TCP_SERVER_HOST: &str = "localhost";
/// TCP port (client and server) when the URL gives none: 5760, ArduPilot SITL's first serial.
pub const DEFAULT_TCP_PORT: u16 = 5760;
/// Serial device when a serial URL gives none: `MAVConnSerial::DEFAULT_DEVICE`.
pub const DEFAULT_SERIAL_DEVICE: &str = "/dev/ttyACM0";
/// Serial baud rate when the URL gives none: `MAVConnSerial::DEFAULT_BAUDRATE`.
pub const DEFAULT_SERIAL_BAUD: u32 = 57600;

/// A host (name or address, not resolved) and a port.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct HostPort {
    /// Host name or literal address, lower-cased; IPv6 without brackets.
    pub host: String,
    /// Port; 0 only on a bind side (an ephemeral port).
    pub port: u16,
}

impl HostPort {
    fn new(host: impl Into<String>, port: u16) -> Self {
        Self { host: host.into(), port }
    }

    /// True when the host is `localhost`, an IPv4 address in 127.0.0.0/8 or `::1`.
    pub fn is_loopback(&self) -> bool {
        is_loopback_host(&self.host)
    }
}

impl fmt::Display for HostPort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.host.contains(':') {
            write!(f, "[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{}:{}", self.host, self.port)
        }
    }
}

/// Where a link goes, as a connection URL describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// `udp://`: bind locally; send to `remote`, or, when `None` (empty remote host), to whoever
    /// sent the latest datagram (libmavconn updates the remote on every packet).
    Udp {
        /// Local address to bind.
        bind: HostPort,
        /// Fixed peer, or `None` to learn it from the first datagram.
        remote: Option<HostPort>,
    },
    /// `udp-b://` (`permanent == false`: broadcast until a peer is heard, then talk to it) or
    /// `udp-pb://` (`permanent == true`: always broadcast), to 255.255.255.255:`remote_port`.
    UdpBroadcast {
        /// Local address to bind.
        bind: HostPort,
        /// Destination port of the broadcasts.
        remote_port: u16,
        /// `udp-pb://`: keep broadcasting after a peer is heard.
        permanent: bool,
    },
    /// `tcp://`: connect to a server.
    TcpClient {
        /// Server to connect to.
        server: HostPort,
    },
    /// `tcp-l://`: listen for clients.
    TcpServer {
        /// Local address to listen on.
        bind: HostPort,
    },
    /// `serial://`, `serial-hwfc://` or a bare device path.
    Serial {
        /// Device path, case kept.
        path: String,
        /// Baud rate.
        baud: u32,
        /// RTS/CTS hardware flow control (`serial-hwfc://`).
        flow_control: bool,
    },
}

impl Endpoint {
    /// True when every address of the link is loopback (`localhost`, 127.x, `::1`) or, for a UDP
    /// remote, not given (learnt from the first datagram — which can then only come from where
    /// the bind address lets it). Broadcast and serial links are never loopback-only; neither is
    /// a bind on `0.0.0.0`. Tests use it to refuse a URL that could reach outside the machine.
    pub fn is_loopback_only(&self) -> bool {
        match self {
            Endpoint::Udp { bind, remote } => bind.is_loopback() && remote.as_ref().is_none_or(HostPort::is_loopback),
            Endpoint::UdpBroadcast { .. } | Endpoint::Serial { .. } => false,
            Endpoint::TcpClient { server } => server.is_loopback(),
            Endpoint::TcpServer { bind } => bind.is_loopback(),
        }
    }
}

/// Our own MAVLink ids on one link, from `?ids=sys,comp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LinkIds {
    /// Our system id (1..=255).
    pub system: u8,
    /// Our component id (1..=255).
    pub component: u8,
}

/// A parsed connection URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionUrl {
    /// Where the link goes.
    pub endpoint: Endpoint,
    /// Own ids from `?ids=`, overriding the node's `system_id`/`component_id` for this link.
    pub ids: Option<LinkIds>,
}

impl ConnectionUrl {
    /// Parses a MAVROS connection URL (see the module docs for the accepted forms).
    pub fn parse(url: &str) -> Result<Self, UrlError> {
        parse(url).map_err(|problem| UrlError { url: url.to_owned(), problem })
    }

    /// See [`Endpoint::is_loopback_only`].
    pub fn is_loopback_only(&self) -> bool {
        self.endpoint.is_loopback_only()
    }
}

impl FromStr for ConnectionUrl {
    type Err = UrlError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// The canonical URL, every default written out; it parses back to the same value.
impl fmt::Display for ConnectionUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let slash_for_query = match self.endpoint {
            Endpoint::Udp { ref bind, ref remote } => {
                write!(f, "udp://{bind}@")?;
                if let Some(remote) = remote {
                    write!(f, "{remote}")?;
                }
                "/"
            }
            Endpoint::UdpBroadcast { ref bind, remote_port, permanent } => {
                let scheme = if permanent { "udp-pb" } else { "udp-b" };
                write!(f, "{scheme}://{bind}@:{remote_port}")?;
                "/"
            }
            Endpoint::TcpClient { ref server } => {
                write!(f, "tcp://{server}")?;
                "/"
            }
            Endpoint::TcpServer { ref bind } => {
                write!(f, "tcp-l://{bind}")?;
                "/"
            }
            Endpoint::Serial { ref path, baud, flow_control } => {
                let scheme = if flow_control { "serial-hwfc" } else { "serial" };
                write!(f, "{scheme}://{path}:{baud}")?;
                ""
            }
        };
        if let Some(ids) = self.ids {
            write!(f, "{slash_for_query}?ids={},{}", ids.system, ids.component)?;
        }
        Ok(())
    }
}

/// A connection URL that cannot be used, with the URL and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{url}: {problem}")]
pub struct UrlError {
    /// The URL as given.
    pub url: String,
    /// What is wrong.
    pub problem: UrlProblem,
}

/// What is wrong with a connection URL.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UrlProblem {
    /// Empty string.
    #[error("empty connection URL")]
    Empty,
    /// Whitespace somewhere in the URL.
    #[error("whitespace in connection URL")]
    Whitespace,
    /// No `://` and not an absolute device path.
    #[error(
        "not a URL (no '://') and not a device path (no leading '/'); \
         expected udp://, udp-b://, udp-pb://, tcp://, tcp-l://, serial://, serial-hwfc:// or /dev/…"
    )]
    NotAUrl,
    /// A scheme libmavconn does not know.
    #[error("unknown scheme '{0}'; expected udp, udp-b, udp-pb, tcp, tcp-l, serial or serial-hwfc")]
    UnknownScheme(String),
    /// UDP URL without the `@` between bind and remote side.
    #[error("UDP URL needs '@' between the bind and the remote side (e.g. udp://:14540@localhost:14557)")]
    MissingAt,
    /// A port that is not a decimal number.
    #[error("port '{0}' is not a number")]
    BadPort(String),
    /// A port over 65535, or 0 where a real port is needed.
    #[error("port '{0}' is out of range (1..=65535; 0 only for a bind port)")]
    PortOutOfRange(String),
    /// A baud rate that is not a positive decimal number.
    #[error("baud rate '{0}' is not a positive number")]
    BadBaud(String),
    /// A host made only of digits, almost always a port without its `:`.
    #[error("host '{0}' is only digits; if it is a port write ':{0}'")]
    NumericHost(String),
    /// A host with characters no host name or address has.
    #[error("host '{0}' is not a host name or IP address")]
    BadHost(String),
    /// A remote host on a broadcast URL (libmavconn would ignore it and broadcast).
    #[error("broadcast URL takes only '@:port' on the remote side, not host '{0}'")]
    BroadcastRemoteHost(String),
    /// A path after a network URL.
    #[error("unexpected path '{0}' after the host part (only '/' before '?ids=' is allowed)")]
    UnexpectedPath(String),
    /// A host part in a serial URL.
    #[error("serial URL has host part '{0}'; write three slashes: serial:///dev/…")]
    SerialHost(String),
    /// A query where libmavconn would silently ignore it.
    #[error("query '{0}' must follow a '/' (e.g. udp://:14540@:14557/?ids=1,191); MAVROS would ignore it here")]
    MisplacedQuery(String),
    /// A query that is not `ids=sys,comp`.
    #[error("query '{0}' is not 'ids=sysid,compid'")]
    UnknownQuery(String),
    /// An id in `ids=` that is not 1..=255.
    #[error("id '{0}' in ids= is not a number in 1..=255")]
    BadId(String),
}

fn parse(url: &str) -> Result<ConnectionUrl, UrlProblem> {
    if url.is_empty() {
        return Err(UrlProblem::Empty);
    }
    if url.chars().any(char::is_whitespace) {
        return Err(UrlProblem::Whitespace);
    }
    let Some((scheme, rest)) = url.split_once("://") else {
        // libmavconn: "looks like file path" -> serial, no query handling.
        if !url.starts_with('/') {
            return Err(UrlProblem::NotAUrl);
        }
        if let Some((_, query)) = url.split_once('?') {
            return Err(UrlProblem::MisplacedQuery(query.to_owned()));
        }
        return Ok(ConnectionUrl { endpoint: parse_serial(url, false)?, ids: None });
    };
    let scheme = scheme.to_ascii_lowercase();
    // libmavconn: host = up to the first '/', lower-cased; then path up to '?', then query.
    let (host, path_and_query) = match rest.find('/') {
        Some(i) => rest.split_at(i),
        None => (rest, ""),
    };
    let host = host.to_ascii_lowercase();
    let (path, query) = match path_and_query.split_once('?') {
        Some((p, q)) => (p, Some(q)),
        None => (path_and_query, None),
    };
    let is_network = matches!(scheme.as_str(), "udp" | "udp-b" | "udp-pb" | "tcp" | "tcp-l");
    if is_network {
        if let Some((_, q)) = host.split_once('?') {
            return Err(UrlProblem::MisplacedQuery(q.to_owned()));
        }
        if !path.is_empty() && path != "/" {
            return Err(UrlProblem::UnexpectedPath(path.to_owned()));
        }
    }
    let endpoint = match scheme.as_str() {
        "udp" | "udp-b" | "udp-pb" => parse_udp(&host, scheme.as_str())?,
        "tcp" => Endpoint::TcpClient { server: parse_host(&host, DEFAULT_TCP_SERVER_HOST, DEFAULT_TCP_PORT, false)? },
        "tcp-l" => Endpoint::TcpServer { bind: parse_host(&host, DEFAULT_BIND_HOST, DEFAULT_TCP_PORT, true)? },
        "serial" | "serial-hwfc" => {
            if !host.is_empty() {
                return Err(UrlProblem::SerialHost(host));
            }
            parse_serial(path, scheme == "serial-hwfc")?
        }
        _ => return Err(UrlProblem::UnknownScheme(scheme)),
    };
    let ids = match query {
        Some(q) => Some(parse_ids(q)?),
        None => None,
    };
    Ok(ConnectionUrl { endpoint, ids })
}

/// `url_parse_udp`: split at the first `@`, bind side then remote side.
fn parse_udp(hosts: &str, scheme: &str) -> Result<Endpoint, UrlProblem> {
    let (bind_pair, remote_pair) = hosts.split_once('@').ok_or(UrlProblem::MissingAt)?;
    let bind = parse_host(bind_pair, DEFAULT_BIND_HOST, DEFAULT_UDP_BIND_PORT, true)?;
    let remote = parse_host(remote_pair, "", DEFAULT_UDP_REMOTE_PORT, false)?;
    Ok(match scheme {
        "udp" => Endpoint::Udp { bind, remote: (!remote.host.is_empty()).then_some(remote) },
        _ => {
            if !remote.host.is_empty() {
                return Err(UrlProblem::BroadcastRemoteHost(remote.host));
            }
            Endpoint::UdpBroadcast { bind, remote_port: remote.port, permanent: scheme == "udp-pb" }
        }
    })
}

/// `url_parse_serial`: `/dev/ttyACM0:57600`, split at the first `:` like a host and port.
fn parse_serial(path: &str, flow_control: bool) -> Result<Endpoint, UrlProblem> {
    let (device, baud) = match path.split_once(':') {
        None => (path, None),
        Some((device, baud)) => (device, Some(baud)),
    };
    let device = if device.is_empty() { DEFAULT_SERIAL_DEVICE } else { device };
    let baud = match baud {
        None => DEFAULT_SERIAL_BAUD,
        Some(b) => match parse_digits::<u32>(b) {
            Some(Some(n)) if n > 0 => n,
            _ => return Err(UrlProblem::BadBaud(b.to_owned())),
        },
    };
    Ok(Endpoint::Serial { path: device.to_owned(), baud, flow_control })
}

/// `url_parse_host`: `host`, `host:port`, `:port` or empty; the missing parts take the defaults.
/// `bind_side` allows port 0 (an ephemeral port).
fn parse_host(s: &str, def_host: &str, def_port: u16, bind_side: bool) -> Result<HostPort, UrlProblem> {
    // Extension: [v6addr] or [v6addr]:port.
    if let Some(inner) = s.strip_prefix('[') {
        let (addr, after) = inner.split_once(']').ok_or_else(|| UrlProblem::BadHost(s.to_owned()))?;
        if addr.parse::<Ipv6Addr>().is_err() {
            return Err(UrlProblem::BadHost(addr.to_owned()));
        }
        let port = match after {
            "" => def_port,
            _ => match after.strip_prefix(':') {
                Some(p) => parse_port(p, bind_side)?,
                None => return Err(UrlProblem::BadHost(s.to_owned())),
            },
        };
        return Ok(HostPort::new(addr, port));
    }
    let (host, port) = match s.split_once(':') {
        None => (s, def_port),
        Some((host, port)) => (host, parse_port(port, bind_side)?),
    };
    if host.is_empty() {
        return Ok(HostPort::new(def_host, port));
    }
    if host.bytes().all(|b| b.is_ascii_digit()) {
        return Err(UrlProblem::NumericHost(host.to_owned()));
    }
    let host_chars_ok = host.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'-' | b'_'));
    if !host_chars_ok || host.starts_with(['.', '-']) {
        return Err(UrlProblem::BadHost(host.to_owned()));
    }
    Ok(HostPort::new(host, port))
}

fn parse_port(p: &str, bind_side: bool) -> Result<u16, UrlProblem> {
    match parse_digits::<u16>(p) {
        None => Err(UrlProblem::BadPort(p.to_owned())),
        Some(None) => Err(UrlProblem::PortOutOfRange(p.to_owned())),
        Some(Some(0)) if !bind_side => Err(UrlProblem::PortOutOfRange(p.to_owned())),
        Some(Some(n)) => Ok(n),
    }
}

/// `None`: not all ASCII digits (or empty); `Some(None)`: digits but out of range.
fn parse_digits<T: FromStr>(s: &str) -> Option<Option<T>> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(s.parse().ok())
}

/// `url_parse_query`: `ids=sysid,compid`.
fn parse_ids(query: &str) -> Result<LinkIds, UrlProblem> {
    let unknown = || UrlProblem::UnknownQuery(query.to_owned());
    let ids = query.strip_prefix("ids=").ok_or_else(unknown)?;
    let (sys, comp) = ids.split_once(',').ok_or_else(unknown)?;
    let id = |s: &str| match parse_digits::<u8>(s) {
        Some(Some(n)) if n > 0 => Ok(n),
        _ => Err(UrlProblem::BadId(s.to_owned())),
    };
    Ok(LinkIds { system: id(sys)?, component: id(comp)? })
}

fn is_loopback_host(host: &str) -> bool {
    if host == "localhost" {
        return true;
    }
    if let Ok(v4) = host.parse::<Ipv4Addr>() {
        return v4.is_loopback();
    }
    host.parse::<Ipv6Addr>().is_ok_and(|v6| v6.is_loopback())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(url: &str) -> ConnectionUrl {
        match ConnectionUrl::parse(url) {
            Ok(u) => u,
            Err(e) => panic!("{url} should parse: {e}"),
        }
    }

    fn problem(url: &str) -> UrlProblem {
        match ConnectionUrl::parse(url) {
            Ok(u) => panic!("{url} should fail, parsed as {u:?}"),
            Err(e) => {
                assert_eq!(e.url, url);
                e.problem
            }
        }
    }

    fn hp(host: &str, port: u16) -> HostPort {
        HostPort::new(host, port)
    }

    fn udp(bind: HostPort, remote: Option<HostPort>) -> Endpoint {
        Endpoint::Udp { bind, remote }
    }

    #[test]
    fn udp_forms_and_defaults() {
        // MAVROS px4.launch default fcu_url.
        assert_eq!(ok("udp://:14540@localhost:14557").endpoint, udp(hp("0.0.0.0", 14540), Some(hp("localhost", 14557))));
        // MAVROS README: gcs_url:=udp://@ — everything defaulted, remote learnt.
        assert_eq!(ok("udp://@").endpoint, udp(hp("0.0.0.0", 14555), None));
        // The comment in url_parse_udp.
        assert_eq!(ok("udp://0.0.0.0:14555@:14550").endpoint, udp(hp("0.0.0.0", 14555), None));
        assert_eq!(ok("udp://:14550@").endpoint, udp(hp("0.0.0.0", 14550), None));
        assert_eq!(ok("udp://@127.0.0.1:14551").endpoint, udp(hp("0.0.0.0", 14555), Some(hp("127.0.0.1", 14551))));
        // Remote host without port takes 14550; bind host without port takes 14555.
        assert_eq!(ok("udp://127.0.0.1@Localhost").endpoint, udp(hp("127.0.0.1", 14555), Some(hp("localhost", 14550))));
        assert_eq!(ok("UDP://[::1]:0@[::1]:14557/").endpoint, udp(hp("::1", 0), Some(hp("::1", 14557))));
    }

    #[test]
    fn broadcast_forms() {
        assert_eq!(ok("udp-b://:14555@:14550").endpoint, Endpoint::UdpBroadcast { bind: hp("0.0.0.0", 14555), remote_port: 14550, permanent: false });
        assert_eq!(ok("udp-pb://@").endpoint, Endpoint::UdpBroadcast { bind: hp("0.0.0.0", 14555), remote_port: 14550, permanent: true });
        assert_eq!(problem("udp-b://:14555@10.0.0.1:14550"), UrlProblem::BroadcastRemoteHost("10.0.0.1".into()));
    }

    #[test]
    fn tcp_forms() {
        // MAVROS README: fcu_url:=tcp://localhost
        assert_eq!(ok("tcp://localhost").endpoint, Endpoint::TcpClient { server: hp("localhost", 5760) });
        assert_eq!(ok("tcp://").endpoint, Endpoint::TcpClient { server: hp("localhost", 5760) });
        assert_eq!(ok("tcp://127.0.0.1:5762").endpoint, Endpoint::TcpClient { server: hp("127.0.0.1", 5762) });
        assert_eq!(ok("tcp-l://:5760").endpoint, Endpoint::TcpServer { bind: hp("0.0.0.0", 5760) });
        assert_eq!(ok("tcp-l://").endpoint, Endpoint::TcpServer { bind: hp("0.0.0.0", 5760) });
        assert_eq!(ok("tcp-l://127.0.0.1:0").endpoint, Endpoint::TcpServer { bind: hp("127.0.0.1", 0) });
    }

    #[test]
    fn serial_forms() {
        let serial = |path: &str, baud, flow_control| Endpoint::Serial { path: path.into(), baud, flow_control };
        assert_eq!(ok("serial:///dev/ttyUSB0:921600").endpoint, serial("/dev/ttyUSB0", 921600, false));
        assert_eq!(ok("serial:///dev/ttyUSB0").endpoint, serial("/dev/ttyUSB0", 57600, false));
        assert_eq!(ok("serial://").endpoint, serial("/dev/ttyACM0", 57600, false));
        assert_eq!(ok("serial-hwfc:///dev/ttyTHS1:115200").endpoint, serial("/dev/ttyTHS1", 115200, true));
        // Bare path: case kept, default baud.
        assert_eq!(ok("/dev/ttyACM0:57600").endpoint, serial("/dev/ttyACM0", 57600, false));
        assert_eq!(ok("/dev/ttyAMA0").endpoint, serial("/dev/ttyAMA0", 57600, false));
        assert_eq!(problem("/dev/ttyACM0:fast"), UrlProblem::BadBaud("fast".into()));
        assert_eq!(problem("/dev/ttyACM0:0"), UrlProblem::BadBaud("0".into()));
        assert_eq!(problem("serial://dev/ttyUSB0"), UrlProblem::SerialHost("dev".into()));
    }

    #[test]
    fn ids_query() {
        let u = ok("udp://:14540@localhost:14557/?ids=1,191");
        assert_eq!(u.ids, Some(LinkIds { system: 1, component: 191 }));
        assert_eq!(u.endpoint, udp(hp("0.0.0.0", 14540), Some(hp("localhost", 14557))));
        let u = ok("serial:///dev/ttyUSB0:921600?ids=2,240");
        assert_eq!(u.ids, Some(LinkIds { system: 2, component: 240 }));
        assert_eq!(ok("tcp://localhost/?ids=255,1").ids, Some(LinkIds { system: 255, component: 1 }));
        assert_eq!(ok("tcp://localhost").ids, None);
        // Without the '/', libmavconn would ignore the ids: refused.
        assert_eq!(problem("udp://:14540@:14557?ids=1,191"), UrlProblem::MisplacedQuery("ids=1,191".into()));
        assert_eq!(problem("/dev/ttyACM0:57600?ids=1,2"), UrlProblem::MisplacedQuery("ids=1,2".into()));
        assert_eq!(problem("tcp://localhost/?ids=1"), UrlProblem::UnknownQuery("ids=1".into()));
        assert_eq!(problem("tcp://localhost/?foo=1"), UrlProblem::UnknownQuery("foo=1".into()));
        assert_eq!(problem("tcp://localhost/?ids=256,1"), UrlProblem::BadId("256".into()));
        assert_eq!(problem("tcp://localhost/?ids=1,0"), UrlProblem::BadId("0".into()));
        assert_eq!(problem("tcp://localhost/?ids=a,1"), UrlProblem::BadId("a".into()));
    }

    #[test]
    fn bad_input() {
        assert_eq!(problem(""), UrlProblem::Empty);
        assert_eq!(problem("udp:// :14540@"), UrlProblem::Whitespace);
        assert_eq!(problem("http://localhost"), UrlProblem::UnknownScheme("http".into()));
        assert_eq!(problem("localhost:14550"), UrlProblem::NotAUrl);
        assert_eq!(problem("udp://:14540"), UrlProblem::MissingAt);
        assert_eq!(problem("udp://:abc@"), UrlProblem::BadPort("abc".into()));
        assert_eq!(problem("udp://:14540@host:"), UrlProblem::BadPort("".into()));
        assert_eq!(problem("udp://:14540@host:+5"), UrlProblem::BadPort("+5".into()));
        assert_eq!(problem("udp://:14557x@"), UrlProblem::BadPort("14557x".into()));
        assert_eq!(problem("tcp://host:70000"), UrlProblem::PortOutOfRange("70000".into()));
        assert_eq!(problem("tcp://host:0"), UrlProblem::PortOutOfRange("0".into()));
        assert_eq!(problem("udp://@host:0"), UrlProblem::PortOutOfRange("0".into()));
        // libmavconn would take "14555" as a host name here.
        assert_eq!(problem("udp://127.0.0.1:14551@14555"), UrlProblem::NumericHost("14555".into()));
        assert_eq!(problem("udp://a@b@c"), UrlProblem::BadHost("b@c".into()));
        assert_eq!(problem("tcp://[::1"), UrlProblem::BadHost("[::1".into()));
        assert_eq!(problem("tcp://[nope]:5760"), UrlProblem::BadHost("nope".into()));
        assert_eq!(problem("tcp://localhost/x"), UrlProblem::UnexpectedPath("/x".into()));
        // The message names the URL and the problem.
        let e = ConnectionUrl::parse("udp://:abc@").err().map(|e| e.to_string());
        assert_eq!(e.as_deref(), Some("udp://:abc@: port 'abc' is not a number"));
    }

    #[test]
    fn loopback_only() {
        assert!(ok("udp://127.0.0.1:14540@localhost:14557").is_loopback_only());
        assert!(ok("udp://127.0.0.1:0@").is_loopback_only());
        assert!(ok("udp://[::1]:0@[::1]:1").is_loopback_only());
        assert!(ok("tcp://localhost").is_loopback_only());
        assert!(ok("tcp-l://127.0.0.2:5760").is_loopback_only());
        assert!(!ok("udp://:14540@localhost:14557").is_loopback_only());
        assert!(!ok("udp://127.0.0.1:14540@10.0.0.2:14557").is_loopback_only());
        assert!(!ok("udp-b://127.0.0.1@").is_loopback_only());
        assert!(!ok("tcp://example.com").is_loopback_only());
        assert!(!ok("tcp-l://:5760").is_loopback_only());
        assert!(!ok("/dev/ttyACM0").is_loopback_only());
    }

    #[test]
    fn display_round_trips() {
        for url in [
            "udp://:14540@localhost:14557",
            "udp://@",
            "udp://[::1]:0@/?ids=1,191",
            "udp-b://@:14551",
            "udp-pb://127.0.0.1@",
            "tcp://localhost/?ids=3,4",
            "tcp-l://:5760",
            "serial:///dev/ttyUSB0:921600?ids=1,2",
            "serial-hwfc:///dev/ttyS1",
            "/dev/ttyACM0",
        ] {
            let parsed = ok(url);
            let canonical = parsed.to_string();
            assert_eq!(ok(&canonical), parsed, "{url} -> {canonical}");
        }
        assert_eq!(ok("udp://:14540@localhost:14557").to_string(), "udp://0.0.0.0:14540@localhost:14557");
    }
}
