//! The `recovery` scenario: how long after its gateway dies (SIGKILL, what a damaged iceoryx2
//! file does to it) a daemon serves again the peers that were connected before — a publisher
//! kept by its application (its updates stored again), a client kept by its application (a
//! request answered again, with the client's default timeout) and a mirror reader (which must
//! never stop answering). Ten deaths in a row, each after a second of steady traffic.

use std::time::{Duration, Instant};

use frametree::ipc::{ClientBuilder, PublisherBuilder};
use frametree::{At, Se2, Stamp, StampedTransform};
use hdrhistogram::Histogram;

use super::harness::Daemon;
use super::report::{Goal, Latency, Options, Report};

/// Gateway deaths measured.
const DEATHS: usize = 10;

/// The goal: served again within this after a gateway's death.
const GOAL: Duration = Duration::from_secs(1);

/// How long a round waits for the peers before it calls the daemon lost.
const GIVE_UP: Duration = Duration::from_secs(10);

fn odom(k: i64) -> StampedTransform {
    StampedTransform::new("odom", "base", Stamp::from_nanos(k), Se2::new(k as f64, 0.0, 0.0))
}

/// Runs the scenario.
///
/// # Errors
/// A daemon that does not start, or one whose peers are not served again within 10 s.
pub fn run(_opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("recovery: peers served again after the gateway's death");
    let daemon = Daemon::start("recovery", &[])?;
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build()?;
    let requests = ClientBuilder::new().service(&daemon.root).build()?;
    let mirror = daemon.client(Duration::ZERO)?;
    let (mut stored_again, mut answered_again) = (Histogram::<u64>::new(3)?, Histogram::<u64>::new(3)?);
    let (mut mirror_failures, mut k) = (0u64, 0i64);
    let start = Instant::now();
    for _ in 0..DEATHS {
        // A second of steady traffic: one update a millisecond, each stored.
        let steady = Instant::now();
        while steady.elapsed() < Duration::from_secs(1) {
            k += 1;
            publisher.send(&odom(k))?;
            std::thread::sleep(Duration::from_millis(1));
        }
        publisher.flush()?;
        let gateway = crate::child::children_of(daemon.process.pid())
            .first()
            .copied()
            .ok_or_else(|| anyhow::anyhow!("the daemon has no gateway"))?;
        let killed_at = Instant::now();
        let first_after = k + 1;
        // SAFETY: kill(2) of the daemon's child; no memory is involved.
        anyhow::ensure!(unsafe { libc::kill(gateway as i32, libc::SIGKILL) } == 0, "cannot kill the gateway");
        let (mut stored, mut answered) = (None, None);
        while stored.is_none() || answered.is_none() {
            anyhow::ensure!(killed_at.elapsed() < GIVE_UP, "not served again within {GIVE_UP:?}");
            k += 1;
            // What the dead gateway swallowed the publisher counts lost; it goes on.
            let _ = publisher.send(&odom(k));
            match mirror.lookup("odom", "base", At::Latest) {
                Ok(t) if stored.is_none() && t.stamp.as_nanos() >= first_after => {
                    stored = Some(killed_at.elapsed())
                }
                Ok(_) => {}
                Err(_) => mirror_failures += 1,
            }
            if answered.is_none() && requests.stats().is_ok() {
                answered = Some(killed_at.elapsed());
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        stored_again.record(stored.unwrap_or_default().as_nanos() as u64)?;
        answered_again.record(answered.unwrap_or_default().as_nanos() as u64)?;
    }
    let elapsed = start.elapsed();
    let (restarts, lost) = (requests.stats()?.0.gateway_restarts, publisher.delivery().lost);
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
