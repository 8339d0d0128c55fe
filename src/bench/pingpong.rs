//! The floors `flexloop bench` measures flexloop against, each one loop of
//! its own process:
//!
//! - [`run_timer_floor`]: a bare periodic thread on the plant's timer
//!   ([`PeriodicTimer`], clock_nanosleep(TIMER_ABSTIME)), pinned and
//!   prioritised as the plant, recording its lateness against the absolute
//!   release time as cyclictest does;
//! - [`run_ping`] and [`run_pong`]: a periodic ping-pong shaped as the
//!   plant and controller loops (same timer, handshake, deadline and
//!   wake-up strategy), over a transport: [`IoxPing`]/[`IoxPong`], raw
//!   iceoryx2 with flexloop's services
//!   ([`flexloop_ipc::pubsub_service_builder`],
//!   [`flexloop_ipc::event_service_builder`]) and its wait
//!   ([`flexloop_ipc::wait_on_listener`]), or [`UdsPing`]/[`UdsPong`], Unix
//!   datagram sockets woken by the same strategy
//!   ([`flexloop_ipc::wait_on_fd`]).
//!
//! Nothing in the loops allocates, prints or panics; results are written
//! after them.

use anyhow::{Context, Result, anyhow, bail};
use flexloop_ipc::{
    Anticipation, IpcError, Wait, WakeStrategy, Wakeup, event_service_builder, monotonic_ns,
    pubsub_service_builder, qos, release_timer, wait_as, wait_on_listener_as,
};
use flexloop_rt::{LatencyHistogram, MonotonicClock, PeriodicTimer, RtReport, RtRequest};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{NodeBuilder, NodeName, ServiceName, SignalHandlingMode};
use std::io::ErrorKind;
use std::os::fd::AsRawFd;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::net::{SocketAddr, UnixDatagram};

// The service type flexloop itself uses, so the floor is like for like.
type Svc = flexloop_ipc::PooledIpc;

/// The payload of flexloop's state sample, bytes: the ping's default.
pub const STATE_BYTES: usize = core::mem::size_of::<flexloop_msgs::PlantState>();
/// The payload of flexloop's torque sample, bytes: the pong's default.
pub const TORQUE_BYTES: usize = core::mem::size_of::<flexloop_msgs::TorqueCommand>();
/// Smallest payload: the sequence number.
pub const MIN_PAYLOAD: usize = 8;

/// How the first exchange (the handshake, as flexloop's period 0) is
/// repeated until the peer, which may start later, answers.
const HANDSHAKE_RETRY_NS: u64 = 10_000_000;
/// The pong checks for a stop request this often while it waits.
const POLL_SLICE_NS: u64 = 100_000_000;

/// Settings of one periodic measurement (timer floor or ping-pong).
#[derive(Debug, Clone)]
pub struct PeriodicSettings {
    /// Period, ns.
    pub period_ns: u64,
    /// Periods, the handshake included (as flexloop's `cycles`).
    pub cycles: u64,
    /// A reply later than release + deadline is a miss; a timer wake-up
    /// later than the deadline is counted as late.
    pub deadline_ns: u64,
    /// How a side waits for its peer.
    pub wake: WakeStrategy,
    /// How long to wait for a peer before giving up, ns.
    pub liveness_ns: u64,
    /// Real-time setup of the loop thread.
    pub rt: RtRequest,
}

/// What [`run_timer_floor`] measured.
#[derive(Debug)]
pub struct TimerOutput {
    /// Wake-up latency against the release, coordinated-omission corrected.
    pub wakeup: LatencyHistogram,
    /// Wake-ups.
    pub cycles: u64,
    /// Wake-ups later than the deadline.
    pub late: u64,
    /// Periods the timer skipped after a wake-up later than a period.
    pub skipped_periods: u64,
    /// What the real-time setup got.
    pub rt: RtReport,
}

/// The bare timer: `cycles - 1` wake-ups (flexloop's plant has as many
/// timed periods after its handshake) on an absolute grid, nothing else.
pub fn run_timer_floor(set: &PeriodicSettings) -> TimerOutput {
    let mut wakeup = LatencyHistogram::new("wakeup");
    let rt = flexloop_rt::apply(&set.rt);
    let mut timer = PeriodicTimer::new(
        MonotonicClock,
        monotonic_ns() + set.period_ns,
        set.period_ns,
    );
    let (mut late, mut n) = (0u64, 0u64);
    for _ in 1..set.cycles {
        if flexloop_rt::stop_requested() {
            break;
        }
        let w = timer.wait();
        let lateness = w.lateness_ns();
        wakeup.record_corrected(lateness, set.period_ns);
        late += u64::from(lateness > set.deadline_ns);
        n += 1;
    }
    TimerOutput {
        wakeup,
        cycles: n,
        late,
        skipped_periods: timer.skipped_total(),
        rt,
    }
}

/// The periodic side of a ping-pong (the plant's place).
pub trait PingSide {
    /// Sends ping `seq`; a ping nobody receives yet is dropped.
    fn send(&mut self, seq: u64) -> Result<(), IpcError>;
    /// Waits for the reply to `seq` until `deadline_ns` as `wake` says;
    /// true if it came, and how the wait went. Replies to older pings are
    /// discarded and counted in `stale`.
    fn wait_reply(
        &mut self,
        seq: u64,
        deadline_ns: u64,
        wake: Wait,
        stale: &mut u64,
    ) -> Result<(bool, Wakeup), IpcError>;
}

/// The answering side of a ping-pong (the controller's place).
pub trait PongSide {
    /// Waits for a ping newer than `after` until `deadline_ns` as `wake`
    /// says.
    fn wait_ping(
        &mut self,
        after: Option<u64>,
        deadline_ns: u64,
        wake: Wait,
    ) -> Result<(Option<u64>, Wakeup), IpcError>;
    /// Replies to ping `seq`.
    fn reply(&mut self, seq: u64) -> Result<(), IpcError>;
}

/// What [`run_ping`] measured.
#[derive(Debug)]
pub struct PingOutput {
    /// Wake-up latency of the ping's timer, and the round trip from
    /// before the send to the reply's receipt.
    pub histograms: [LatencyHistogram; 2],
    /// Periods, the handshake included.
    pub cycles: u64,
    /// Periods whose reply missed release + deadline.
    pub deadline_misses: u64,
    /// Replies to older pings, discarded.
    pub stale: u64,
    /// Periods the timer skipped after overruns.
    pub skipped_periods: u64,
    /// What the real-time setup got.
    pub rt: RtReport,
}

/// The ping loop, period by period as flexloop's plant: wake at the
/// release, send, wait for the reply until release + deadline. Period 0 is
/// the handshake (no deadline, the ping repeated until answered); the grid
/// starts one period after it.
pub fn run_ping(side: &mut impl PingSide, set: &PeriodicSettings) -> Result<PingOutput> {
    let mut hist = [
        LatencyHistogram::new("wakeup"),
        LatencyHistogram::new("round_trip"),
    ];
    let rt = flexloop_rt::apply(&set.rt);
    let (mut misses, mut stale, mut done) = (0u64, 0u64, 0u64);
    let mut timer: Option<PeriodicTimer<MonotonicClock>> = None;
    // The timed wait's learning, as the plant's (the reply's arrival for
    // its publish time: the pong's reply carries no time).
    let mut anticipation = Anticipation::new(set.period_ns / 4);
    for k in 0..set.cycles {
        if flexloop_rt::stop_requested() {
            break;
        }
        let release = match timer.as_mut() {
            Some(tm) => {
                let w = tm.wait();
                hist[0].record_corrected(w.lateness_ns(), set.period_ns);
                w.release_ns
            }
            None => monotonic_ns(),
        };
        let handshake = k == 0;
        let answered = loop {
            let sent = monotonic_ns();
            side.send(k)?;
            let deadline = if handshake {
                sent + HANDSHAKE_RETRY_NS
            } else {
                release + set.deadline_ns
            };
            // The reply is due a round trip after the send.
            let wait = anticipation.wait(set.wake, (!handshake).then_some(sent), Some(deadline));
            let (got, w) = side.wait_reply(k, deadline, wait, &mut stale)?;
            if got {
                anticipation.observe(sent, monotonic_ns(), &w);
                break Some(sent);
            }
            if !handshake {
                break None;
            }
            if flexloop_rt::stop_requested() {
                bail!("stopped by a signal before the pong answered");
            }
            if monotonic_ns() > release + set.liveness_ns {
                bail!(
                    "no pong answered within {:.1} s",
                    set.liveness_ns as f64 / 1e9
                );
            }
        };
        match answered {
            Some(sent) => hist[1].record(monotonic_ns().saturating_sub(sent)),
            None => misses += 1,
        }
        done += 1;
        if handshake {
            timer = Some(release_timer(
                set.wake,
                monotonic_ns() + set.period_ns,
                set.period_ns,
            ));
        }
    }
    Ok(PingOutput {
        histograms: hist,
        cycles: done,
        deadline_misses: misses,
        stale,
        skipped_periods: timer.as_ref().map_or(0, |t| t.skipped_total()),
        rt,
    })
}

/// The pings' period grid as the pong sees it: ping `first` arrived at
/// `at_ns`.
#[derive(Debug, Clone, Copy)]
struct Grid {
    first: u64,
    at_ns: u64,
    period_ns: u64,
}

impl Grid {
    /// Where ping `seq` sits on the grid, ns.
    fn at(&self, seq: u64) -> u64 {
        let periods = seq.saturating_sub(self.first);
        self.at_ns
            .saturating_add(periods.saturating_mul(self.period_ns))
    }
}

/// The pong loop, as flexloop's controller: wait for the next ping, answer
/// it at once; ends after the last period's ping. Returns the pings
/// answered and the real-time setup report.
pub fn run_pong(side: &mut impl PongSide, set: &PeriodicSettings) -> Result<(u64, RtReport)> {
    let rt = flexloop_rt::apply(&set.rt);
    let last_seq = set.cycles.saturating_sub(1);
    let (mut last, mut answered) = (None::<u64>, 0u64);
    let mut anticipation = Anticipation::new(set.period_ns / 4);
    let mut grid: Option<Grid> = None;
    'run: loop {
        let give_up = monotonic_ns() + set.liveness_ns;
        let seq = loop {
            if flexloop_rt::stop_requested() {
                break 'run;
            }
            let slice = (monotonic_ns() + POLL_SLICE_NS).min(give_up);
            // The next ping is due a period after the last one's place on
            // the grid of the first (the ping carries no release time).
            let next = grid.zip(last).map(|(g, l)| g.at(l + 1));
            // Its deadline, as near as a grid of arrivals can tell.
            let wait = anticipation.wait(set.wake, next, next.map(|n| n + set.deadline_ns));
            let (got, w) = side.wait_ping(last, slice, wait)?;
            if let Some(s) = got {
                let arrived = monotonic_ns();
                let g = *grid.get_or_insert(Grid {
                    first: s,
                    at_ns: arrived,
                    period_ns: set.period_ns,
                });
                anticipation.observe(g.at(s), arrived, &w);
                break s;
            }
            if monotonic_ns() >= give_up {
                bail!(
                    "no ping for {:.1} s after {answered} answered",
                    set.liveness_ns as f64 / 1e9
                );
            }
        };
        side.reply(seq)?;
        answered += 1;
        last = Some(seq);
        if seq >= last_seq {
            break;
        }
    }
    Ok((answered, rt))
}

fn seq_of(bytes: &[u8]) -> u64 {
    let mut b = [0u8; 8];
    let n = bytes.len().min(8);
    b[..n].copy_from_slice(&bytes[..n]);
    u64::from_ne_bytes(b)
}

// ------------------------------------------------------------- iceoryx2

/// One direction of the raw iceoryx2 ping-pong: a `[u8]` publish-subscribe
/// service with flexloop's quality of service and an event service to
/// wake the reader, as `flexloop-ipc` builds them.
struct IoxEnd {
    publisher: Publisher<Svc, [u8], ()>,
    notifier: Notifier<Svc>,
    subscriber: Subscriber<Svc, [u8], ()>,
    listener: Listener<Svc>,
    out: Vec<u8>,
    inp: Vec<u8>,
}

fn iox_err(what: &str, e: impl core::fmt::Debug) -> anyhow::Error {
    anyhow!("iceoryx2 ping-pong: cannot create the {what}: {e:?}")
}

fn service_name(s: &str) -> Result<ServiceName> {
    ServiceName::new(s).map_err(|e| iox_err("service name", e))
}

impl IoxEnd {
    /// `send` and `recv` are the service suffixes this end writes and reads;
    /// `send_bytes` and `recv_bytes` their payload sizes.
    fn create(
        node: &iceoryx2::node::Node<Svc>,
        name: &str,
        (send, send_bytes): (&str, usize),
        (recv, recv_bytes): (&str, usize),
    ) -> Result<Self> {
        // The services the ports build, with the state service's shape
        // (one subscriber, a buffer of 1), carrying byte slices.
        let pubsub = |suffix: &str| -> Result<_> {
            let service = service_name(&format!("flexloop-bench/{name}/{suffix}"))?;
            pubsub_service_builder::<[u8]>(
                node,
                &service,
                qos::MAX_SUBSCRIBERS,
                qos::SUBSCRIBER_BUFFER,
            )
            .open_or_create()
            .map_err(|e| iox_err("publish-subscribe service", e))
        };
        let event = |suffix: &str| -> Result<_> {
            let service = service_name(&format!("flexloop-bench/{name}/{suffix}-ready"))?;
            event_service_builder(node, &service)
                .open_or_create()
                .map_err(|e| iox_err("event service", e))
        };
        let publisher = pubsub(send)?
            .publisher_builder()
            .max_loaned_samples(qos::PUBLISHER_LOANS)
            .initial_max_slice_len(send_bytes)
            .create()
            .map_err(|e| iox_err("publisher", e))?;
        let notifier = event(send)?
            .notifier_builder()
            .create()
            .map_err(|e| iox_err("notifier", e))?;
        let subscriber = pubsub(recv)?
            .subscriber_builder()
            .buffer_size(qos::SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| iox_err("subscriber", e))?;
        let listener = event(recv)?
            .listener_builder()
            .create()
            .map_err(|e| iox_err("listener", e))?;
        Ok(Self {
            publisher,
            notifier,
            subscriber,
            listener,
            out: vec![0u8; send_bytes],
            inp: vec![0u8; recv_bytes],
        })
    }

    /// Loan, write the whole payload (as flexloop writes its whole
    /// sample), send, notify.
    fn send(&mut self, seq: u64) -> Result<(), IpcError> {
        self.out[..8].copy_from_slice(&seq.to_ne_bytes());
        let sample = self
            .publisher
            .loan_slice_uninit(self.out.len())
            .map_err(|_| IpcError::Publish("the loan failed"))?;
        sample
            .write_from_slice(&self.out)
            .send()
            .map_err(|_| IpcError::Publish("the send failed"))?;
        self.notifier
            .notify()
            .map_err(|_| IpcError::Notify("the notification failed"))?;
        Ok(())
    }

    /// Receives one sample, copies it out (as flexloop copies its sample),
    /// releases it and returns its sequence number.
    fn receive(
        subscriber: &Subscriber<Svc, [u8], ()>,
        inp: &mut [u8],
    ) -> Result<Option<u64>, IpcError> {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                let p = sample.payload();
                let n = p.len().min(inp.len());
                inp[..n].copy_from_slice(&p[..n]);
                Ok(Some(seq_of(&inp[..n])))
            }
            Ok(None) => Ok(None),
            Err(_) => Err(IpcError::Receive("the receive failed")),
        }
    }
}

fn iox_node(name: &str) -> Result<iceoryx2::node::Node<Svc>> {
    flexloop_ipc::quiet_iceoryx2_logs();
    let name = NodeName::new(name).map_err(|e| iox_err("node name", e))?;
    NodeBuilder::new()
        .name(&name)
        .config(flexloop_ipc::iceoryx2_config()?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| iox_err("node", e))
}

/// The ping end of the raw iceoryx2 ping-pong.
pub struct IoxPing {
    end: IoxEnd,
    _node: iceoryx2::node::Node<Svc>,
}

/// The pong end of the raw iceoryx2 ping-pong.
pub struct IoxPong {
    end: IoxEnd,
    _node: iceoryx2::node::Node<Svc>,
}

impl IoxPing {
    /// Services `flexloop-bench/<name>/{ping,pong}[-ready]`.
    pub fn create(name: &str, ping_bytes: usize, pong_bytes: usize) -> Result<Self> {
        let node = iox_node("flexloop-bench-ping")?;
        let end = IoxEnd::create(&node, name, ("ping", ping_bytes), ("pong", pong_bytes))?;
        Ok(Self { end, _node: node })
    }
}

impl IoxPong {
    /// The peer of [`IoxPing::create`] with the same arguments.
    pub fn create(name: &str, ping_bytes: usize, pong_bytes: usize) -> Result<Self> {
        let node = iox_node("flexloop-bench-pong")?;
        let end = IoxEnd::create(&node, name, ("pong", pong_bytes), ("ping", ping_bytes))?;
        Ok(Self { end, _node: node })
    }
}

impl PingSide for IoxPing {
    fn send(&mut self, seq: u64) -> Result<(), IpcError> {
        self.end.send(seq)
    }

    fn wait_reply(
        &mut self,
        seq: u64,
        deadline_ns: u64,
        wake: Wait,
        stale: &mut u64,
    ) -> Result<(bool, Wakeup), IpcError> {
        let IoxEnd {
            subscriber,
            listener,
            inp,
            ..
        } = &mut self.end;
        let poll = || {
            while let Some(s) = IoxEnd::receive(subscriber, inp)? {
                if s == seq {
                    return Ok(Some(()));
                }
                *stale += 1;
            }
            Ok(None)
        };
        let (got, w) = wait_on_listener_as(listener, poll, Some(deadline_ns), wake)?;
        Ok((got.is_some(), w))
    }
}

impl PongSide for IoxPong {
    fn wait_ping(
        &mut self,
        after: Option<u64>,
        deadline_ns: u64,
        wake: Wait,
    ) -> Result<(Option<u64>, Wakeup), IpcError> {
        let IoxEnd {
            subscriber,
            listener,
            inp,
            ..
        } = &mut self.end;
        let poll = || newest_after(after, || IoxEnd::receive(subscriber, inp));
        wait_on_listener_as(listener, poll, Some(deadline_ns), wake)
    }

    fn reply(&mut self, seq: u64) -> Result<(), IpcError> {
        self.end.send(seq)
    }
}

// ------------------------------------------------------------ Unix sockets

/// One end of the Unix-datagram ping-pong: a non-blocking socket bound to
/// an abstract address (nothing on the file system to clean up), sending
/// to its peer's.
struct UdsEnd {
    sock: UnixDatagram,
    peer: SocketAddr,
    out: Vec<u8>,
    inp: Vec<u8>,
}

impl UdsEnd {
    fn create(
        name: &str,
        (me, send_bytes): (&str, usize),
        (peer, recv_bytes): (&str, usize),
    ) -> Result<Self> {
        let addr = |who: &str| {
            SocketAddr::from_abstract_name(format!("flexloop-bench/{name}/{who}"))
                .with_context(|| format!("Unix socket address for {who}"))
        };
        let sock = UnixDatagram::bind_addr(&addr(me)?)
            .with_context(|| format!("cannot bind the Unix socket of the {me}"))?;
        sock.set_nonblocking(true)
            .context("cannot make the Unix socket non-blocking")?;
        Ok(Self {
            sock,
            peer: addr(peer)?,
            out: vec![0u8; send_bytes],
            inp: vec![0u8; recv_bytes.max(MIN_PAYLOAD)],
        })
    }

    fn send(&mut self, seq: u64) -> Result<(), IpcError> {
        self.out[..8].copy_from_slice(&seq.to_ne_bytes());
        match self.sock.send_to_addr(&self.out, &self.peer) {
            Ok(_) => Ok(()),
            // No peer bound yet, or its queue is full: the datagram is
            // dropped, as iceoryx2 drops a sample nobody subscribed to.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::NotFound | ErrorKind::WouldBlock
                ) =>
            {
                Ok(())
            }
            Err(_) => Err(IpcError::Publish("sendto on the Unix socket failed")),
        }
    }

    fn receive(sock: &UnixDatagram, inp: &mut [u8]) -> Result<Option<u64>, IpcError> {
        match sock.recv(inp) {
            Ok(n) => Ok(Some(seq_of(&inp[..n]))),
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(None),
            Err(_) => Err(IpcError::Receive("recv on the Unix socket failed")),
        }
    }
}

/// The ping end of the Unix-datagram ping-pong.
pub struct UdsPing(UdsEnd);
/// The pong end of the Unix-datagram ping-pong.
pub struct UdsPong(UdsEnd);

impl UdsPing {
    /// Binds `flexloop-bench/<name>/ping` (abstract), sends to `.../pong`.
    pub fn create(name: &str, ping_bytes: usize, pong_bytes: usize) -> Result<Self> {
        UdsEnd::create(name, ("ping", ping_bytes), ("pong", pong_bytes)).map(Self)
    }
}

impl UdsPong {
    /// The peer of [`UdsPing::create`] with the same arguments.
    pub fn create(name: &str, ping_bytes: usize, pong_bytes: usize) -> Result<Self> {
        UdsEnd::create(name, ("pong", pong_bytes), ("ping", ping_bytes)).map(Self)
    }
}

impl PingSide for UdsPing {
    fn send(&mut self, seq: u64) -> Result<(), IpcError> {
        self.0.send(seq)
    }

    fn wait_reply(
        &mut self,
        seq: u64,
        deadline_ns: u64,
        wake: Wait,
        stale: &mut u64,
    ) -> Result<(bool, Wakeup), IpcError> {
        let UdsEnd { sock, inp, .. } = &mut self.0;
        let fd = sock.as_raw_fd();
        let poll = || {
            while let Some(s) = UdsEnd::receive(sock, inp)? {
                if s == seq {
                    return Ok(Some(()));
                }
                *stale += 1;
            }
            Ok(None)
        };
        let (got, w) = wait_as(fd, || Ok(()), poll, Some(deadline_ns), wake)?;
        Ok((got.is_some(), w))
    }
}

impl PongSide for UdsPong {
    fn wait_ping(
        &mut self,
        after: Option<u64>,
        deadline_ns: u64,
        wake: Wait,
    ) -> Result<(Option<u64>, Wakeup), IpcError> {
        let UdsEnd { sock, inp, .. } = &mut self.0;
        let fd = sock.as_raw_fd();
        let poll = || newest_after(after, || UdsEnd::receive(sock, inp));
        wait_as(fd, || Ok(()), poll, Some(deadline_ns), wake)
    }

    fn reply(&mut self, seq: u64) -> Result<(), IpcError> {
        self.0.send(seq)
    }
}

/// Drains `receive` and keeps the newest sequence number above `after`
/// (the latest-value semantics of both transports' pongs).
fn newest_after(
    after: Option<u64>,
    mut receive: impl FnMut() -> Result<Option<u64>, IpcError>,
) -> Result<Option<u64>, IpcError> {
    let mut newest = None;
    while let Some(s) = receive()? {
        if after.is_none_or(|a| s > a) {
            newest = Some(s);
        }
    }
    Ok(newest)
}
