//! The `recovery` scenario: how long after its gateway dies (SIGKILL, what a damaged iceoryx2
//! file does to it) a daemon serves again the peers that were connected before — a publisher
//! kept by its application (its updates stored again), a client kept by its application (a
//! request answered again, with the client's default timeout) and a mirror reader (which must
//! never stop answering). Five deaths, each of a gateway that served for 11 s (the supervisor
//! restarts one that lived over 10 s at once; one that dies soon after it started waits 50 ms,
//! doubling to 2 s, so a lasting damage cannot make the daemon spin: not what this measures).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::{ClientBuilder, PublisherBuilder};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use hdrhistogram::Histogram;

use super::harness::Daemon;
use super::report::{Goal, Latency, Options, Report};

/// Gateway deaths measured.
const DEATHS: usize = 5;

/// How long each gateway serves steady traffic before it is killed.
const SERVED: Duration = Duration::from_secs(11);

/// The goal: served again within this after a gateway's death.
const GOAL: Duration = Duration::from_secs(1);

/// How long a round waits for the peers before it calls the daemon lost.
const GIVE_UP: Duration = Duration::from_secs(10);

fn odom(k: i64) -> StampedTransform {
    StampedTransform::new("odom", "base", Stamp::from_nanos(k), Se2::new(k as f64, 0.0, 0.0))
}

/// What one peer thread saw after each death: how long until it was served again.
type Served = std::sync::mpsc::Sender<Duration>;

/// The publisher's thread: one update a millisecond; after each death (its time in `killed`,
/// µs since `epoch`), how long until an update sent after it was stored (on the mirror).
fn publishing(
    root: &str,
    epoch: Instant,
    killed: &AtomicU64,
    stop: &AtomicBool,
    out: &Served,
) -> anyhow::Result<u64> {
    let mut publisher = PublisherBuilder::new().service(root).build()?;
    let mirror = ClientBuilder::new().service(root).build()?;
    let (mut k, mut seen, mut first_after) = (0i64, 0u64, None);
    while !stop.load(Ordering::Relaxed) {
        k += 1;
        // What a dead gateway swallowed the publisher counts lost; it goes on.
        let _ = publisher.send(&odom(k));
        let death = killed.load(Ordering::Acquire);
        if death != seen {
            (seen, first_after) = (death, Some(k));
        }
        if let Some(first) = first_after
            && mirror.lookup("odom", "base", At::Latest).is_ok_and(|t| t.stamp.as_nanos() >= first)
        {
            let _ = out.send(epoch.elapsed().saturating_sub(Duration::from_micros(seen)));
            first_after = None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(publisher.delivery().lost)
}

/// The client's thread: a request every millisecond; after each death, how long until one
/// is answered again (the client's default timeout).
fn requesting(
    root: &str,
    epoch: Instant,
    killed: &AtomicU64,
    stop: &AtomicBool,
    out: &Served,
) -> anyhow::Result<()> {
    let client = ClientBuilder::new().service(root).build()?;
    let mut seen = 0;
    let mut waiting = false;
    while !stop.load(Ordering::Relaxed) {
        let death = killed.load(Ordering::Acquire);
        if death != seen {
            (seen, waiting) = (death, true);
        }
        // Only an answer asked for after the death counts.
        let asked = epoch.elapsed();
        if client.stats().is_ok() && waiting && asked >= Duration::from_micros(seen) {
            let _ = out.send(epoch.elapsed().saturating_sub(Duration::from_micros(seen)));
            waiting = false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Runs the scenario.
///
/// # Errors
/// A daemon that does not start, or one whose peers are not served again within 10 s.
pub fn run(_opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("recovery: peers served again after the gateway's death");
    let daemon = Daemon::start("recovery", &[])?;
    let mirror = daemon.client(Duration::ZERO)?;
    let (epoch, killed, stop) = (Instant::now(), AtomicU64::new(0), AtomicBool::new(false));
    let (stored_tx, stored_rx) = std::sync::mpsc::channel();
    let (answered_tx, answered_rx) = std::sync::mpsc::channel();
    let (mut stored_again, mut answered_again) = (Histogram::<u64>::new(3)?, Histogram::<u64>::new(3)?);
    let (mut mirror_failures, mut answered_once) = (0u64, false);
    let root = daemon.root.clone();
    let lost = std::thread::scope(|scope| -> anyhow::Result<u64> {
        let publisher = scope.spawn(|| publishing(&root, epoch, &killed, &stop, &stored_tx));
        let client = scope.spawn(|| requesting(&root, epoch, &killed, &stop, &answered_tx));
        let result = (|| -> anyhow::Result<()> {
            // A mirror lookup a millisecond, all along (steady traffic and recovery alike);
            // failures count from the first answer on (before it nothing may be stored yet).
            let mut look = || match mirror.lookup("odom", "base", At::Latest) {
                Ok(_) => answered_once = true,
                Err(_) if answered_once => mirror_failures += 1,
                Err(_) => {}
            };
            for _ in 0..DEATHS {
                let steady = Instant::now();
                while steady.elapsed() < SERVED {
                    look();
                    std::thread::sleep(Duration::from_millis(1));
                }
                let gateway = crate::child::children_of(daemon.process.pid())
                    .first()
                    .copied()
                    .ok_or_else(|| anyhow::anyhow!("the daemon has no gateway"))?;
                let killed_at = Instant::now();
                killed.store(epoch.elapsed().as_micros() as u64, Ordering::Release);
                // SAFETY: kill(2) of the daemon's child; no memory is involved.
                anyhow::ensure!(
                    unsafe { libc::kill(gateway as i32, libc::SIGKILL) } == 0,
                    "cannot kill the gateway"
                );
                let (mut stored, mut answered) = (None, None);
                let (stored, answered) = loop {
                    if let (Some(s), Some(a)) = (stored, answered) {
                        break (s, a);
                    }
                    anyhow::ensure!(killed_at.elapsed() < GIVE_UP, "not served again within {GIVE_UP:?}");
                    look();
                    stored = stored.or_else(|| stored_rx.try_recv().ok());
                    answered = answered.or_else(|| answered_rx.try_recv().ok());
                    std::thread::sleep(Duration::from_millis(1));
                };
                stored_again.record(stored.as_nanos().max(1) as u64)?;
                answered_again.record(answered.as_nanos().max(1) as u64)?;
            }
            Ok(())
        })();
        stop.store(true, Ordering::Relaxed);
        let lost = publisher.join().map_err(|_| anyhow::anyhow!("the publisher thread panicked"))??;
        client.join().map_err(|_| anyhow::anyhow!("the client thread panicked"))??;
        result.map(|()| lost)
    })?;
    let elapsed = epoch.elapsed();
    // Its first request after the last death fails (it was the dead gateway's client); the next
    // is answered.
    let restarts = mirror.stats().or_else(|_| mirror.stats())?.0.gateway_restarts;
    report.latencies.push(Latency::of(
        "gateway death -> publisher's updates stored again",
        &stored_again,
        elapsed,
    ));
    report.latencies.push(Latency::of(
        "gateway death -> client's request answered again",
        &answered_again,
        elapsed,
    ));
    let worst = Duration::from_nanos(stored_again.max().max(answered_again.max()));
    report.goals.push(Goal {
        goal: format!(
            "peers served again within {GOAL:?} of a gateway's death, mirror lookups never failing"
        ),
        measured: format!(
            "{DEATHS} deaths ({restarts} restarts counted): stored again p50 {:.0} ms, max {:.0} ms; \
             answered again p50 {:.0} ms, max {:.0} ms; {mirror_failures} mirror lookups failed; \
             {lost} updates counted lost by the publisher",
            stored_again.value_at_quantile(0.5) as f64 / 1e6,
            stored_again.max() as f64 / 1e6,
            answered_again.value_at_quantile(0.5) as f64 / 1e6,
            answered_again.max() as f64 / 1e6,
        ),
        met: worst <= GOAL && mirror_failures == 0 && restarts as usize == DEATHS,
    });
    Ok(())
}
