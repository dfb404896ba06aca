//! The MAVLink link to the FCU (and the one to a ground station): a transport opened from a
//! connection URL ([`crate::url`]), frames cut out of it with `mavlink_wire`'s scanners, MAVLink
//! version policy, signing, sequence numbers and counters. The only module with sockets in it.
//!
//! | transport | behaviour |
//! |---|---|
//! | `udp://bind@remote` | non-blocking socket; each datagram decoded on its own; sends to the given remote until a valid frame comes from another address, then to whoever sent the latest valid frame, as libmavconn (PX4 SITL answers from another port than the one it listens on) |
//! | `udp-b://`, `udp-pb://` | as UDP, sending to 255.255.255.255:port until a peer is heard (`udp-pb`: always) |
//! | `tcp://host:port` | client; reconnects every [`RECONNECT_EVERY`] after a failure or a close |
//! | `tcp-l://bind:port` | server; any number of clients, each with its own stream scanner; sends to all |
//! | `serial://dev:baud`, bare `/dev/...:baud` | raw 8N1 at the baud rate (RTS/CTS with `serial-hwfc`); a device that fails (a USB adapter unplugged, a pty whose other end closed) is closed and opened again by its path every [`RECONNECT_EVERY`] until it is back |
//!
//! Streams (TCP, serial) are scanned with [`StreamScanner`], which skips a bogus start byte as
//! soon as a complete valid frame follows it. Nothing here blocks: [`Link::recv`] takes what has
//! arrived and returns.
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, MavResult};
use mavlink::{MavHeader, MavlinkVersion};
use mavlink_wire::frame::{decode_datagram, encode_command_ack, encode_message, frame_payload, Decoded, EncodeError, RawFrame, StreamScanner};
use mavlink_wire::modes::VersionPolicy;
use mavlink_wire::ratelimit::Limited;
use mavlink_wire::signing::{timestamp_now, Reject, Signer};

use crate::url::{Endpoint, HostPort};

/// The largest UDP payload.
const MAX_DATAGRAM: usize = 65_536;
/// Reads per [`Link::recv`] at most, so one flood cannot starve the node's loop.
const MAX_READS_PER_RECV: usize = 1000;
/// How long to wait after a failed or closed TCP client connection, or a lost serial device,
/// before trying again.
pub const RECONNECT_EVERY: Duration = Duration::from_secs(1);
/// Connect timeout of the TCP client.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);
/// Clients a TCP server keeps at most.
const MAX_TCP_CLIENTS: usize = 8;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("cannot resolve {0}: {1}")]
    Resolve(String, String),
    #[error("cannot bind {0}: {1}")]
    Bind(String, std::io::Error),
    #[error("cannot open serial device {0}: {1}")]
    Serial(String, String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Datagrams (UDP) or reads (streams).
    pub rx_reads: u64,
    pub rx_bytes: u64,
    /// CRC-valid frames (before signature checks).
    pub rx_frames: u64,
    pub rx_v1_frames: u64,
    pub rx_v2_frames: u64,
    /// Reads with at least one byte that was not part of a valid frame.
    pub bad_reads: u64,
    /// Bytes that were not part of a valid frame.
    pub bad_bytes: u64,
    /// Frames dropped by signing: unsigned, bad signature, replayed timestamp.
    pub rejected_unsigned: u64,
    pub rejected_bad_signature: u64,
    pub rejected_replay: u64,
    pub tx_frames: u64,
    pub tx_bytes: u64,
    /// Frames not sent: nobody to send to yet (UDP without remote, TCP not connected).
    pub tx_no_peer: u64,
    /// Messages not sent because MAVLink 1 cannot carry them (id > 255) or sign them.
    pub tx_not_encodable: u64,
    pub tx_errors: u64,
    /// TCP connections made / accepted and lost; serial devices opened again and lost.
    pub connects: u64,
    pub disconnects: u64,
}

enum Transport {
    Udp { sock: UdpSocket, remote: Option<SocketAddr>, learn: bool, broadcast: Option<(SocketAddr, bool)> },
    TcpClient { server: Vec<SocketAddr>, stream: Option<(TcpStream, StreamScanner)>, next_try: Instant },
    TcpServer { listener: TcpListener, clients: Vec<(TcpStream, SocketAddr, StreamScanner)> },
    Serial { device: SerialDevice, port: Option<(std::fs::File, StreamScanner)>, next_try: Instant },
}

/// What a serial link opens, and opens again after a loss.
struct SerialDevice {
    path: String,
    baud: u32,
    flow_control: bool,
}

#[derive(Debug, Default)]
struct Logs {
    bad: Limited,
    signing: Limited,
    io: Limited,
    tx: Limited,
}

/// One MAVLink link.
pub struct Link {
    name: String,
    transport: Transport,
    policy: VersionPolicy,
    heard_v2: bool,
    seq: u8,
    signer: Option<Signer>,
    counters: LinkCounters,
    buf: Vec<u8>,
    logs: Logs,
    backlog: bool,
}

fn resolve(hp: &HostPort) -> Result<Vec<SocketAddr>, LinkError> {
    let addrs: Vec<SocketAddr> = (hp.host.as_str(), hp.port).to_socket_addrs().map_err(|e| LinkError::Resolve(hp.to_string(), e.to_string()))?.collect();
    if addrs.is_empty() {
        return Err(LinkError::Resolve(hp.to_string(), "no address".into()));
    }
    // Prefer IPv4 (what libmavconn resolves and what autopilots listen on).
    let mut v4: Vec<SocketAddr> = addrs.iter().copied().filter(SocketAddr::is_ipv4).collect();
    v4.extend(addrs.iter().copied().filter(SocketAddr::is_ipv6));
    Ok(v4)
}

impl Link {
    /// Open `endpoint`; `name` (e.g. "fcu", "gcs") prefixes its log lines.
    pub fn open(name: &str, endpoint: &Endpoint, policy: VersionPolicy) -> Result<Link, LinkError> {
        let transport = match endpoint {
            Endpoint::Udp { bind, remote } => {
                let b = resolve(bind)?[0];
                let sock = UdpSocket::bind(b).map_err(|e| LinkError::Bind(bind.to_string(), e))?;
                sock.set_nonblocking(true)?;
                let remote = match remote {
                    Some(r) => Some(resolve(r)?[0]),
                    None => None,
                };
                Transport::Udp { sock, learn: true, remote, broadcast: None }
            }
            Endpoint::UdpBroadcast { bind, remote_port, permanent } => {
                let b = resolve(bind)?[0];
                let sock = UdpSocket::bind(b).map_err(|e| LinkError::Bind(bind.to_string(), e))?;
                sock.set_nonblocking(true)?;
                sock.set_broadcast(true)?;
                let to = SocketAddr::from(([255, 255, 255, 255], *remote_port));
                Transport::Udp { sock, remote: None, learn: !permanent, broadcast: Some((to, *permanent)) }
            }
            Endpoint::TcpClient { server } => Transport::TcpClient { server: resolve(server)?, stream: None, next_try: Instant::now() },
            Endpoint::TcpServer { bind } => {
                let b = resolve(bind)?[0];
                let listener = TcpListener::bind(b).map_err(|e| LinkError::Bind(bind.to_string(), e))?;
                listener.set_nonblocking(true)?;
                Transport::TcpServer { listener, clients: Vec::new() }
            }
            Endpoint::Serial { path, baud, flow_control } => {
                // At start a missing device is an error (a mistyped path fails at once); later
                // losses are reopened.
                let file = serial::open(path, *baud, *flow_control).map_err(|e| LinkError::Serial(path.clone(), e))?;
                let device = SerialDevice { path: path.clone(), baud: *baud, flow_control: *flow_control };
                Transport::Serial { device, port: Some((file, StreamScanner::new())), next_try: Instant::now() }
            }
        };
        Ok(Link {
            name: name.to_owned(),
            transport,
            policy,
            heard_v2: false,
            seq: 0,
            signer: None,
            counters: LinkCounters::default(),
            buf: vec![0; MAX_DATAGRAM],
            logs: Logs::default(),
            backlog: false,
        })
    }

    /// Sign everything sent and require valid signatures on everything received.
    pub fn set_signer(&mut self, signer: Signer) {
        self.signer = Some(signer);
    }

    pub fn signing(&self) -> bool {
        self.signer.is_some()
    }

    /// The local address of a UDP link or TCP server (tests bind port 0).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp { sock, .. } => sock.local_addr().ok(),
            Transport::TcpServer { listener, .. } => listener.local_addr().ok(),
            _ => None,
        }
    }

    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    pub fn heard_v2(&self) -> bool {
        self.heard_v2
    }

    /// The version the next frame goes out in (signing needs MAVLink 2).
    pub fn tx_version(&self) -> MavlinkVersion {
        if self.signer.is_some() || self.policy.sends_v2(self.heard_v2) {
            MavlinkVersion::V2
        } else {
            MavlinkVersion::V1
        }
    }

    /// The descriptors to wait on for [`Link::recv`]: the socket, the TCP listener and its
    /// clients, the serial port (none while a TCP client is not connected or a serial device is
    /// lost).
    pub fn fds(&self) -> Vec<RawFd> {
        match &self.transport {
            Transport::Udp { sock, .. } => vec![sock.as_raw_fd()],
            Transport::TcpClient { stream, .. } => stream.iter().map(|(s, _)| s.as_raw_fd()).collect(),
            Transport::TcpServer { listener, clients } => std::iter::once(listener.as_raw_fd()).chain(clients.iter().map(|(s, _, _)| s.as_raw_fd())).collect(),
            Transport::Serial { port, .. } => port.iter().map(|(f, _)| f.as_raw_fd()).collect(),
        }
    }

    /// True when the last [`Link::recv`] stopped at its read limit with data perhaps left.
    pub fn backlog(&self) -> bool {
        self.backlog
    }

    /// Every valid (and, with signing, correctly signed) frame that has arrived. Never blocks.
    pub fn recv(&mut self) -> Vec<RawFrame> {
        let mut decoded: Vec<(Decoded, Option<SocketAddr>)> = Vec::new();
        self.backlog = true;
        for _ in 0..MAX_READS_PER_RECV {
            match self.read_once() {
                Some(d) => decoded.push(d),
                None => {
                    self.backlog = false;
                    break;
                }
            }
        }
        let mut out = Vec::new();
        let mut learnt = None;
        for (d, from) in decoded {
            if d.bad_bytes > 0 {
                self.counters.bad_reads += 1;
                self.counters.bad_bytes += d.bad_bytes as u64;
                if let Some(k) = self.logs.bad.ready() {
                    log::warn!(
                        "{}: {} bytes were not valid MAVLink (garbage, bad CRC, truncated or unknown message; {k} more such reads since the last warning)",
                        self.name,
                        d.bad_bytes
                    );
                }
            }
            for f in d.frames {
                self.counters.rx_frames += 1;
                match f.version {
                    MavlinkVersion::V1 => self.counters.rx_v1_frames += 1,
                    MavlinkVersion::V2 => self.counters.rx_v2_frames += 1,
                }
                if let Some(s) = &mut self.signer {
                    if let Err(r) = s.verify(f.signed_part(), f.signature(), f.header.system_id as u8, f.header.component_id, timestamp_now()) {
                        match r {
                            Reject::Unsigned => self.counters.rejected_unsigned += 1,
                            Reject::BadSignature => self.counters.rejected_bad_signature += 1,
                            Reject::Replay => self.counters.rejected_replay += 1,
                        }
                        if let Some(k) = self.logs.signing.ready() {
                            log::warn!(
                                "{}: dropped a frame (message {} from {}/{}): {r:?} ({k} more since the last warning)",
                                self.name,
                                f.msg_id,
                                f.header.system_id,
                                f.header.component_id
                            );
                        }
                        continue;
                    }
                }
                if f.version == MavlinkVersion::V2 {
                    self.heard_v2 = true;
                }
                learnt = from.or(learnt);
                out.push(f);
            }
        }
        // Only a frame that passed every check may redirect the link.
        if let (Some(from), Transport::Udp { remote, learn: true, .. }) = (learnt, &mut self.transport) {
            if *remote != Some(from) {
                log::info!("{}: talking to {from}", self.name);
                *remote = Some(from);
            }
        }
        out
    }

    /// One read: what it decoded and (UDP) where from. `None` when nothing more is waiting.
    fn read_once(&mut self) -> Option<(Decoded, Option<SocketAddr>)> {
        let name = &self.name;
        match &mut self.transport {
            Transport::Udp { sock, .. } => loop {
                match sock.recv_from(&mut self.buf) {
                    Ok((n, from)) => {
                        self.counters.rx_reads += 1;
                        self.counters.rx_bytes += n as u64;
                        return Some((decode_datagram(&self.buf[..n]), Some(from)));
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => return None,
                    // ICMP port unreachable for an earlier send: the peer is not (yet) there.
                    Err(e) if matches!(e.kind(), ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset | ErrorKind::Interrupted) => continue,
                    Err(e) => {
                        if let Some(k) = self.logs.io.ready() {
                            log::warn!("{name}: receive failed: {e} ({k} more)");
                        }
                        return None;
                    }
                }
            },
            Transport::TcpClient { server, stream, next_try } => {
                if stream.is_none() {
                    if Instant::now() < *next_try {
                        return None;
                    }
                    *next_try = Instant::now() + RECONNECT_EVERY;
                    let s = server.iter().find_map(|a| TcpStream::connect_timeout(a, CONNECT_TIMEOUT).ok());
                    match s {
                        Some(s) if s.set_nonblocking(true).is_ok() => {
                            let _ = s.set_nodelay(true);
                            log::info!("{name}: connected to {}", server[0]);
                            self.counters.connects += 1;
                            *stream = Some((s, StreamScanner::new()));
                        }
                        _ => {
                            if let Some(k) = self.logs.io.ready() {
                                log::warn!("{name}: cannot connect to {} (retrying every {:?}; {k} more)", server[0], RECONNECT_EVERY);
                            }
                            return None;
                        }
                    }
                }
                let (s, scanner) = stream.as_mut()?;
                match read_stream(s, &mut self.buf, scanner, &mut self.counters) {
                    StreamRead::Data(d) => Some((d, None)),
                    StreamRead::Idle => None,
                    StreamRead::Closed => {
                        log::warn!("{name}: connection closed by {}", server[0]);
                        self.counters.disconnects += 1;
                        *stream = None;
                        None
                    }
                    StreamRead::Failed(e) => {
                        log::warn!("{name}: connection to {} lost: {e}", server[0]);
                        self.counters.disconnects += 1;
                        *stream = None;
                        None
                    }
                }
            }
            Transport::TcpServer { listener, clients } => {
                while let Ok((s, addr)) = listener.accept() {
                    if clients.len() >= MAX_TCP_CLIENTS || s.set_nonblocking(true).is_err() {
                        log::warn!("{name}: refused client {addr} (at most {MAX_TCP_CLIENTS})");
                        continue;
                    }
                    let _ = s.set_nodelay(true);
                    log::info!("{name}: client {addr} connected");
                    self.counters.connects += 1;
                    clients.push((s, addr, StreamScanner::new()));
                }
                let mut i = 0;
                while i < clients.len() {
                    let (s, addr, scanner) = &mut clients[i];
                    let lost = match read_stream(s, &mut self.buf, scanner, &mut self.counters) {
                        StreamRead::Data(d) => return Some((d, None)),
                        StreamRead::Idle => None,
                        StreamRead::Closed => Some("disconnected".to_owned()),
                        StreamRead::Failed(e) => Some(format!("lost: {e}")),
                    };
                    match lost {
                        Some(why) => {
                            log::info!("{name}: client {addr} {why}");
                            self.counters.disconnects += 1;
                            clients.remove(i);
                        }
                        None => i += 1,
                    }
                }
                None
            }
            Transport::Serial { device, port, next_try } => {
                if port.is_none() {
                    if Instant::now() < *next_try {
                        return None;
                    }
                    *next_try = Instant::now() + RECONNECT_EVERY;
                    match serial::open(&device.path, device.baud, device.flow_control) {
                        Ok(f) => {
                            log::info!("{name}: serial device {} open again", device.path);
                            self.counters.connects += 1;
                            *port = Some((f, StreamScanner::new()));
                        }
                        Err(e) => {
                            if let Some(k) = self.logs.io.ready() {
                                log::warn!("{name}: cannot open serial device {}: {e} (retrying every {:?}; {k} more)", device.path, RECONNECT_EVERY);
                            }
                            return None;
                        }
                    }
                }
                let (file, scanner) = port.as_mut()?;
                // A tty opened with VMIN = 0 reads 0 bytes when nothing is waiting, and also when
                // it was hung up (a USB adapter unplugged): poll tells the two apart.
                match read_stream(file, &mut self.buf, scanner, &mut self.counters) {
                    StreamRead::Data(d) => Some((d, None)),
                    StreamRead::Idle => None,
                    StreamRead::Closed => {
                        if serial::hung_up(file) {
                            serial_lost(name, device, port, next_try, &mut self.counters, "hung up");
                        }
                        None
                    }
                    StreamRead::Failed(e) => {
                        serial_lost(name, device, port, next_try, &mut self.counters, &format!("read failed: {e}"));
                        None
                    }
                }
            }
        }
    }

    /// Send raw frame bytes as they are (forwarding between FCU and GCS). Returns whether they
    /// went to at least one peer.
    pub fn send_raw(&mut self, bytes: &[u8]) -> bool {
        let name = &self.name;
        let ok = match &mut self.transport {
            Transport::Udp { sock, remote, broadcast, .. } => {
                let to = match (*remote, *broadcast) {
                    (_, Some((b, true))) => Some(b),
                    (Some(r), _) => Some(r),
                    (None, Some((b, false))) => Some(b),
                    (None, None) => None,
                };
                match to {
                    None => {
                        self.counters.tx_no_peer += 1;
                        return false;
                    }
                    Some(to) => match sock.send_to(bytes, to) {
                        Ok(_) => true,
                        Err(e) => {
                            if let Some(k) = self.logs.tx.ready() {
                                log::warn!("{name}: send to {to} failed: {e} ({k} more)");
                            }
                            false
                        }
                    },
                }
            }
            Transport::TcpClient { stream, server, .. } => match stream {
                None => {
                    self.counters.tx_no_peer += 1;
                    return false;
                }
                Some((s, _)) => match s.write_all(bytes) {
                    Ok(()) => true,
                    Err(e) => {
                        log::warn!("{name}: connection to {} lost on send: {e}", server[0]);
                        self.counters.disconnects += 1;
                        *stream = None;
                        false
                    }
                },
            },
            Transport::TcpServer { clients, .. } => {
                if clients.is_empty() {
                    self.counters.tx_no_peer += 1;
                    return false;
                }
                let before = clients.len();
                clients.retain_mut(|(s, _, _)| s.write_all(bytes).is_ok());
                self.counters.disconnects += (before - clients.len()) as u64;
                !clients.is_empty()
            }
            Transport::Serial { device, port, next_try } => match port {
                None => {
                    self.counters.tx_no_peer += 1;
                    return false;
                }
                Some((file, _)) => match file.write_all(bytes) {
                    Ok(()) => true,
                    // output buffer full (a slow link, or flow control holding it): drop this frame
                    Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                        if let Some(k) = self.logs.tx.ready() {
                            log::warn!("{name}: serial write failed: {e} ({k} more)");
                        }
                        false
                    }
                    Err(e) => {
                        serial_lost(name, device, port, next_try, &mut self.counters, &format!("write failed: {e}"));
                        false
                    }
                },
            },
        };
        if ok {
            self.counters.tx_frames += 1;
            self.counters.tx_bytes += bytes.len() as u64;
        } else {
            self.counters.tx_errors += 1;
        }
        ok
    }

    fn next_header(&mut self, system_id: u8, component_id: u8) -> MavHeader {
        let h = MavHeader { system_id: system_id as u32, component_id, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        h
    }

    fn send_encoded(&mut self, r: Result<Vec<u8>, EncodeError>) -> bool {
        match r {
            Ok(b) => self.send_raw(&b),
            Err(e) => {
                self.counters.tx_not_encodable += 1;
                if let Some(k) = self.logs.tx.ready() {
                    log::debug!("{}: {e} ({k} more)", self.name);
                }
                false
            }
        }
    }

    /// Send a message of the dialect from (`system_id`, `component_id`).
    pub fn send(&mut self, system_id: u8, component_id: u8, msg: &MavMessage) -> bool {
        let v = self.tx_version();
        let h = self.next_header(system_id, component_id);
        let signer = self.signer.as_mut().map(|s| (s, timestamp_now()));
        let r = encode_message(v, h, msg, signer);
        self.send_encoded(r)
    }

    /// Send a payload framed by hand (messages the crate cannot encode, e.g. a COMMAND_LONG with
    /// a command id its enum lacks).
    pub fn send_payload(&mut self, system_id: u8, component_id: u8, msg_id: u32, payload: &[u8], crc_extra: u8) -> bool {
        let v = self.tx_version();
        let h = self.next_header(system_id, component_id);
        let signer = self.signer.as_mut().map(|s| (s, timestamp_now()));
        let r = frame_payload(v, h, msg_id, payload, crc_extra, signer);
        self.send_encoded(r)
    }

    /// A COMMAND_ACK with any command id.
    pub fn send_command_ack(&mut self, system_id: u8, component_id: u8, command: u16, result: MavResult) -> bool {
        let v = self.tx_version();
        let h = self.next_header(system_id, component_id);
        let signer = self.signer.as_mut().map(|s| (s, timestamp_now()));
        let r = encode_command_ack(v, h, command, result, signer);
        self.send_encoded(r)
    }
}

/// A serial device that failed: closed, to be opened again by its path after [`RECONNECT_EVERY`].
fn serial_lost(name: &str, device: &SerialDevice, port: &mut Option<(std::fs::File, StreamScanner)>, next_try: &mut Instant, c: &mut LinkCounters, why: &str) {
    log::warn!("{name}: serial device {} lost ({why}); opening it again every {:?}", device.path, RECONNECT_EVERY);
    c.disconnects += 1;
    *port = None;
    *next_try = Instant::now() + RECONNECT_EVERY;
}

enum StreamRead {
    Data(Decoded),
    /// Nothing waiting.
    Idle,
    /// End of stream (a TCP peer closed).
    Closed,
    Failed(std::io::Error),
}

/// One read of a TCP or serial stream through its scanner.
fn read_stream(r: &mut impl Read, buf: &mut [u8], scanner: &mut StreamScanner, c: &mut LinkCounters) -> StreamRead {
    match r.read(buf) {
        Ok(0) => StreamRead::Closed,
        Ok(n) => {
            c.rx_reads += 1;
            c.rx_bytes += n as u64;
            StreamRead::Data(scanner.push(&buf[..n]))
        }
        Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => StreamRead::Idle,
        Err(e) => StreamRead::Failed(e),
    }
}

/// Serial ports: raw 8N1 through termios.
mod serial {
    use std::fs::{File, OpenOptions};
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::OpenOptionsExt;

    fn speed(baud: u32) -> Option<libc::speed_t> {
        Some(match baud {
            1200 => libc::B1200,
            2400 => libc::B2400,
            4800 => libc::B4800,
            9600 => libc::B9600,
            19200 => libc::B19200,
            38400 => libc::B38400,
            57600 => libc::B57600,
            115200 => libc::B115200,
            230400 => libc::B230400,
            460800 => libc::B460800,
            500000 => libc::B500000,
            576000 => libc::B576000,
            921600 => libc::B921600,
            1000000 => libc::B1000000,
            1500000 => libc::B1500000,
            2000000 => libc::B2000000,
            3000000 => libc::B3000000,
            4000000 => libc::B4000000,
            _ => return None,
        })
    }

    /// Whether the tty reports a hang-up or an error (POLLHUP / POLLERR), without waiting.
    pub fn hung_up(file: &File) -> bool {
        let mut p = libc::pollfd { fd: file.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        // SAFETY: one valid pollfd for an open descriptor, a zero timeout.
        let n = unsafe { libc::poll(&mut p, 1, 0) };
        n > 0 && p.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0
    }

    pub fn open(path: &str, baud: u32, flow_control: bool) -> Result<File, String> {
        let sp = speed(baud).ok_or_else(|| format!("baud rate {baud} is not one termios supports (e.g. 57600, 115200, 921600)"))?;
        let file = OpenOptions::new().read(true).write(true).custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK).open(path).map_err(|e| e.to_string())?;
        let fd = file.as_raw_fd();
        // SAFETY: `fd` is an open descriptor owned by `file`; `t` is a plain C struct that
        // tcgetattr fills before it is read.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(fd, &mut t) != 0 {
                return Err(format!("not a terminal device: {}", std::io::Error::last_os_error()));
            }
            libc::cfmakeraw(&mut t);
            libc::cfsetispeed(&mut t, sp);
            libc::cfsetospeed(&mut t, sp);
            t.c_cflag |= libc::CLOCAL | libc::CREAD;
            if flow_control {
                t.c_cflag |= libc::CRTSCTS;
            } else {
                t.c_cflag &= !libc::CRTSCTS;
            }
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
                return Err(format!("cannot configure {baud} baud: {}", std::io::Error::last_os_error()));
            }
        }
        Ok(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::url::ConnectionUrl;
    use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};
    use mavlink_wire::frame::parse_frame;
    use mavlink_wire::signing::SigningKey;
    use std::io::{Read, Write};
    use std::os::fd::FromRawFd;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA { custom_mode: 4, mavlink_version: 3, ..Default::default() })
    }

    fn frame(v: MavlinkVersion, m: &MavMessage) -> Vec<u8> {
        encode_message(v, MavHeader { system_id: 1, component_id: 1, sequence: 0 }, m, None).unwrap()
    }

    fn open(url: &str, policy: VersionPolicy) -> Link {
        Link::open("test", &ConnectionUrl::parse(url).unwrap().endpoint, policy).unwrap()
    }

    fn wait_frames(l: &mut Link, n: usize) -> Vec<RawFrame> {
        let end = Instant::now() + Duration::from_secs(3);
        let mut got = Vec::new();
        while got.len() < n && Instant::now() < end {
            got.extend(l.recv());
            std::thread::sleep(Duration::from_millis(2));
        }
        got
    }

    #[test]
    fn udp_learns_its_peer_and_follows_the_version_policy() {
        let mut l = open("udp://127.0.0.1:0@", VersionPolicy::Auto);
        let addr = l.local_addr().unwrap();
        assert!(!l.send(1, 191, &heartbeat()), "nobody to send to yet");
        assert_eq!(l.counters().tx_no_peer, 1);
        let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
        peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut d = vec![0xFD, 0x20, 0x00]; // a bogus start, then a valid MAVLink 1 frame
        d.extend(frame(MavlinkVersion::V1, &heartbeat()));
        peer.send_to(&d, addr).unwrap();
        let f = wait_frames(&mut l, 1);
        assert_eq!(f.len(), 1);
        assert_eq!(l.counters().bad_bytes, 3);
        assert_eq!(l.tx_version(), MavlinkVersion::V1, "only MAVLink 1 heard");
        assert!(l.send(1, 191, &heartbeat()));
        let mut buf = [0u8; 300];
        let (n, _) = peer.recv_from(&mut buf).unwrap();
        assert_eq!(buf[0], 0xFE);
        assert_eq!(buf[3..5], [1, 191], "own ids");
        peer.send_to(&frame(MavlinkVersion::V2, &heartbeat()), addr).unwrap();
        wait_frames(&mut l, 1);
        assert_eq!(l.tx_version(), MavlinkVersion::V2);
        assert!(l.send_command_ack(1, 191, 11, mavlink::dialects::ardupilotmega::MavResult::MAV_RESULT_ACCEPTED));
        let (n2, _) = peer.recv_from(&mut buf).unwrap();
        let d = decode_datagram(&buf[..n2]);
        assert_eq!(mavlink_wire::frame::parse_command_ack(&d.frames[0]), Some((11, 0)));
        assert_eq!(d.frames[0].header.sequence, 2, "one sequence per link, counting every frame built (the first had nobody to go to)");
        assert!(n > 0);
    }

    #[test]
    fn signing_rejects_unsigned_and_foreign_keys() {
        let key = SigningKey([3; 32]);
        let mut l = open("udp://127.0.0.1:0@", VersionPolicy::Auto);
        l.set_signer(Signer::new(key.clone(), 1));
        assert_eq!(l.tx_version(), MavlinkVersion::V2, "signing needs MAVLink 2");
        let addr = l.local_addr().unwrap();
        let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let mut good = Signer::new(key, 0);
        let mut bad = Signer::new(SigningKey([4; 32]), 0);
        peer.send_to(&frame(MavlinkVersion::V2, &heartbeat()), addr).unwrap();
        peer.send_to(&encode_message(MavlinkVersion::V2, h, &heartbeat(), Some((&mut bad, timestamp_now()))).unwrap(), addr).unwrap();
        let signed = encode_message(MavlinkVersion::V2, h, &heartbeat(), Some((&mut good, timestamp_now()))).unwrap();
        peer.send_to(&signed, addr).unwrap();
        peer.send_to(&signed, addr).unwrap(); // replayed
        let f = wait_frames(&mut l, 1);
        std::thread::sleep(Duration::from_millis(50));
        let f: Vec<_> = f.into_iter().chain(l.recv()).collect();
        assert_eq!(f.len(), 1, "only the correctly signed frame, once");
        assert!(f[0].signed());
        let c = l.counters();
        assert_eq!((c.rejected_unsigned, c.rejected_bad_signature, c.rejected_replay), (1, 1, 1));
        // what it sends is signed and verifies with the key
        l.send(1, 191, &heartbeat());
        let mut buf = [0u8; 300];
        peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let (n, _) = peer.recv_from(&mut buf).unwrap();
        let d = decode_datagram(&buf[..n]);
        let mut rx = Signer::new(SigningKey([3; 32]), 0);
        assert_eq!(rx.verify(d.frames[0].signed_part(), d.frames[0].signature(), 1, 191, timestamp_now()), Ok(()));
    }

    #[test]
    fn tcp_server_and_client_stream_frames() {
        let mut server = open("tcp-l://127.0.0.1:0", VersionPolicy::V2);
        let port = server.local_addr().unwrap().port();
        let mut client = open(&format!("tcp://127.0.0.1:{port}"), VersionPolicy::V2);
        assert!(wait_frames(&mut client, 0).is_empty());
        client.recv(); // connects
        let end = Instant::now() + Duration::from_secs(3);
        while server.counters().connects == 0 && Instant::now() < end {
            server.recv();
            client.recv();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(client.counters().connects, 1);
        for _ in 0..3 {
            assert!(client.send(1, 191, &heartbeat()));
        }
        let got = wait_frames(&mut server, 3);
        assert_eq!(got.len(), 3);
        assert_eq!(parse_frame(&got[0]).unwrap(), heartbeat());
        assert!(server.send(1, 1, &heartbeat()));
        assert_eq!(wait_frames(&mut client, 1).len(), 1);
    }

    /// A pty pair, the slave's path, and a symlink to it at `link` (as udev's /dev/serial/by-id/
    /// names): the master end stands for the flight controller.
    fn pty_at(link: &std::path::Path) -> std::fs::File {
        // SAFETY: openpty writes the two descriptors and the slave's name into the buffers given.
        let (m, path) = unsafe {
            let (mut m, mut s) = (0, 0);
            let mut name = [0 as libc::c_char; 128];
            assert_eq!(libc::openpty(&mut m, &mut s, name.as_mut_ptr(), std::ptr::null(), std::ptr::null()), 0);
            libc::close(s);
            (std::fs::File::from_raw_fd(m), std::ffi::CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned())
        };
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(path, link).unwrap();
        m
    }

    #[test]
    fn a_serial_device_that_goes_away_is_opened_again_when_it_is_back() {
        let dir = std::env::temp_dir().join(format!("plume-serial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("ttyFCU");
        let mut fcu = pty_at(&link);
        let mut l = open(&format!("serial://{}:57600", link.display()), VersionPolicy::V2);
        fcu.write_all(&frame(MavlinkVersion::V2, &heartbeat())).unwrap();
        assert_eq!(wait_frames(&mut l, 1).len(), 1);
        // the device goes away: its other end closed, its name removed
        drop(fcu);
        std::fs::remove_file(&link).unwrap();
        let end = Instant::now() + Duration::from_secs(2);
        while l.counters().disconnects == 0 && Instant::now() < end {
            l.recv();
            std::thread::sleep(Duration::from_millis(20));
        }
        assert_eq!(l.counters().disconnects, 1, "the loss is seen on reading alone");
        assert!(l.fds().is_empty());
        assert!(!l.send(1, 191, &heartbeat()), "nothing to send on while it is gone");
        // it stays gone past a retry, then comes back under the same name
        std::thread::sleep(RECONNECT_EVERY + Duration::from_millis(100));
        assert!(l.recv().is_empty());
        let mut fcu = pty_at(&link);
        let end = Instant::now() + RECONNECT_EVERY * 3;
        while l.counters().connects == 0 && Instant::now() < end {
            l.recv();
            std::thread::sleep(Duration::from_millis(20));
        }
        assert_eq!(l.counters().connects, 1, "opened again");
        fcu.write_all(&frame(MavlinkVersion::V2, &heartbeat())).unwrap();
        assert_eq!(wait_frames(&mut l, 1).len(), 1);
        assert!(l.send(1, 191, &heartbeat()));
        let mut buf = [0u8; 64];
        let n = fcu.read(&mut buf).unwrap();
        assert_eq!(decode_datagram(&buf[..n]).frames.len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn serial_over_a_pty() {
        let (mut master, slave_path) = unsafe {
            let (mut m, mut s) = (0, 0);
            let mut name = [0 as libc::c_char; 128];
            assert_eq!(libc::openpty(&mut m, &mut s, name.as_mut_ptr(), std::ptr::null(), std::ptr::null()), 0);
            let path = std::ffi::CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned();
            // keep the slave open so the master does not see a hang-up before the link opens it
            std::mem::forget(std::fs::File::from_raw_fd(s));
            (std::fs::File::from_raw_fd(m), path)
        };
        let mut l = open(&format!("serial://{slave_path}:115200"), VersionPolicy::V2);
        let f = frame(MavlinkVersion::V2, &heartbeat());
        // in two pieces with garbage in front
        master.write_all(&[0x00, 0xFD, 0x05]).unwrap();
        master.write_all(&f[..4]).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        assert!(l.recv().is_empty());
        master.write_all(&f[4..]).unwrap();
        let got = wait_frames(&mut l, 1);
        assert_eq!(got.len(), 1);
        assert!(l.send(1, 191, &heartbeat()));
        let mut buf = [0u8; 64];
        let n = master.read(&mut buf).unwrap();
        assert_eq!(decode_datagram(&buf[..n]).frames.len(), 1);
        assert!(matches!(
            Link::open("test", &ConnectionUrl::parse("/dev/nonexistent-tty:57600").unwrap().endpoint, VersionPolicy::V2),
            Err(LinkError::Serial(..))
        ));
    }
}
