//! A packet link between the simulator and a flight controller over one
//! medium: encoded packets in, decoded packets out, framing per medium, fault
//! injection, and counters for the summary.
//!
//! Each link runs two tokio tasks (reader, writer) that own the I/O; `Link`
//! itself only holds channels, so it is cheap to poll from the simulation loop.

use crate::faults::{Direction, Faults, UnitKey};
use crate::framing::can::{CanFrame, CanMode, Fragmenter, Reassembler};
use crate::framing::serial::{FrameDecoder, encode_frame};
use crate::framing::{seal, unseal};
use crate::protocol::{Body, HEADER_LEN, Packet};
use crate::slcan;
use serde::Serialize;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::UdpSocket;
use tokio::sync::{Mutex, mpsc};
use tokio::task::JoinHandle;

/// Counters of one link, shared with its tasks.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub tx_packets: AtomicU64,
    pub tx_units: AtomicU64,
    pub tx_bytes: AtomicU64,
    pub rx_packets: AtomicU64,
    pub rx_units: AtomicU64,
    pub rx_bytes: AtomicU64,
    pub rx_bad: AtomicU64,
    pub fault_dropped: AtomicU64,
    pub fault_duplicated: AtomicU64,
    pub fault_corrupted: AtomicU64,
    pub fault_delayed: AtomicU64,
    pub io_errors: AtomicU64,
    /// The protocol version of the last packet rejected for its version (0: none).
    pub foreign_version: AtomicU64,
}

/// A snapshot of [`LinkStats`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounters {
    pub tx_packets: u64,
    /// Wire units sent: datagrams, serial frames or CAN frames.
    pub tx_units: u64,
    pub tx_bytes: u64,
    pub rx_packets: u64,
    pub rx_units: u64,
    pub rx_bytes: u64,
    /// Units rejected on receipt: bad CRC, bad framing, broken CAN transfers, bad layout.
    pub rx_bad: u64,
    pub fault_dropped: u64,
    pub fault_duplicated: u64,
    pub fault_corrupted: u64,
    pub fault_delayed: u64,
    pub io_errors: u64,
}

impl LinkStats {
    pub fn snapshot(&self) -> LinkCounters {
        LinkCounters {
            tx_packets: self.tx_packets.load(Relaxed),
            tx_units: self.tx_units.load(Relaxed),
            tx_bytes: self.tx_bytes.load(Relaxed),
            rx_packets: self.rx_packets.load(Relaxed),
            rx_units: self.rx_units.load(Relaxed),
            rx_bytes: self.rx_bytes.load(Relaxed),
            rx_bad: self.rx_bad.load(Relaxed),
            fault_dropped: self.fault_dropped.load(Relaxed),
            fault_duplicated: self.fault_duplicated.load(Relaxed),
            fault_corrupted: self.fault_corrupted.load(Relaxed),
            fault_delayed: self.fault_delayed.load(Relaxed),
            io_errors: self.io_errors.load(Relaxed),
        }
    }
}

/// How packets become wire units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Medium {
    /// One packet + CRC-32 per datagram (UDP, in-process).
    Datagram,
    /// COBS frames on a byte stream (serial, pty).
    Stream,
    /// CAN frames in SLCAN ASCII on a byte stream.
    Can(CanMode),
    /// CAN frames on a SocketCAN interface.
    SocketCan(CanMode),
}

struct Outgoing {
    bytes: Vec<u8>,
    attempt: u32,
}

/// One end of a packet link.
pub struct Link {
    name: String,
    out: mpsc::Sender<Outgoing>,
    inp: mpsc::Receiver<Packet>,
    stats: Arc<LinkStats>,
    tasks: Vec<JoinHandle<()>>,
    next_seq: u32,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link").field("name", &self.name).field("stats", &self.stats.snapshot()).finish()
    }
}

impl Link {
    /// Stops the link's tasks and waits until they are gone, so what they
    /// hold (a socket and its port, a device) is released when this returns;
    /// dropping a link only asks them to stop.
    pub async fn close(mut self) {
        let tasks = std::mem::take(&mut self.tasks);
        for t in &tasks {
            t.abort();
        }
        for t in tasks {
            let _ = t.await;
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

const QUEUE: usize = 1024;

/// Where a writer puts its wire units.
enum Sink {
    Channel(mpsc::Sender<Vec<u8>>),
    Udp(Arc<UdpSocket>, Arc<Mutex<Option<SocketAddr>>>),
    Stream(Box<dyn AsyncWrite + Send + Unpin>),
    Slcan(mpsc::Sender<Vec<u8>>),
    #[cfg(target_os = "linux")]
    SocketCan(Arc<crate::socketcan_io::Socket>),
}

/// A wire unit on its way out.
enum Unit {
    Bytes(Vec<u8>),
    Frame(CanFrame),
}

impl Unit {
    fn len(&self) -> usize {
        match self {
            Unit::Bytes(b) => b.len(),
            Unit::Frame(f) => usize::from(f.len),
        }
    }

    fn flip(&mut self, bit: u32) {
        let n = self.len();
        if n == 0 {
            return;
        }
        let bit = bit as usize % (n * 8);
        match self {
            Unit::Bytes(b) => b[bit / 8] ^= 1 << (bit % 8),
            Unit::Frame(f) => f.data[bit / 8] ^= 1 << (bit % 8),
        }
    }
}

async fn put(sink: &mut Sink, unit: Unit) -> std::io::Result<()> {
    match (sink, unit) {
        (Sink::Channel(tx), Unit::Bytes(b)) => {
            tx.send(b).await.map_err(|_| std::io::Error::new(std::io::ErrorKind::BrokenPipe, "peer gone"))
        }
        (Sink::Udp(sock, peer), Unit::Bytes(b)) => {
            let peer = *peer.lock().await;
            match peer {
                Some(addr) => sock.send_to(&b, addr).await.map(|_| ()),
                None => Ok(()), // no peer yet: nobody to talk to
            }
        }
        (Sink::Stream(w), Unit::Bytes(b)) => w.write_all(&b).await,
        #[cfg(target_os = "linux")]
        (Sink::SocketCan(sock), Unit::Frame(f)) => sock.write(&f).await,
        (Sink::Slcan(tx), Unit::Frame(f)) => tx
            .send(slcan::encode(&f).into_bytes())
            .await
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::BrokenPipe, "serial writer gone")),
        _ => Err(std::io::Error::other("unit does not fit the medium")),
    }
}

/// Writes one unit, counting it.
async fn emit(sink: &mut Sink, unit: Unit, stats: &LinkStats) {
    let n = unit.len() as u64;
    match put(sink, unit).await {
        Ok(()) => {
            stats.tx_units.fetch_add(1, Relaxed);
            stats.tx_bytes.fetch_add(n, Relaxed);
        }
        Err(_) => {
            stats.io_errors.fetch_add(1, Relaxed);
        }
    }
    if let Sink::Stream(w) = sink {
        let _ = w.flush().await;
    }
}

/// The writer: frames packets, applies faults, writes the units. One task owns
/// the sink; delayed units come back to it through a channel when due.
fn spawn_writer(
    medium: Medium,
    node: u8,
    mut rx: mpsc::Receiver<Outgoing>,
    mut sink: Sink,
    faults: Option<Faults>,
    stats: Arc<LinkStats>,
) -> Vec<JoinHandle<()>> {
    let task = tokio::spawn(async move {
        if let Sink::Stream(w) = &mut sink {
            // One delimiter first, so noise from before we started cannot merge into frame 1.
            let _ = w.write_all(&[0]).await;
        }
        let (late_tx, mut late_rx) = mpsc::channel::<Unit>(QUEUE);
        let mode = match medium {
            Medium::Can(m) | Medium::SocketCan(m) => m,
            _ => CanMode::Classic,
        };
        let mut fragmenter = Fragmenter::new(mode, node);
        loop {
            let out = tokio::select! {
                biased;
                Some(unit) = late_rx.recv() => {
                    emit(&mut sink, unit, &stats).await;
                    continue;
                }
                out = rx.recv() => match out {
                    Some(out) => out,
                    None => break,
                },
            };
            stats.tx_packets.fetch_add(1, Relaxed);
            let units: Vec<Unit> = match medium {
                Medium::Datagram => vec![Unit::Bytes(seal(&out.bytes))],
                Medium::Stream => vec![Unit::Bytes(encode_frame(&out.bytes))],
                Medium::Can(_) | Medium::SocketCan(_) => {
                    fragmenter.fragment(&out.bytes).into_iter().map(Unit::Frame).collect()
                }
            };
            let (kind, seq, t_ns) = header_fields(&out.bytes);
            for (i, mut unit) in units.into_iter().enumerate() {
                let Some(faults) = &faults else {
                    emit(&mut sink, unit, &stats).await;
                    continue;
                };
                let key = UnitKey { kind, seq, attempt: out.attempt, fragment: i as u32 };
                let fate = faults.fate(Direction::Up, key, t_ns);
                if fate.drop {
                    stats.fault_dropped.fetch_add(1, Relaxed);
                    continue;
                }
                if let Some(bit) = fate.corrupt_bit {
                    stats.fault_corrupted.fetch_add(1, Relaxed);
                    unit.flip(bit);
                }
                let copies = if fate.duplicate {
                    stats.fault_duplicated.fetch_add(1, Relaxed);
                    2
                } else {
                    1
                };
                for c in 0..copies {
                    let unit = if c + 1 == copies {
                        std::mem::replace(&mut unit, Unit::Bytes(Vec::new()))
                    } else {
                        clone_unit(&unit)
                    };
                    if fate.delay.is_zero() {
                        emit(&mut sink, unit, &stats).await;
                    } else {
                        stats.fault_delayed.fetch_add(1, Relaxed);
                        let tx = late_tx.clone();
                        tokio::spawn(async move {
                            tokio::time::sleep(fate.delay).await;
                            let _ = tx.send(unit).await;
                        });
                    }
                }
            }
        }
        // Let delayed units still in flight go out before the writer ends.
        drop(late_tx);
        while let Some(unit) = late_rx.recv().await {
            emit(&mut sink, unit, &stats).await;
        }
    });
    vec![task]
}

fn clone_unit(u: &Unit) -> Unit {
    match u {
        Unit::Bytes(b) => Unit::Bytes(b.clone()),
        Unit::Frame(f) => Unit::Frame(*f),
    }
}

fn header_fields(bytes: &[u8]) -> (u8, u32, u64) {
    if bytes.len() < HEADER_LEN {
        return (0, 0, 0);
    }
    let seq = u32::from_le_bytes(bytes[4..8].try_into().unwrap_or_default());
    let t_ns = u64::from_le_bytes(bytes[8..16].try_into().unwrap_or_default());
    (bytes[0], seq, t_ns)
}

/// Receive-side faults, keyed by arrival index (the peer may be a real board).
struct RxFaults {
    faults: Faults,
    index: u32,
}

impl RxFaults {
    /// Applies the fate of the next received unit: `None` if dropped, else the
    /// (possibly corrupted) unit, its delay, and whether to deliver it twice.
    fn apply(&mut self, mut bytes: Vec<u8>, stats: &LinkStats) -> Option<(Vec<u8>, std::time::Duration, bool)> {
        let key = UnitKey { kind: 0, seq: self.index, attempt: 0, fragment: 0 };
        self.index = self.index.wrapping_add(1);
        // Receive-side outages go by the peer's packet time when it is readable.
        let t_ns = header_fields(unseal(&bytes).unwrap_or(&bytes)).2;
        let fate = self.faults.fate(Direction::Down, key, t_ns);
        if fate.drop {
            stats.fault_dropped.fetch_add(1, Relaxed);
            return None;
        }
        if let Some(bit) = fate.corrupt_bit
            && !bytes.is_empty()
        {
            stats.fault_corrupted.fetch_add(1, Relaxed);
            let bit = bit as usize % (bytes.len() * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
        }
        if fate.duplicate {
            stats.fault_duplicated.fetch_add(1, Relaxed);
        }
        if !fate.delay.is_zero() {
            stats.fault_delayed.fetch_add(1, Relaxed);
        }
        Some((bytes, fate.delay, fate.duplicate))
    }
}

/// Raw receive-side units, before decoding.
enum Source {
    Channel(mpsc::Receiver<Vec<u8>>),
    Udp(Arc<UdpSocket>, Arc<Mutex<Option<SocketAddr>>>, bool),
    Stream(Box<dyn AsyncRead + Send + Unpin>),
    Slcan(Box<dyn AsyncRead + Send + Unpin>, Option<mpsc::Sender<Vec<u8>>>),
    #[cfg(target_os = "linux")]
    SocketCan(Arc<crate::socketcan_io::Socket>),
}

/// Decodes units into packets for one medium.
struct Decoder {
    medium: Medium,
    stream: FrameDecoder,
    slcan: slcan::LineDecoder,
    reassembler: Reassembler,
}

impl Decoder {
    fn new(medium: Medium) -> Self {
        Self {
            medium,
            stream: FrameDecoder::new(),
            slcan: slcan::LineDecoder::default(),
            reassembler: Reassembler::new(),
        }
    }

    fn feed(&mut self, unit: &[u8], stats: &LinkStats, out: &mut Vec<Packet>) {
        let bad = |stats: &LinkStats| {
            stats.rx_bad.fetch_add(1, Relaxed);
        };
        let version = |stats: &LinkStats, got: u8| {
            stats.rx_bad.fetch_add(1, Relaxed);
            stats.foreign_version.store(u64::from(got), Relaxed);
        };
        match self.medium {
            Medium::Datagram => match unseal(unit).map(Packet::decode) {
                Some(Ok(p)) => out.push(p),
                Some(Err(crate::protocol::DecodeError::Version { got })) => version(stats, got),
                _ => bad(stats),
            },
            Medium::Stream => self.stream.push(unit, |r| match r {
                Ok(p) => out.push(p),
                Err(crate::framing::serial::FrameError::Packet(crate::protocol::DecodeError::Version { got })) => {
                    version(stats, got)
                }
                Err(_) => bad(stats),
            }),
            Medium::SocketCan(_) => {
                // Units from SocketCAN: id u32 LE, length, data.
                let Some((id, rest)) = unit.split_first_chunk::<4>() else { return bad(stats) };
                let Some((&len, data)) = rest.split_first() else { return bad(stats) };
                let frame = CanFrame::new(u32::from_le_bytes(*id), &data[..usize::from(len).min(data.len())]);
                match self.reassembler.push(&frame) {
                    Some(Ok(p)) => out.push(p),
                    Some(Err(crate::framing::can::ReassemblyError::Packet(
                        crate::protocol::DecodeError::Version { got },
                    ))) => version(stats, got),
                    Some(Err(_)) => bad(stats),
                    None => {}
                }
            }
            Medium::Can(_) => {
                let reassembler = &mut self.reassembler;
                self.slcan.push(unit, |line| match line {
                    slcan::Line::Frame(frame) => match reassembler.push(&frame) {
                        Some(Ok(p)) => out.push(p),
                        Some(Err(crate::framing::can::ReassemblyError::Packet(
                            crate::protocol::DecodeError::Version { got },
                        ))) => version(stats, got),
                        Some(Err(_)) => bad(stats),
                        None => {}
                    },
                    slcan::Line::Bad | slcan::Line::Foreign => bad(stats),
                    slcan::Line::Command(_) | slcan::Line::Ack => {}
                });
            }
        }
    }
}

fn spawn_reader(
    medium: Medium,
    mut source: Source,
    tx: mpsc::Sender<Packet>,
    faults: Option<Faults>,
    stats: Arc<LinkStats>,
) -> JoinHandle<()> {
    tokio::spawn(async move {
        let mut decoder = Decoder::new(medium);
        let mut rx_faults = faults.map(|faults| RxFaults { faults, index: 0 });
        let (late_tx, mut late_rx) = mpsc::channel::<Vec<u8>>(QUEUE);
        let mut buf = vec![0u8; 4096];
        let mut packets = Vec::new();
        loop {
            // Either a fresh unit from the medium or a delayed one coming due.
            let unit: Vec<u8> = tokio::select! {
                biased;
                Some(late) = late_rx.recv() => { late }
                got = read_unit(&mut source, &mut buf) => match got {
                    Some(unit) => {
                        stats.rx_units.fetch_add(1, Relaxed);
                        stats.rx_bytes.fetch_add(unit.len() as u64, Relaxed);
                        match rx_faults.as_mut() {
                            None => unit,
                            Some(f) => match f.apply(unit, &stats) {
                                None => continue,
                                Some((unit, delay, twice)) => {
                                    let copies = if twice { 2 } else { 1 };
                                    if delay.is_zero() {
                                        if twice { decoder.feed(&unit, &stats, &mut packets); }
                                        unit
                                    } else {
                                        for _ in 0..copies {
                                            let late = late_tx.clone();
                                            let unit = unit.clone();
                                            tokio::spawn(async move {
                                                tokio::time::sleep(delay).await;
                                                let _ = late.send(unit).await;
                                            });
                                        }
                                        continue;
                                    }
                                }
                            },
                        }
                    }
                    None => break,
                }
            };
            decoder.feed(&unit, &stats, &mut packets);
            for p in packets.drain(..) {
                stats.rx_packets.fetch_add(1, Relaxed);
                if tx.send(p).await.is_err() {
                    return;
                }
            }
        }
    })
}

/// Reads one unit from a source; `None` when the medium is closed.
async fn read_unit(source: &mut Source, buf: &mut [u8]) -> Option<Vec<u8>> {
    match source {
        Source::Channel(rx) => rx.recv().await,
        Source::Udp(sock, peer, learn) => loop {
            let (n, from) = sock.recv_from(buf).await.ok()?;
            let mut p = peer.lock().await;
            match *p {
                Some(addr) if addr != from => continue, // not our peer
                Some(_) => {}
                None if *learn => *p = Some(from),
                None => continue,
            }
            return Some(buf[..n].to_vec());
        },
        Source::Stream(r) => match r.read(buf).await {
            Ok(0) | Err(_) => None,
            Ok(n) => Some(buf[..n].to_vec()),
        },
        #[cfg(target_os = "linux")]
        Source::SocketCan(sock) => loop {
            match sock.read().await {
                Ok(Some(f)) => {
                    let mut unit = Vec::with_capacity(5 + usize::from(f.len));
                    unit.extend_from_slice(&f.id.to_le_bytes());
                    unit.push(f.len);
                    unit.extend_from_slice(f.bytes());
                    return Some(unit);
                }
                Ok(None) => continue, // not a frame of ours (standard id, remote, error)
                Err(_) => return None,
            }
        },
        Source::Slcan(r, reply) => match r.read(buf).await {
            Ok(0) | Err(_) => None,
            Ok(n) => {
                if let Some(reply) = reply {
                    // Adapter role: acknowledge setup commands (S8, O, C, V…) with CR.
                    let acks = slcan::command_count(&buf[..n]);
                    for _ in 0..acks {
                        let _ = reply.send(b"\r".to_vec()).await;
                    }
                }
                Some(buf[..n].to_vec())
            }
        },
    }
}

impl Link {
    fn assemble(
        name: String,
        medium: Medium,
        node: u8,
        sink: Sink,
        source: Source,
        faults: Option<Faults>,
        extra: Vec<JoinHandle<()>>,
    ) -> Self {
        let stats = Arc::new(LinkStats::default());
        let (out, out_rx) = mpsc::channel(QUEUE);
        let (in_tx, inp) = mpsc::channel(QUEUE);
        let mut tasks = spawn_writer(medium, node, out_rx, sink, faults.clone(), stats.clone());
        tasks.push(spawn_reader(medium, source, in_tx, faults, stats.clone()));
        tasks.extend(extra);
        Self { name, out, inp, stats, tasks, next_seq: 1 }
    }

    /// Two links joined in process (datagram framing, CRC and all): the first
    /// for the simulator (faults apply there), the second for the controller.
    pub fn in_process_pair(faults: Option<Faults>) -> (Link, Link) {
        let (a_tx, b_rx) = mpsc::channel(QUEUE);
        let (b_tx, a_rx) = mpsc::channel(QUEUE);
        let a = Self::assemble(
            "loopback".into(),
            Medium::Datagram,
            0,
            Sink::Channel(a_tx),
            Source::Channel(a_rx),
            faults,
            vec![],
        );
        let b = Self::assemble(
            "loopback (controller)".into(),
            Medium::Datagram,
            0,
            Sink::Channel(b_tx),
            Source::Channel(b_rx),
            None,
            vec![],
        );
        (a, b)
    }

    /// UDP to a controller at `peer` (we bind an ephemeral port on the same host family).
    pub async fn udp_connect(peer: SocketAddr, faults: Option<Faults>) -> std::io::Result<Link> {
        let bind: SocketAddr = if peer.is_ipv6() { "[::]:0".parse().unwrap() } else { "0.0.0.0:0".parse().unwrap() };
        let sock = Arc::new(UdpSocket::bind(bind).await?);
        let peer_cell = Arc::new(Mutex::new(Some(peer)));
        Ok(Self::assemble(
            format!("udp:{peer}"),
            Medium::Datagram,
            0,
            Sink::Udp(sock.clone(), peer_cell.clone()),
            Source::Udp(sock, peer_cell, false),
            faults,
            vec![],
        ))
    }

    /// UDP bound at `bind`, talking to whoever sends first (the controller side).
    pub async fn udp_listen(bind: SocketAddr) -> std::io::Result<(Link, SocketAddr)> {
        let sock = Arc::new(UdpSocket::bind(bind).await?);
        let local = sock.local_addr()?;
        let peer = Arc::new(Mutex::new(None));
        let link = Self::assemble(
            format!("udp-listen:{local}"),
            Medium::Datagram,
            0,
            Sink::Udp(sock.clone(), peer.clone()),
            Source::Udp(sock, peer, true),
            None,
            vec![],
        );
        Ok((link, local))
    }

    /// COBS-framed packets on a byte stream (a serial device, a pty, a socket).
    pub fn stream<S: AsyncRead + AsyncWrite + Send + 'static>(name: String, s: S, faults: Option<Faults>) -> Link {
        let (r, w) = tokio::io::split(s);
        Self::assemble(name, Medium::Stream, 0, Sink::Stream(Box::new(w)), Source::Stream(Box::new(r)), faults, vec![])
    }

    /// CAN frames in SLCAN (Lawicel) ASCII on a byte stream. `adapter`: answer
    /// setup commands the way a USB-CAN adapter does (the controller side of a
    /// pty test); otherwise send them (the simulator, talking to an adapter).
    pub fn slcan<S: AsyncRead + AsyncWrite + Send + 'static>(
        name: String,
        s: S,
        node: u8,
        adapter: bool,
        faults: Option<Faults>,
    ) -> Link {
        let (r, mut w) = tokio::io::split(s);
        // Frames, setup commands and acknowledgements share one writer task.
        let (wire_tx, mut wire_rx) = mpsc::channel::<Vec<u8>>(QUEUE);
        let wire = tokio::spawn(async move {
            if !adapter {
                // Close, 1 Mbit/s, open: what python-can and most hosts send.
                let _ = w.write_all(b"C\rS8\rO\r").await;
            }
            while let Some(bytes) = wire_rx.recv().await {
                if w.write_all(&bytes).await.is_err() {
                    break;
                }
                let _ = w.flush().await;
            }
        });
        Self::assemble(
            name,
            Medium::Can(CanMode::Classic),
            node,
            Sink::Slcan(wire_tx.clone()),
            Source::Slcan(Box::new(r), adapter.then_some(wire_tx)),
            faults,
            vec![wire],
        )
    }

    /// CAN frames on a SocketCAN interface (`can0`, `vcan0`), classic or FD.
    #[cfg(target_os = "linux")]
    pub fn socketcan(iface: &str, mode: CanMode, node: u8, faults: Option<Faults>) -> std::io::Result<Link> {
        let sock = Arc::new(crate::socketcan_io::Socket::open(iface, mode)?);
        Ok(Self::assemble(
            format!("{}:{iface}", if mode == CanMode::Fd { "canfd" } else { "can" }),
            Medium::SocketCan(mode),
            node,
            Sink::SocketCan(sock.clone()),
            Source::SocketCan(sock),
            faults,
            vec![],
        ))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sends a packet stamped `t_ns`; returns it (with its sequence number).
    pub async fn send(&mut self, t_ns: u64, body: Body) -> Option<Packet> {
        let p = Packet::new(self.next_seq, t_ns, body);
        self.next_seq = self.next_seq.wrapping_add(1);
        self.out.send(Outgoing { bytes: p.encode(), attempt: 0 }).await.ok()?;
        Some(p)
    }

    /// Sends a packet again, unchanged (same sequence number): a retransmission.
    pub async fn resend(&mut self, p: &Packet, attempt: u32) -> bool {
        self.out.send(Outgoing { bytes: p.encode(), attempt }).await.is_ok()
    }

    /// The next packet; `None` once the medium is closed.
    pub async fn recv(&mut self) -> Option<Packet> {
        self.inp.recv().await
    }

    pub fn try_recv(&mut self) -> Option<Packet> {
        self.inp.try_recv().ok()
    }

    pub fn counters(&self) -> LinkCounters {
        self.stats.snapshot()
    }

    /// The protocol version the peer spoke, if a packet was rejected for it.
    pub fn foreign_version(&self) -> Option<u8> {
        match self.stats.foreign_version.load(Relaxed) {
            0 => None,
            v => Some(v as u8),
        }
    }
}
