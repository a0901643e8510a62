//! The measurements themselves. Each scenario starts what it needs (daemons and peers as child
//! processes on private roots), warms up, measures for the configured duration, and records a
//! histogram (nanoseconds) or a rate.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::ipc::names::{self, Names, monotonic_ns};
use frametree::ipc::{ClientBuilder, PublisherBuilder};
use frametree::wire::{Record, Reply, Request, RequestKind, WireAt, WireName};
use frametree::{At, Buffer, Stamp, TransformSource};
use hdrhistogram::Histogram;
use indicatif::{ProgressBar, ProgressStyle};

use super::baseline;
use super::harness::{
    Daemon, SAMPLES, frame, histogram, measure, publish_for, query_stamp, still_measuring, uds_peer,
};
use super::peers::{self, chain_at};
use super::report::{Latency, Options, Report, Throughput};
use crate::child::ChildProcess;

type Event = iceoryx2::service::port_factory::event::PortFactory<domain::Service>;

/// A notifier on the root's wake-up event (and the service it lives in).
fn wake_notifier(
    node: &iceoryx2::node::Node<domain::Service>,
    names: &Names,
) -> anyhow::Result<(Event, iceoryx2::port::notifier::Notifier<domain::Service>)> {
    let wake =
        node.service_builder(&names.daemon_wake()).event().open().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let notifier = wake.notifier_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok((wake, notifier))
}

/// A raw iceoryx2 client of [`peers::raw_rpc_server`]: the frametree client's exchange with
/// nothing of frametree in it.
struct RawClient {
    _node: iceoryx2::node::Node<domain::Service>,
    _rpc: iceoryx2::service::port_factory::request_response::PortFactory<
        domain::Service,
        Request,
        (),
        [Record],
        Reply,
    >,
    port: iceoryx2::port::client::Client<domain::Service, Request, (), [Record], Reply>,
    _wake: iceoryx2::service::port_factory::event::PortFactory<domain::Service>,
    notifier: iceoryx2::port::notifier::Notifier<domain::Service>,
    _mine: iceoryx2::service::port_factory::event::PortFactory<domain::Service>,
    woken: iceoryx2::port::listener::Listener<domain::Service>,
    request: Request,
    spin: Duration,
}

impl RawClient {
    fn connect(root: &str, spin: Duration) -> anyhow::Result<RawClient> {
        let names = Names::new(root)?;
        let node = domain::node("frametree-bench-client").map_err(anyhow::Error::msg)?;
        let deadline = Instant::now() + Duration::from_secs(10);
        // The server makes its request service, then its wake-up event: wait for both.
        let (rpc, (wake, notifier)) = loop {
            let rpc = node
                .service_builder(&names.rpc())
                .request_response::<Request, [Record]>()
                .response_user_header::<Reply>()
                .open()
                .map_err(|e| anyhow::anyhow!("{e:?}"));
            match rpc.and_then(|rpc| Ok((rpc, wake_notifier(&node, &names)?))) {
                Ok(both) => break both,
                Err(e) if Instant::now() > deadline => anyhow::bail!("the raw server did not come up: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(10)),
            }
        };
        let port = rpc.client_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let id = names::random_id();
        let mine = node
            .service_builder(&names.client_wake(id))
            .event()
            .max_listeners(1)
            .max_notifiers(2)
            .create()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let woken = mine.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let mut request = Request::new(RequestKind::Lookup, id);
        (request.target, request.source, request.target_at) =
            (WireName::new("f0"), WireName::new("f5"), WireAt::from(At::Latest));
        Ok(RawClient {
            _node: node,
            _rpc: rpc,
            port,
            _wake: wake,
            notifier,
            _mine: mine,
            woken,
            request,
            spin,
        })
    }

    fn round_trip(&self) -> anyhow::Result<()> {
        let pending = self.port.send_copy(self.request).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let _ = self.notifier.notify();
        let spin_until = Instant::now() + self.spin;
        let deadline = Instant::now() + Duration::from_secs(1);
        loop {
            if let Some(answer) = pending.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
                std::hint::black_box(answer.payload());
                return Ok(());
            }
            let now = Instant::now();
            anyhow::ensure!(now < deadline, "the raw server did not answer");
            if now < spin_until {
                std::thread::yield_now();
            } else {
                let _ = self.woken.timed_wait(|_| {}, Duration::from_millis(20));
            }
        }
    }
}

fn lookups(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let (depth, leaf) = (opts.depth, frame(opts.depth));
    step("lookup: frametree, spin then block");
    let spin = Daemon::start("spin", &[])?;
    spin.fill(depth)?;
    let client = spin.client(frametree::ipc::DEFAULT_SPIN)?;
    let (h, t) = measure(opts.duration, |i| {
        Ok(client.lookup_through_daemon("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?)
    })?;
    report.latencies.push(Latency::of("lookup, frametree, spin", &h, t));
    step("lookup: frametree mirror");
    let (h, t) =
        measure(opts.duration, |i| Ok(client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?))?;
    report.latencies.push(Latency::of("lookup, frametree mirror", &h, t));

    step("lookup: frametree, blocking");
    let block = Daemon::start("block", &["--spin-us", "0"])?;
    block.fill(depth)?;
    let client = block.client(Duration::ZERO)?;
    let (h, t) = measure(opts.duration, |i| {
        Ok(client.lookup_through_daemon("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?)
    })?;
    report.latencies.push(Latency::of("lookup, frametree, blocking", &h, t));
    drop(block);

    for (name, spin_us, client_spin) in
        [("spin", "200", frametree::ipc::DEFAULT_SPIN), ("blocking", "0", Duration::ZERO)]
    {
        step(&format!("lookup: raw iceoryx2, {name}"));
        let root = format!("frametree-bench-{}-raw-{name}", std::process::id());
        let _peer =
            ChildProcess::spawn_self(&["bench-peer", "rpc", "--service", &root, "--spin-us", spin_us])?;
        let raw = RawClient::connect(&root, client_spin)?;
        let (h, t) = measure(opts.duration, |_| raw.round_trip())?;
        report.latencies.push(Latency::of(&format!("lookup, raw iceoryx2, {name}"), &h, t));
    }

    step("lookup: unix socket");
    let (_peer, mut uds) = uds_peer("lookup", depth)?;
    let (h, t) = measure(opts.duration, |i| {
        uds.lookup("f0", &leaf, query_stamp(i)).map(drop).map_err(anyhow::Error::msg)
    })?;
    report.latencies.push(Latency::of("lookup, unix socket", &h, t));
    Ok(())
}

fn streams(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("stream: frametree");
    let daemon = Daemon::start("stream", &[])?;
    daemon.fill(opts.depth)?;
    let client = daemon.client(frametree::ipc::DEFAULT_SPIN)?;
    let mut stream = client.stream("f0", &frame(opts.depth))?;
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let (root, stop, depth) = (daemon.root.clone(), Arc::clone(&stop), opts.depth);
        std::thread::spawn(move || -> anyhow::Result<()> {
            // The fill's publisher is gone, but owns the links until the daemon notices (its
            // housekeeping, within a second): this one takes them over.
            let mut p = PublisherBuilder::new().service(&root).takeover(true).build()?;
            let mut k = SAMPLES as i64;
            while !stop.load(Ordering::Relaxed) {
                p.send_batch(&chain_at(depth, k))?;
                k += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(())
        })
    };
    let mut h = histogram();
    let start = Instant::now();
    while still_measuring(start, opts.duration, &h) {
        if stream.wait_next(Duration::from_millis(200)).is_ok() && stream.latest_cause_sent_ns() > 0 {
            h.record((monotonic_ns() - stream.latest_cause_sent_ns()).max(1) as u64)?;
        }
    }
    let elapsed = start.elapsed();
    stop.store(true, Ordering::Relaxed);
    publisher.join().map_err(|_| anyhow::anyhow!("the publisher panicked"))??;
    report.latencies.push(Latency::of("stream, frametree", &h, elapsed));

    step("stream: computed from the mirror on each change notification");
    let (h, elapsed) = mirror_stream(&daemon, opts)?;
    report.latencies.push(Latency::of("stream, from the mirror on change", &h, elapsed));

    step("stream: raw iceoryx2 pub/sub");
    let (h, elapsed) = raw_pubsub(opts.duration)?;
    report.latencies.push(Latency::of("stream, raw iceoryx2 pub/sub", &h, elapsed));
    Ok(())
}

/// The alternative to a pushed [`PoseStream`](frametree::ipc::PoseStream): the reader waits on
/// the daemon's change notification (`R/changed`, as `wait_for` does) and computes the pose on
/// the mirror itself. The latency is from the publisher's send to the reader holding the pose
/// with that update's stamp, as for the pushed stream (same publisher, same rate).
fn mirror_stream(daemon: &Daemon, opts: &Options) -> anyhow::Result<(Histogram<u64>, Duration)> {
    const SLOTS: usize = 1 << 16;
    let sent_at: Arc<Vec<AtomicU64>> = Arc::new((0..SLOTS).map(|_| AtomicU64::new(0)).collect());
    let client = daemon.client(frametree::ipc::DEFAULT_SPIN)?;
    let names = Names::new(&daemon.root)?;
    let node = domain::node("frametree-bench-watch").map_err(anyhow::Error::msg)?;
    let changed =
        node.service_builder(&names.changed()).event().open().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let listener = changed.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let (root, stop, depth, sent_at) =
            (daemon.root.clone(), Arc::clone(&stop), opts.depth, Arc::clone(&sent_at));
        std::thread::spawn(move || -> anyhow::Result<()> {
            let mut p = PublisherBuilder::new().service(&root).takeover(true).build()?;
            // Newer than every stamp of the pushed phase before, so nothing looks like a clock jump.
            let mut k = 1_000_000i64;
            while !stop.load(Ordering::Relaxed) {
                sent_at[k as usize % SLOTS].store(monotonic_ns() as u64, Ordering::Relaxed);
                p.send_batch(&chain_at(depth, k))?;
                k += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(())
        })
    };
    let (leaf, mut last) = (frame(opts.depth), Stamp::ZERO);
    let mut h = histogram();
    let start = Instant::now();
    while still_measuring(start, opts.duration, &h) {
        listener.timed_wait(|_| {}, Duration::from_millis(200)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let Ok(t) = client.lookup("f0", &leaf, At::Latest) else { continue };
        if t.stamp > last {
            last = t.stamp;
            let k = (t.stamp.as_nanos() / 10_000_000) as usize;
            let sent = sent_at[k % SLOTS].load(Ordering::Relaxed) as i64;
            if sent > 0 {
                h.record((monotonic_ns() - sent).max(1) as u64)?;
            }
        }
    }
    let elapsed = start.elapsed();
    stop.store(true, Ordering::Relaxed);
    publisher.join().map_err(|_| anyhow::anyhow!("the publisher panicked"))??;
    Ok((h, elapsed))
}

/// One-way publish/subscribe of a stream-sized sample with an event wake-up, between two
/// threads: the floor of a pose stream's two hops.
fn raw_pubsub(duration: Duration) -> anyhow::Result<(Histogram<u64>, Duration)> {
    type Payload = frametree::wire::StreamSample;
    let root = format!("frametree-bench-{}-rawps", std::process::id());
    let names = Names::new(&root)?;
    let node = domain::node("frametree-bench-sub").map_err(anyhow::Error::msg)?;
    let service = node
        .service_builder(&names.updates())
        .publish_subscribe::<Payload>()
        .subscriber_max_buffer_size(64)
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let subscriber = service.subscriber_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let wake =
        node.service_builder(&names.daemon_wake()).event().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let listener = wake.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let sender = {
        let (stop, names) = (Arc::clone(&stop), names.clone());
        std::thread::spawn(move || -> anyhow::Result<()> {
            let node = domain::node("frametree-bench-pub").map_err(anyhow::Error::msg)?;
            let service = node
                .service_builder(&names.updates())
                .publish_subscribe::<Payload>()
                .open()
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            let publisher = service.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
            let (_wake, notifier) = wake_notifier(&node, &names)?;
            while !stop.load(Ordering::Relaxed) {
                let sample = Payload { cause_sent_ns: monotonic_ns(), ..Payload::default() };
                publisher.send_copy(sample).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                let _ = notifier.notify();
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(())
        })
    };
    let mut h = histogram();
    let start = Instant::now();
    while start.elapsed() < duration {
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        while let Ok(Some(sample)) = subscriber.receive() {
            h.record((monotonic_ns() - sample.payload().cause_sent_ns).max(1) as u64)?;
        }
    }
    let elapsed = start.elapsed();
    stop.store(true, Ordering::Relaxed);
    sender.join().map_err(|_| anyhow::anyhow!("the sender panicked"))??;
    Ok((h, elapsed))
}

fn ingest(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let daemon = Daemon::start("ingest", &[])?;
    for publishers in [1usize, 4] {
        step(&format!("ingest: {publishers} publisher(s)"));
        let measured = publish_for(&daemon, publishers, opts.duration, &publishers.to_string())?;
        report.throughputs.push(Throughput {
            name: format!("ingest, {publishers} publisher{}", if publishers == 1 { "" } else { "s" }),
            ..measured
        });
    }
    step("idle daemon");
    std::thread::sleep(Duration::from_millis(300));
    let cpu_before = daemon.process.cpu_time_with_children().unwrap_or_default();
    let idle = Duration::from_secs(2);
    std::thread::sleep(idle);
    let cpu = daemon.process.cpu_time_with_children().unwrap_or_default().saturating_sub(cpu_before);
    report.throughputs.push(Throughput {
        name: "idle daemon".to_owned(),
        per_second: 0.0,
        lost: 0,
        daemon_cores: cpu.as_secs_f64() / idle.as_secs_f64(),
    });
    Ok(())
}

fn fanout(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let daemon = Daemon::start("fanout", &[])?;
    daemon.fill(opts.depth)?;
    for clients in [1usize, 4, 16] {
        step(&format!("fan-out: {clients} client(s)"));
        let threads: Vec<_> = (0..clients)
            .map(|_| {
                let (root, duration, leaf) = (daemon.root.clone(), opts.duration, frame(opts.depth));
                std::thread::spawn(move || -> anyhow::Result<(Histogram<u64>, Duration)> {
                    let client = ClientBuilder::new().service(&root).build()?;
                    client.hello()?;
                    measure(duration, |i| {
                        Ok(client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?)
                    })
                })
            })
            .collect();
        let mut total = histogram();
        let mut elapsed = Duration::ZERO;
        for t in threads {
            let (h, e) = t.join().map_err(|_| anyhow::anyhow!("a client panicked"))??;
            total.add(&h)?;
            elapsed = elapsed.max(e);
        }
        report.latencies.push(Latency::of(
            &format!("fan-out, {clients} client{}", if clients == 1 { "" } else { "s" }),
            &total,
            elapsed,
        ));
    }
    Ok(())
}

fn in_process(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("in process: Buffer and its baseline");
    let buffer = Buffer::new();
    peers::fill_chain(&buffer, opts.depth, SAMPLES);
    let leaf = frame(opts.depth);
    let half = opts.duration / 2;
    let (h, t) = measure(half, |i| Ok(buffer.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?))?;
    report.latencies.push(Latency::of("in process, frametree Buffer", &h, t));
    let mut registry = match baseline::Registry::new() {
        Ok(registry) => registry,
        Err(e) => {
            eprintln!("frametree bench: in process: {e:#}");
            return Ok(());
        }
    };
    for k in 0..SAMPLES as i64 {
        for t in chain_at(opts.depth, k) {
            registry.add(&t, false)?;
        }
    }
    let (h, t) = measure(half, |i| registry.lookup("f0", &leaf, query_stamp(i)))?;
    report.latencies.push(Latency::of(&format!("in process, {}", baseline::LABEL), &h, t));
    Ok(())
}

/// Runs the chosen scenarios.
///
/// # Errors
/// A peer that does not start, or a failed operation (the run stops there).
pub fn run(opts: &Options) -> anyhow::Result<Report> {
    let all = [
        "lookup",
        "stream",
        "ingest",
        "fanout",
        "inprocess",
        "sporadic",
        "readers",
        "flood",
        "soak",
        "idle",
        "recovery",
        "stack",
        "depth",
        "frames",
        "batch",
        "rate",
    ];
    let chosen: Vec<&str> = all
        .iter()
        .copied()
        .filter(|s| opts.scenarios.is_empty() || opts.scenarios.iter().any(|c| c == s))
        .collect();
    for s in &opts.scenarios {
        anyhow::ensure!(all.contains(&s.as_str()), "unknown scenario {s:?} (known: {})", all.join(", "));
    }
    let steps: u64 = chosen
        .iter()
        .map(|s| match *s {
            "lookup" => 6,
            "sporadic" => 5,
            "readers" => 3,
            "stream" => 2,
            "ingest" => 3,
            "fanout" => 3,
            "flood" => 3,
            "soak" => 1,
            "stack" => super::stack::steps(opts),
            _ => 1,
        })
        .sum();
    let bar = if opts.progress { ProgressBar::new(steps) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let step = |what: &str| {
        bar.inc(1);
        bar.set_message(what.to_owned());
    };
    let mut report = Report {
        machine: format!(
            "{} cores, depth {}, {:?} per measurement",
            std::thread::available_parallelism().map_or(0, |n| n.get()),
            opts.depth,
            opts.duration
        ),
        ..Report::default()
    };
    for s in chosen {
        match s {
            "lookup" => lookups(opts, &mut report, &step)?,
            "stream" => streams(opts, &mut report, &step)?,
            "ingest" => ingest(opts, &mut report, &step)?,
            "fanout" => fanout(opts, &mut report, &step)?,
            "sporadic" => super::sporadic::sporadic(opts, &mut report, &step)?,
            "readers" => super::sporadic::readers(opts, &mut report, &step)?,
            "flood" => super::flood::run(opts, &mut report, &step)?,
            "soak" => super::soak::run(opts, &mut report, &step)?,
            "idle" => super::idle::run(opts, &mut report, &step)?,
            "recovery" => super::recovery::run(opts, &mut report, &step)?,
            "stack" => super::stack::run(opts, &mut report, &step)?,
            "depth" => super::growth::depth(opts, &mut report, &step)?,
            "frames" => super::growth::frames(opts, &mut report, &step)?,
            "batch" => super::growth::batch(opts, &mut report, &step)?,
            "rate" => super::growth::rate(opts, &mut report, &step)?,
            _ => in_process(opts, &mut report, &step)?,
        }
    }
    bar.finish_and_clear();
    report.judge(super::sporadic::judge);
    Ok(report)
}
