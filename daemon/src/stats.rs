//! The daemon's counters: per publisher (batches, updates, refusals, sequence gaps), per link
//! (who feeds it, how fast, when it was last heard from), and in total. Pure bookkeeping.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use frametree::FrameName;
use frametree::wire::{DaemonStats, PublisherRecord, UpdateHeader};

/// How long a rate is measured over.
pub const RATE_WINDOW: Duration = Duration::from_secs(1);

#[derive(Clone, Debug, Default)]
struct Publisher {
    record: PublisherRecord,
    next_seq: Option<u64>,
    /// The last refusal, for the log.
    last_refusal: Option<String>,
    refused_reported: u64,
    gaps_reported: u64,
}

/// How one link is fed.
#[derive(Clone, Debug)]
pub struct Feed {
    /// The publisher of the newest update (0: a request or the state file).
    pub publisher_id: u64,
    /// Updates per second over the last full window.
    pub rate_hz: f64,
    /// When the newest update arrived (system clock, ns).
    pub received_ns: i64,
    /// Mean delay (arrival − stamp) over the last full window, ns.
    pub delay_avg_ns: i64,
    /// Largest delay over the last full window, ns.
    pub delay_max_ns: i64,
    window_start: Instant,
    window_count: u64,
    window_delay_sum: i128,
    window_delay_max: i64,
}

impl Feed {
    fn close_window(&mut self, now: Instant) {
        let elapsed = now.duration_since(self.window_start);
        self.rate_hz = self.window_count as f64 / elapsed.as_secs_f64();
        if self.window_count > 0 {
            self.delay_avg_ns = (self.window_delay_sum / i128::from(self.window_count)) as i64;
            self.delay_max_ns = self.window_delay_max;
        }
        self.window_start = now;
        self.window_count = 0;
        self.window_delay_sum = 0;
        self.window_delay_max = i64::MIN;
    }
}

/// Every counter of the daemon.
#[derive(Debug, Default)]
pub struct Stats {
    /// The totals.
    pub totals: DaemonStats,
    publishers: HashMap<u64, Publisher>,
    feeds: HashMap<FrameName, Feed>,
}

/// What the log should say about a publisher since the last report.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Trouble {
    /// The publisher.
    pub publisher_id: u64,
    /// New refused updates.
    pub refused: u64,
    /// New lost batches.
    pub gaps: u64,
    /// The last refusal.
    pub last_refusal: Option<String>,
}

impl Stats {
    /// Counts a batch; returns how many batches went missing before it.
    pub fn on_batch(&mut self, header: &UpdateHeader, updates: usize) -> u64 {
        let p = self.publishers.entry(header.publisher_id).or_insert_with(|| {
            self.totals.publishers += 1;
            Publisher {
                record: PublisherRecord { publisher_id: header.publisher_id, ..PublisherRecord::default() },
                ..Publisher::default()
            }
        });
        let gap = match p.next_seq {
            Some(expected) if header.seq > expected => header.seq - expected,
            // The first batch seen, or a restarted publisher numbering anew.
            _ => 0,
        };
        // Sequence numbers come from another process: nothing it sends may overflow a counter.
        p.next_seq = Some(header.seq.wrapping_add(1));
        p.record.batches += 1;
        p.record.updates = p.record.updates.saturating_add(updates as u64);
        p.record.gaps = p.record.gaps.saturating_add(gap);
        self.totals.batches += 1;
        self.totals.updates = self.totals.updates.saturating_add(updates as u64);
        self.totals.gaps = self.totals.gaps.saturating_add(gap);
        gap
    }

    /// Counts an update the buffer refused.
    pub fn on_refused(&mut self, publisher_id: u64, why: &dyn std::fmt::Display) {
        self.totals.refused += 1;
        if let Some(p) = self.publishers.get_mut(&publisher_id) {
            p.record.refused += 1;
            if p.last_refusal.is_none() || p.record.refused - p.refused_reported == 1 {
                p.last_refusal = Some(why.to_string());
            }
        }
    }

    /// Counts an update of `child`, stamped `stamp_ns`, that the buffer stored at `now`
    /// (`wall_ns` on the system clock: the delay is `wall_ns − stamp_ns`, meaningful when the
    /// publisher stamps with the system clock).
    pub fn on_stored(&mut self, child: &str, publisher_id: u64, stamp_ns: i64, now: Instant, wall_ns: i64) {
        let delay = wall_ns.saturating_sub(stamp_ns);
        let feed = match self.feeds.get_mut(child) {
            Some(feed) => feed,
            None => {
                let feed = Feed {
                    publisher_id,
                    rate_hz: 0.0,
                    received_ns: wall_ns,
                    delay_avg_ns: delay,
                    delay_max_ns: delay,
                    window_start: now,
                    window_count: 0,
                    window_delay_sum: 0,
                    window_delay_max: i64::MIN,
                };
                self.feeds.insert(FrameName::new(child), feed);
                return;
            }
        };
        feed.publisher_id = publisher_id;
        feed.received_ns = wall_ns;
        feed.window_count += 1;
        feed.window_delay_sum += i128::from(delay);
        feed.window_delay_max = feed.window_delay_max.max(delay);
        if now.duration_since(feed.window_start) >= RATE_WINDOW {
            feed.close_window(now);
        }
    }

    /// Ages the rates of links that stopped: a link silent for a whole window reports 0 Hz.
    pub fn tick(&mut self, now: Instant) {
        for feed in self.feeds.values_mut() {
            if now.duration_since(feed.window_start) >= 2 * RATE_WINDOW {
                feed.close_window(now);
            }
        }
    }

    /// Forgets the publishers `keep` says no to (the rules forgot them: their table is bounded).
    pub fn retain_publishers(&mut self, keep: impl Fn(u64) -> bool) {
        self.publishers.retain(|id, _| keep(*id));
    }

    /// Forgets how the links `keep` says no to were fed (they were removed).
    pub fn retain_feeds(&mut self, keep: impl Fn(&str) -> bool) {
        self.feeds.retain(|child, _| keep(child));
    }

    /// How `child` is fed, if it ever was.
    pub fn feed(&self, child: &str) -> Option<&Feed> {
        self.feeds.get(child)
    }

    /// Every publisher's counters, by id.
    pub fn publishers(&self) -> Vec<PublisherRecord> {
        let mut list: Vec<PublisherRecord> = self.publishers.values().map(|p| p.record).collect();
        list.sort_by_key(|p| p.publisher_id);
        list
    }

    /// Publishers with refusals or gaps not reported yet (and marks them reported).
    pub fn take_trouble(&mut self) -> Vec<Trouble> {
        let mut out = Vec::new();
        for p in self.publishers.values_mut() {
            let refused = p.record.refused - p.refused_reported;
            let gaps = p.record.gaps - p.gaps_reported;
            if refused > 0 || gaps > 0 {
                out.push(Trouble {
                    publisher_id: p.record.publisher_id,
                    refused,
                    gaps,
                    last_refusal: p.last_refusal.take(),
                });
                p.refused_reported = p.record.refused;
                p.gaps_reported = p.record.gaps;
            }
        }
        out.sort_by_key(|t| t.publisher_id);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(publisher_id: u64, seq: u64) -> UpdateHeader {
        UpdateHeader { publisher_id, seq, ..UpdateHeader::default() }
    }

    #[test]
    fn gaps_in_sequence_numbers_are_counted_per_publisher() {
        let mut s = Stats::default();
        assert_eq!(s.on_batch(&header(7, 0), 3), 0);
        assert_eq!(s.on_batch(&header(7, 1), 1), 0);
        assert_eq!(s.on_batch(&header(7, 5), 1), 3);
        assert_eq!(s.on_batch(&header(9, 100), 1), 0, "a late joiner starts where it is");
        assert_eq!(s.on_batch(&header(7, 0), 1), 0, "a restarted publisher numbers anew");
        assert_eq!((s.totals.batches, s.totals.updates, s.totals.gaps, s.totals.publishers), (5, 7, 3, 2));
        let trouble = s.take_trouble();
        assert_eq!(trouble, [Trouble { publisher_id: 7, refused: 0, gaps: 3, last_refusal: None }]);
        assert!(s.take_trouble().is_empty(), "reported once");
    }

    #[test]
    fn hostile_sequence_numbers_overflow_nothing() {
        let mut s = Stats::default();
        s.on_batch(&header(5, 0), 1);
        assert_eq!(s.on_batch(&header(5, u64::MAX), 1), u64::MAX - 1);
        assert_eq!(s.on_batch(&header(5, 0), 1), 0, "after the largest number comes 0");
        assert_eq!(s.on_batch(&header(5, u64::MAX), 1), u64::MAX - 1);
        assert_eq!(s.totals.gaps, u64::MAX, "saturated, not wrapped");
    }

    #[test]
    fn refusals_keep_the_first_reason_until_reported() {
        let mut s = Stats::default();
        s.on_batch(&header(1, 0), 2);
        s.on_refused(1, &"loop");
        s.on_refused(1, &"too old");
        let t = s.take_trouble();
        assert_eq!((t[0].refused, t[0].last_refusal.as_deref()), (2, Some("loop")));
        s.on_refused(1, &"self");
        assert_eq!(s.take_trouble()[0].last_refusal.as_deref(), Some("self"));
    }

    #[test]
    fn rates_are_measured_per_window() {
        let mut s = Stats::default();
        let t0 = Instant::now();
        for i in 0..=100 {
            s.on_stored("base", 3, 0, t0 + Duration::from_millis(10 * i), 5_000 + i as i64 * 10);
        }
        let feed = s.feed("base").unwrap();
        assert!((feed.rate_hz - 100.0).abs() < 1.0, "{}", feed.rate_hz);
        assert_eq!((feed.delay_avg_ns, feed.delay_max_ns), (5_505, 6_000), "delays of updates 1..=100");
        s.tick(t0 + Duration::from_secs(4));
        assert_eq!(s.feed("base").unwrap().rate_hz, 0.0, "a silent link reports 0 Hz");
    }
}
