//! The frame tree as rows, one per frame: the view model that `frametree frames`, `monitor`
//! and the web view share, built from the daemon's link statistics and owners, and the way a
//! stamp reads to a person ([`when`]).

use std::collections::BTreeMap;

use frametree::ipc::{LinkOwner, LinkStats};
use frametree::{LinkKind, Stamp};
use petgraph::graph::{DiGraph, NodeIndex};
use serde::Serialize;

/// One frame of the tree.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameRow {
    /// The frame.
    pub frame: String,
    /// Its parent (`None` for a root).
    pub parent: Option<String>,
    /// `static`, `dynamic` or `root`.
    pub kind: &'static str,
    /// Its publisher, 16 hex digits.
    pub publisher: Option<String>,
    /// Updates per second.
    pub rate_hz: f64,
    /// The newest stamp.
    pub newest_ns: Option<i64>,
    /// Now − newest stamp, for dynamic links.
    pub delay_ns: Option<i64>,
    /// Samples held.
    pub samples: u64,
    /// The owning publisher's name.
    pub owner: Option<String>,
    /// Whether the owner lives.
    pub owner_alive: Option<bool>,
    /// Since when the owner is alive (owns it) or dead.
    pub owner_since_ns: Option<i64>,
    /// The last publisher refused because another owns the link.
    pub contender: Option<String>,
    /// Updates refused to contenders.
    pub contended: u64,
}

impl FrameRow {
    /// A frame with no parent and nothing known of it yet.
    pub fn root(frame: String) -> FrameRow {
        FrameRow {
            frame,
            parent: None,
            kind: "root",
            publisher: None,
            rate_hz: 0.0,
            newest_ns: None,
            delay_ns: None,
            samples: 0,
            owner: None,
            owner_alive: None,
            owner_since_ns: None,
            contender: None,
            contended: 0,
        }
    }
}

/// A publisher id as printed.
pub fn publisher_name(id: u64) -> Option<String> {
    (id != 0).then(|| format!("{id:016x}"))
}

/// The rows of the tree: every link's child, and every root.
pub fn rows(links: &[LinkStats], now: Stamp) -> Vec<FrameRow> {
    let mut rows: BTreeMap<String, FrameRow> = BTreeMap::new();
    for l in links {
        let dynamic = l.info.kind == LinkKind::Dynamic;
        rows.insert(
            l.info.child.to_string(),
            FrameRow {
                parent: Some(l.info.parent.to_string()),
                kind: if dynamic { "dynamic" } else { "static" },
                publisher: publisher_name(l.publisher_id),
                rate_hz: l.rate_hz,
                newest_ns: Some(l.info.newest.as_nanos()),
                delay_ns: dynamic.then(|| now.nanos_since(l.info.newest)),
                samples: l.info.samples as u64,
                ..FrameRow::root(l.info.child.to_string())
            },
        );
    }
    for l in links {
        let parent = l.info.parent.to_string();
        rows.entry(parent.clone()).or_insert_with(|| FrameRow::root(parent));
    }
    rows.into_values().collect()
}

/// Fills in who owns each link.
pub fn add_owners(rows: &mut [FrameRow], owners: &[LinkOwner]) {
    for o in owners {
        let Some(row) = rows.iter_mut().find(|r| r.frame == o.child) else { continue };
        if let Some((_, name)) = &o.owner {
            row.owner = Some(name.clone());
            row.owner_alive = Some(o.alive);
            row.owner_since_ns = o.since.map(|s| s.as_nanos());
        }
        row.contender = o.contender.as_ref().map(|(_, name)| name.clone());
        row.contended = o.contended;
    }
}

/// The tree as a graph: an edge from each parent to each child.
pub fn graph(rows: &[FrameRow]) -> DiGraph<String, &'static str> {
    let mut g = DiGraph::new();
    let index: BTreeMap<&str, NodeIndex> =
        rows.iter().map(|r| (r.frame.as_str(), g.add_node(r.frame.clone()))).collect();
    for r in rows {
        if let Some(p) = &r.parent {
            g.add_edge(index[p.as_str()], index[r.frame.as_str()], r.kind);
        }
    }
    g
}

/// Nanoseconds as seconds, as printed.
pub fn seconds(ns: i64) -> String {
    format!("{:.3} s", ns as f64 * 1e-9)
}

/// Stamps before 2000 are not wall-clock times (a simulated clock, a static stored at 0).
const WALL_CLOCK_FROM_NS: i64 = 946_684_800_000_000_000;

/// A stamp as a person reads it: a wall-clock time in UTC and how long ago it was (or, for
/// stamps that are no wall-clock time, in seconds).
pub fn when(ns: i64, now: Stamp) -> String {
    if ns < WALL_CLOCK_FROM_NS {
        return format!("t = {}", seconds(ns));
    }
    let (secs, milli) = (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000) / 1_000_000);
    let (days, day_secs) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    let (hh, mm, ss) = (day_secs / 3600, day_secs % 3600 / 60, day_secs % 60);
    let age = now.as_nanos().saturating_sub(ns);
    let ago = if age >= 0 { format!("{} ago", seconds(age)) } else { format!("in {}", seconds(-age)) };
    format!("{y:04}-{m:02}-{d:02} {hh:02}:{mm:02}:{ss:02}.{milli:03} UTC, {ago}")
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Howard Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, i64, i64) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_read_as_utc_times_and_ages() {
        let now = Stamp::from_nanos(1_797_311_649_755_839_005);
        assert_eq!(when(1_797_311_649_505_839_005, now), "2026-12-15 05:14:09.505 UTC, 0.250 s ago");
        assert_eq!(when(1_797_311_650_755_839_005, now), "2026-12-15 05:14:10.755 UTC, in 1.000 s");
        assert_eq!(when(951_782_400_000_000_000, now).get(..10), Some("2000-02-29"), "a leap day");
        assert_eq!(when(1_500_000_000, now), "t = 1.500 s", "no wall-clock time");
    }
}
