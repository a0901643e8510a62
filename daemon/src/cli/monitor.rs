//! `frametree monitor [TARGET SOURCE]`: a live view of the daemon's links, refreshed in place,
//! as tf2_monitor: per link the update rate, the average and largest delay (arrival − stamp), the
//! publisher and its lost batches and refused updates; with a pair, the chain between them and
//! its net delay (now − the latest common time). Its header says how often the daemon's gateway
//! (its iceoryx2 child) was restarted and how many answers were lost with a dead one. Ctrl-C
//! ends it.

use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{ClientBuilder, ClientError, LinkStats};
use frametree::wire::{DaemonStats, PublisherRecord};
use frametree::{At, LinkKind, Stamp, TransformSource};

use super::Service;
use crate::frame_rows::publisher_name;
use frametree::ipc::LinkOwner;

/// Arguments of `frametree monitor`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// With SOURCE: show the chain from SOURCE to TARGET and its net delay.
    #[arg(requires = "source")]
    target: Option<String>,
    /// See TARGET.
    source: Option<String>,
    #[command(flatten)]
    service: Service,
    /// Seconds between refreshes.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    period: f64,
    /// Stop after this many refreshes (default: until Ctrl-C).
    #[arg(long, value_name = "N")]
    count: Option<u64>,
}

/// The chain of a pair, as the view shows it.
pub struct Chain {
    /// Target and source.
    pub pair: (String, String),
    /// The frames from source to target, or why not.
    pub frames: Result<Vec<String>, String>,
    /// The latest common time of the path, if any.
    pub latest: Option<Stamp>,
}

/// A stamp in UTC, as `frames` prints it (`t = … s` when it is no wall-clock time).
fn utc(t: Stamp) -> String {
    let when = crate::frame_rows::when(t.as_nanos(), t);
    when.split(", ").next().unwrap_or_default().to_owned()
}

fn ms(ns: i64) -> String {
    format!("{:.1} ms", ns as f64 / 1e6)
}

/// One refresh of the view.
pub fn render(
    links: &[LinkStats],
    daemon: &DaemonStats,
    publishers: &[PublisherRecord],
    owners: &[LinkOwner],
    chain: Option<&Chain>,
    now: Stamp,
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "frametree monitor at {}: {} links; gateway restarts {}, answers lost {}",
        utc(now),
        links.len(),
        daemon.gateway_restarts,
        daemon.gateway_lost_answers
    );
    if links.is_empty() {
        let _ = writeln!(out, "the frame tree is empty");
    } else {
        let _ = writeln!(
            out,
            "{:<32} {:<8} {:>9} {:>11} {:>11} {:<17} {:>6} {:>8}",
            "link (parent -> child)",
            "kind",
            "rate",
            "avg delay",
            "max delay",
            "publisher",
            "lost",
            "refused"
        );
    }
    for l in links {
        let name = format!("{} -> {}", l.info.parent, l.info.child);
        let publisher = publishers.iter().find(|p| p.publisher_id == l.publisher_id);
        let (kind, rate, avg, max) = match l.info.kind {
            LinkKind::Static => ("static", "-".to_owned(), "-".to_owned(), "-".to_owned()),
            LinkKind::Dynamic => {
                ("dynamic", format!("{:.1} Hz", l.rate_hz), ms(l.delay_avg_ns), ms(l.delay_max_ns))
            }
        };
        let _ = writeln!(
            out,
            "{:<32} {:<8} {:>9} {:>11} {:>11} {:<17} {:>6} {:>8}",
            name,
            kind,
            rate,
            avg,
            max,
            publisher
                .and_then(|p| p
                    .name
                    .decode()
                    .ok()
                    .filter(|n| !n.is_empty())
                    .map(|n| { if p.alive != 0 { n.to_owned() } else { format!("{n} (dead)") } }))
                .or_else(|| publisher_name(l.publisher_id))
                .unwrap_or_else(|| "-".to_owned()),
            publisher.map_or("-".to_owned(), |p| p.gaps.to_string()),
            publisher.map_or("-".to_owned(), |p| p.refused.to_string()),
        );
    }
    for o in owners {
        if let (Some((_, owner)), Some((_, contender))) = (&o.owner, &o.contender) {
            let _ = writeln!(
                out,
                "{}: owned by {owner}; {} updates refused from {contender}",
                o.child, o.contended
            );
        }
    }
    if let Some(c) = chain {
        let (target, source) = &c.pair;
        match &c.frames {
            Ok(frames) => {
                let _ = write!(out, "chain {source} -> {target}: {}", frames.join(" -> "));
                match c.latest {
                    Some(t) if t != Stamp::ZERO => {
                        let (delay, t) = (ms(now.nanos_since(t)), utc(t));
                        let _ = writeln!(out, "; net delay {delay} (latest common time {t})");
                    }
                    _ => out.push_str("; static all the way\n"),
                }
            }
            Err(why) => {
                let _ = writeln!(out, "chain {source} -> {target}: {why}");
            }
        }
    }
    out
}

/// Refreshes the view every period.
///
/// # Errors
/// No daemon (at start, or for good).
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.period.is_finite() && args.period > 0.0,
        "--period must be a positive number of seconds"
    );
    let client = ClientBuilder::new().service(&args.service.root).timeout(Duration::from_secs(1)).build()?;
    client.hello().context("cannot monitor")?;
    let live = std::io::stdout().is_terminal();
    let mut out = std::io::stdout().lock();
    let mut shown = 0u64;
    loop {
        let view = match (client.links(), client.stats()) {
            (Ok(links), Ok((daemon, publishers))) => {
                let chain = args.target.as_ref().zip(args.source.as_ref()).map(|(target, source)| Chain {
                    pair: (target.clone(), source.clone()),
                    frames: client.chain(target, source, At::Latest).map_err(|e| e.to_string()),
                    latest: client.lookup(target, source, At::Latest).ok().map(|t| t.stamp),
                });
                let owners = client.owners().unwrap_or_default();
                render(&links, &daemon, &publishers, &owners, chain.as_ref(), Stamp::now())
            }
            (Err(e @ ClientError::DaemonUnavailable { .. }), _)
            | (_, Err(e @ ClientError::DaemonUnavailable { .. })) => {
                format!("frametree monitor: {e}; waiting for it\n")
            }
            (Err(e), _) | (_, Err(e)) => format!("frametree monitor: {e}\n"),
        };
        if live {
            write!(out, "\x1b[H\x1b[2J{view}")?;
        } else {
            writeln!(out, "{view}")?;
        }
        out.flush()?;
        shown += 1;
        if args.count.is_some_and(|n| shown >= n) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_secs_f64(args.period));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::{LinkInfo, Se2};

    #[test]
    fn the_view_shows_rates_delays_publishers_and_the_chain() {
        let link = |parent: &str, child: &str, kind, publisher_id| LinkStats {
            info: LinkInfo {
                child: child.into(),
                parent: parent.into(),
                kind,
                samples: 3,
                oldest: None,
                newest: Stamp::from_nanos(9_000_000_000),
                value: Se2::identity(),
                inserts: 3,
                pruned: 0,
            },
            publisher_id,
            rate_hz: 49.5,
            received: None,
            delay_avg_ns: 1_500_000,
            delay_max_ns: 4_000_000,
        };
        let links = [link("map", "odom", LinkKind::Static, 0), link("odom", "base", LinkKind::Dynamic, 7)];
        let publishers = [PublisherRecord {
            publisher_id: 7,
            batches: 10,
            updates: 10,
            refused: 2,
            gaps: 1,
            ..PublisherRecord::default()
        }];
        let chain = Chain {
            pair: ("map".into(), "base".into()),
            frames: Ok(vec!["base".into(), "odom".into(), "map".into()]),
            latest: Some(Stamp::from_nanos(9_000_000_000)),
        };
        let daemon = DaemonStats { gateway_restarts: 3, gateway_lost_answers: 5, ..DaemonStats::default() };
        let view = render(&links, &daemon, &publishers, &[], Some(&chain), Stamp::from_nanos(9_020_000_000));
        assert!(
            view.lines().next().unwrap().ends_with("2 links; gateway restarts 3, answers lost 5"),
            "{view}"
        );
        let base = view.lines().find(|l| l.starts_with("odom -> base")).unwrap();
        for field in ["dynamic", "49.5 Hz", "1.5 ms", "4.0 ms", "0000000000000007", " 1 ", " 2"] {
            assert!(base.contains(field), "{field} in {base:?}");
        }
        assert!(view.lines().any(|l| l.starts_with("map -> odom") && l.contains("static")));
        assert!(view.contains("chain base -> map: base -> odom -> map; net delay 20.0 ms"), "{view}");
        assert!(view.contains("(latest common time t = 9.000 s)"), "{view}");
        let none = DaemonStats::default();
        let wall = render(&links, &none, &[], &[], None, Stamp::from_nanos(1_797_311_649_505_839_005));
        assert!(wall.starts_with("frametree monitor at 2026-12-15 05:14:09.505 UTC: 2 links"), "{wall}");
        assert!(render(&[], &none, &[], &[], None, Stamp::ZERO).contains("the frame tree is empty"));
    }

    #[test]
    fn contention_shows_both_publishers_and_a_dead_owner_says_so() {
        let links = [LinkStats {
            info: LinkInfo {
                child: "base".into(),
                parent: "odom".into(),
                kind: LinkKind::Dynamic,
                samples: 1,
                oldest: None,
                newest: Stamp::ZERO,
                value: Se2::identity(),
                inserts: 1,
                pruned: 0,
            },
            publisher_id: 7,
            rate_hz: 0.0,
            received: None,
            delay_avg_ns: 0,
            delay_max_ns: 0,
        }];
        let publishers = [PublisherRecord {
            publisher_id: 7,
            name: frametree::wire::WireName::new("wheels"),
            alive: 0,
            ..PublisherRecord::default()
        }];
        let owners = [LinkOwner {
            child: "base".into(),
            owner: Some((7, "wheels".into())),
            alive: false,
            since: None,
            contender: Some((8, "slam".into())),
            contended: 12,
        }];
        let view = render(&links, &DaemonStats::default(), &publishers, &owners, None, Stamp::ZERO);
        assert!(view.contains("wheels (dead)"), "{view}");
        assert!(view.contains("base: owned by wheels; 12 updates refused from slam"), "{view}");
    }
}
