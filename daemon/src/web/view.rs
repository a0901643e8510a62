//! What the web view shows, as data: a [`Snapshot`] of the daemon (its tree, the links table of
//! `monitor` with each link's newest value, the watched lookups), and the [`View`] one page
//! receives, cut from a snapshot for its fixed frame and lookup pair. Pure: no transport here,
//! so the shapes are unit-tested without a daemon.
//!
//! The plan view composes each link's newest value ([`poses_in`]): where every frame is by the
//! latest word of each link, from the one `links` answer of a poll, however many frames and
//! pages. The lookup box asks the daemon itself (`lookup(target, source, Latest)`: the latest
//! common time of the chain, as tf2 answers).

use std::collections::BTreeMap;
use std::sync::Arc;

use frametree::ipc::LinkStats;
use frametree::wire::PublisherRecord;
use frametree::{LinkKind, Se2, Stamp};
use serde::Serialize;

use crate::frame_rows::{FrameRow, publisher_name};
use crate::svg;

/// Whether the daemon answered the last poll.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DaemonState {
    /// It answered.
    pub up: bool,
    /// Why not, when it did not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// One row of the links table, as `monitor` prints it, plus the link's newest value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkRow {
    /// The parent frame.
    pub parent: String,
    /// The child frame.
    pub child: String,
    /// `static` or `dynamic`.
    pub kind: &'static str,
    /// Updates per second (dynamic links).
    pub rate_hz: Option<f64>,
    /// Mean delay (arrival − stamp) over the daemon's window, ms (dynamic links).
    pub delay_avg_ms: Option<f64>,
    /// Largest delay over that window, ms (dynamic links).
    pub delay_max_ms: Option<f64>,
    /// The publisher of the newest update, 16 hex digits.
    pub publisher: Option<String>,
    /// Batches of that publisher the daemon saw go missing.
    pub lost: Option<u64>,
    /// Updates of that publisher the daemon refused.
    pub refused: Option<u64>,
    /// The newest stamp, ns.
    pub newest_ns: i64,
    /// The newest `parent_from_child`.
    pub pose: Pose,
}

impl LinkRow {
    /// A row of a link's value alone: no rates, delays or publisher (tests, recordings).
    pub(crate) fn bare(parent: &str, child: &str, kind: &'static str, pose: Se2, newest_ns: i64) -> LinkRow {
        LinkRow {
            parent: parent.into(),
            child: child.into(),
            kind,
            rate_hz: None,
            delay_avg_ms: None,
            delay_max_ms: None,
            publisher: None,
            lost: None,
            refused: None,
            newest_ns,
            pose: Pose::from(&pose),
        }
    }
}

/// A planar pose: x, y (metres), θ (radians, in (-π, π]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// θ, radians.
    pub theta: f64,
}

impl From<&Se2> for Pose {
    fn from(t: &Se2) -> Pose {
        Pose { x: t.x(), y: t.y(), theta: t.theta() }
    }
}

/// A frame's pose in a fixed frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FramePose {
    /// The frame.
    pub frame: String,
    /// `fixed_from_frame`.
    pub pose: Pose,
    /// The stamp of the answer, ns (0: static all the way).
    pub stamp_ns: i64,
}

/// The answer of a watched lookup.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Lookup {
    /// The target frame.
    pub target: String,
    /// The source frame.
    pub source: String,
    /// `target_from_source`, when it could be looked up.
    pub pose: Option<Pose>,
    /// Its homogeneous 3×3 matrix, row major.
    pub matrix: Option<[[f64; 3]; 3]>,
    /// The stamp of the answer, ns.
    pub stamp_ns: Option<i64>,
    /// Why it could not be looked up.
    pub error: Option<String>,
}

impl Lookup {
    /// The answer of `lookup(target, source)`: a transform, or why not.
    pub fn new(target: &str, source: &str, answer: Result<(Se2, Stamp), String>) -> Lookup {
        let (pose, matrix, stamp_ns, error) = match answer {
            Ok((t, stamp)) => (Some(Pose::from(&t)), Some(matrix(&t)), Some(stamp.as_nanos()), None),
            Err(e) => (None, None, None, Some(e)),
        };
        Lookup { target: target.to_owned(), source: source.to_owned(), pose, matrix, stamp_ns, error }
    }
}

/// The homogeneous matrix of a planar transform, row major: `[[c, -s, x], [s, c, y], [0, 0, 1]]`.
///
/// ```
/// use frametree::Se2;
/// use frametree_daemon::web::view::matrix;
/// let m = matrix(&Se2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
/// assert!((m[0][1] + 1.0).abs() < 1e-12 && (m[1][0] - 1.0).abs() < 1e-12);
/// assert_eq!((m[0][2], m[1][2], m[2]), (1.0, 2.0, [0.0, 0.0, 1.0]));
/// ```
pub fn matrix(t: &Se2) -> [[f64; 3]; 3] {
    let (c, s) = (t.theta().cos(), t.theta().sin());
    [[c, -s, t.x()], [s, c, t.y()], [0.0, 0.0, 1.0]]
}

/// A lookup pair: (target, source).
pub type Pair = (String, String);

/// Everything the web view knows about the daemon after one poll.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Whether a poll made it (`false` only for the placeholder before the first poll).
    pub polled: bool,
    /// The daemon's service root.
    pub service: Arc<str>,
    /// Whether the daemon answered.
    pub daemon: DaemonState,
    /// Every frame, as `frames --json` lists them (its `delay_ns` left out: see [`View`]).
    pub frames: Vec<FrameRow>,
    /// The links table.
    pub links: Vec<LinkRow>,
    /// The tree drawn as `frames --svg` draws it, with each link's kind, rate and delay.
    pub tree_svg: Arc<str>,
    /// The default fixed frame: the root of the largest tree.
    pub default_fixed: Option<String>,
    /// The watched lookups.
    pub lookups: BTreeMap<Pair, Lookup>,
}

impl Snapshot {
    /// The state when the daemon does not answer (`polled` false: before the first poll).
    pub fn unavailable(service: &str, reason: String) -> Snapshot {
        Snapshot {
            polled: true,
            service: Arc::from(service),
            daemon: DaemonState { up: false, reason: Some(reason) },
            frames: Vec::new(),
            links: Vec::new(),
            tree_svg: Arc::from(""),
            default_fixed: None,
            lookups: BTreeMap::new(),
        }
    }

    /// Whether it holds the lookup `pair` (if any), or the daemon was polled and did not answer.
    pub fn answers(&self, pair: Option<&Pair>) -> bool {
        self.polled && (!self.daemon.up || pair.is_none_or(|p| self.lookups.contains_key(p)))
    }
}

/// The rows of the links table: each link with its publisher's counters, as `monitor` shows.
pub fn link_rows(links: &[LinkStats], publishers: &[PublisherRecord]) -> Vec<LinkRow> {
    let ms = |ns: i64| ns as f64 / 1e6;
    let mut rows: Vec<LinkRow> = links
        .iter()
        .map(|l| {
            let publisher = publishers.iter().find(|p| p.publisher_id == l.publisher_id);
            let dynamic = l.info.kind == LinkKind::Dynamic;
            LinkRow {
                parent: l.info.parent.to_string(),
                child: l.info.child.to_string(),
                kind: if dynamic { "dynamic" } else { "static" },
                rate_hz: dynamic.then_some(l.rate_hz),
                delay_avg_ms: dynamic.then(|| ms(l.delay_avg_ns)),
                delay_max_ms: dynamic.then(|| ms(l.delay_max_ns)),
                publisher: publisher_name(l.publisher_id),
                lost: publisher.map(|p| p.gaps),
                refused: publisher.map(|p| p.refused),
                newest_ns: l.info.newest.as_nanos(),
                pose: Pose::from(&l.info.value),
            }
        })
        .collect();
    rows.sort_by(|a, b| (&a.parent, &a.child).cmp(&(&b.parent, &b.child)));
    rows
}

/// The root of the largest tree (ties: the first by name).
pub fn default_fixed(frames: &[FrameRow]) -> Option<String> {
    let root_of = |start: &str| {
        let mut frame = start;
        // Bounded by the number of frames, should the rows hold a loop.
        for _ in 0..=frames.len() {
            match frames.iter().find(|r| r.frame == frame).and_then(|r| r.parent.as_deref()) {
                Some(parent) => frame = parent,
                None => break,
            }
        }
        frame.to_owned()
    };
    let mut sizes: BTreeMap<String, usize> = BTreeMap::new();
    for r in frames {
        *sizes.entry(root_of(&r.frame)).or_default() += 1;
    }
    let largest = sizes.values().copied().max()?;
    sizes.into_iter().find(|(_, n)| *n == largest).map(|(root, _)| root)
}

/// The tree picture: each frame with its link's kind, rate and delay, as `frames --svg` draws.
pub fn tree_svg(title: &str, frames: &[FrameRow]) -> String {
    let nodes: Vec<svg::Node<'_>> = frames
        .iter()
        .map(|r| svg::Node {
            name: &r.frame,
            parent: r.parent.as_deref(),
            note: match (r.kind, r.delay_ns) {
                ("dynamic", Some(d)) => format!("{:.0} Hz · {:.0} ms", r.rate_hz, d as f64 / 1e6),
                ("dynamic", None) => format!("{:.0} Hz", r.rate_hz),
                (other, _) => other.to_owned(),
            },
        })
        .collect();
    svg::tree(title, &nodes)
}

/// Every frame's pose in `fixed`, composed from the links' newest values: `fixed_from_frame`
/// for each frame of `fixed`'s tree, stamped with the oldest newest stamp of the dynamic links
/// on their ways to the root (0: static all the way).
///
/// # Errors
/// When `fixed` is no frame of the tree.
pub fn poses_in(fixed: &str, links: &[LinkRow]) -> Result<Vec<FramePose>, String> {
    let parent = |frame: &str| links.iter().find(|l| l.child == frame);
    // root_from_frame, the root, and the oldest dynamic stamp on the way (bounded: no loops).
    let up = |frame: &str| {
        let (mut t, mut at, mut stamp) = (Se2::identity(), frame.to_owned(), i64::MAX);
        for _ in 0..=links.len() {
            let Some(l) = parent(&at) else { break };
            t = Se2::new(l.pose.x, l.pose.y, l.pose.theta) * t;
            if l.kind == "dynamic" {
                stamp = stamp.min(l.newest_ns);
            }
            at.clone_from(&l.parent);
        }
        (t, at, stamp)
    };
    let mut frames: Vec<&str> = links.iter().flat_map(|l| [l.parent.as_str(), l.child.as_str()]).collect();
    frames.sort_unstable();
    frames.dedup();
    if frames.binary_search(&fixed).is_err() {
        return Err(format!("no frame {fixed:?} in the tree"));
    }
    let (root_from_fixed, root, fixed_stamp) = up(fixed);
    let fixed_from_root = root_from_fixed.inverse();
    Ok(frames
        .into_iter()
        .filter_map(|f| {
            let (root_from_f, r, stamp) = up(f);
            (r == root).then(|| {
                let stamp = stamp.min(fixed_stamp);
                FramePose {
                    frame: f.to_owned(),
                    pose: Pose::from(&(fixed_from_root * root_from_f)),
                    stamp_ns: if stamp == i64::MAX { 0 } else { stamp },
                }
            })
        })
        .collect())
}

/// What one page asks for: its fixed frame (default: the snapshot's) and a lookup pair.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Interest {
    /// The fixed frame of the plan view.
    pub fixed: Option<String>,
    /// The lookup box's (target, source).
    pub pair: Option<Pair>,
}

/// What one page receives.
#[derive(Debug, Serialize)]
pub struct View<'a> {
    /// Messages sent on this connection before this one.
    pub seq: u64,
    /// The daemon's service root.
    pub service: &'a str,
    /// The system clock when the message was cut, ns.
    pub now_ns: i64,
    /// Whether the daemon answers.
    pub daemon: &'a DaemonState,
    /// Every frame.
    pub frames: &'a [FrameRow],
    /// The links table.
    pub links: &'a [LinkRow],
    /// The tree picture, when it changed since the last message on this connection.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tree_svg: Option<&'a str>,
    /// The fixed frame of `poses`.
    pub fixed: Option<&'a str>,
    /// Every frame's pose in `fixed`.
    pub poses: Vec<FramePose>,
    /// Why `poses` is empty, when it is for a reason.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poses_error: Option<String>,
    /// The lookup box's answer.
    pub lookup: Option<&'a Lookup>,
}

/// Cuts the view of one page from a snapshot.
pub fn view<'a>(
    snapshot: &'a Snapshot,
    interest: &'a Interest,
    seq: u64,
    with_tree: bool,
    now: Stamp,
) -> View<'a> {
    let fixed = interest.fixed.as_deref().or(snapshot.default_fixed.as_deref());
    let (poses, poses_error) = match fixed.map(|f| poses_in(f, &snapshot.links)) {
        Some(Ok(poses)) => (poses, None),
        Some(Err(e)) => (Vec::new(), Some(e)),
        None => (Vec::new(), None),
    };
    View {
        seq,
        service: &snapshot.service,
        now_ns: now.as_nanos(),
        daemon: &snapshot.daemon,
        frames: &snapshot.frames,
        links: &snapshot.links,
        tree_svg: with_tree.then_some(&*snapshot.tree_svg),
        fixed,
        poses,
        poses_error,
        lookup: interest.pair.as_ref().and_then(|p| snapshot.lookups.get(p)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::LinkInfo;

    fn link(parent: &str, child: &str, kind: LinkKind, publisher_id: u64) -> LinkStats {
        LinkStats {
            info: LinkInfo {
                child: child.into(),
                parent: parent.into(),
                kind,
                samples: 1,
                oldest: None,
                newest: Stamp::from_nanos(5),
                value: Se2::new(1.0, 2.0, 0.5),
                inserts: 1,
                pruned: 0,
            },
            publisher_id,
            rate_hz: 50.0,
            received: None,
            delay_avg_ns: 2_000_000,
            delay_max_ns: 7_500_000,
        }
    }

    #[test]
    fn the_links_table_has_monitors_columns_and_the_publishers_counters() {
        let links = [link("odom", "base", LinkKind::Dynamic, 7), link("map", "odom", LinkKind::Static, 0)];
        let publishers = [PublisherRecord {
            publisher_id: 7,
            batches: 9,
            updates: 9,
            refused: 3,
            gaps: 2,
            ..Default::default()
        }];
        let rows = link_rows(&links, &publishers);
        assert_eq!((rows[0].parent.as_str(), rows[0].kind, rows[0].rate_hz), ("map", "static", None));
        let base = &rows[1];
        assert_eq!((base.rate_hz, base.delay_avg_ms, base.delay_max_ms), (Some(50.0), Some(2.0), Some(7.5)));
        assert_eq!((base.lost, base.refused), (Some(2), Some(3)));
        assert_eq!(base.publisher.as_deref(), Some("0000000000000007"));
        assert!((base.pose.theta - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_default_fixed_frame_is_the_root_of_the_largest_tree() {
        let rows = crate::frame_rows::rows(
            &[
                link("a", "b", LinkKind::Static, 0),
                link("map", "odom", LinkKind::Static, 0),
                link("odom", "base", LinkKind::Dynamic, 1),
            ],
            Stamp::from_nanos(10),
        );
        assert_eq!(default_fixed(&rows).as_deref(), Some("map"));
        assert_eq!(default_fixed(&[]), None);
        let svg = tree_svg("t", &rows);
        assert!(svg.contains(">50 Hz · 0 ms<") && svg.contains(">static<"), "{svg}");
    }

    #[test]
    fn poses_in_a_fixed_frame_compose_the_links_newest_values() {
        let row = LinkRow::bare;
        let (map_from_odom, odom_from_base, base_from_laser) =
            (Se2::new(1.0, 0.5, 0.3), Se2::new(2.0, -1.0, 2.5), Se2::new(0.25, 0.0, 0.0));
        let links = [
            row("map", "odom", "static", map_from_odom, 1),
            row("odom", "base", "dynamic", odom_from_base, 70),
            row("base", "laser", "static", base_from_laser, 2),
            row("dock", "charger", "static", Se2::identity(), 3),
        ];
        let close = |p: &Pose, t: &Se2| {
            (p.x - t.x()).abs() < 1e-12 && (p.y - t.y()).abs() < 1e-12 && (p.theta - t.theta()).abs() < 1e-12
        };
        let in_map = poses_in("map", &links).unwrap();
        let names: Vec<&str> = in_map.iter().map(|p| p.frame.as_str()).collect();
        assert_eq!(names, ["base", "laser", "map", "odom"], "only the frames of map's tree");
        let laser = in_map.iter().find(|p| p.frame == "laser").unwrap();
        assert!(close(&laser.pose, &(map_from_odom * odom_from_base * base_from_laser)), "{laser:?}");
        assert_eq!(laser.stamp_ns, 70);
        assert_eq!(in_map.iter().find(|p| p.frame == "odom").unwrap().stamp_ns, 0, "static all the way");

        let in_laser = poses_in("laser", &links).unwrap();
        let map = in_laser.iter().find(|p| p.frame == "map").unwrap();
        assert!(close(&map.pose, &(map_from_odom * odom_from_base * base_from_laser).inverse()), "{map:?}");
        let me = in_laser.iter().find(|p| p.frame == "laser").unwrap();
        assert!(close(&me.pose, &Se2::identity()));
        assert_eq!(poses_in("nowhere", &links).unwrap_err(), "no frame \"nowhere\" in the tree");
    }

    #[test]
    fn a_view_takes_the_pages_fixed_frame_and_pair_or_the_defaults() {
        let mut s = Snapshot::unavailable("r", "x".into());
        s.daemon = DaemonState { up: true, reason: None };
        s.default_fixed = Some("map".into());
        s.links = link_rows(&[link("map", "odom", LinkKind::Static, 0)], &[]);
        let pair = ("map".to_owned(), "odom".to_owned());
        s.lookups
            .insert(pair.clone(), Lookup::new("map", "odom", Ok((Se2::new(1.0, 0.0, 0.0), Stamp::ZERO))));

        let default = Interest::default();
        let v = view(&s, &default, 3, false, Stamp::ZERO);
        assert_eq!((v.fixed, v.poses.len(), v.lookup.is_none(), v.tree_svg), (Some("map"), 2, true, None));
        let json = serde_json::to_value(&v).unwrap();
        assert!(json.get("tree_svg").is_none() && json["seq"] == 3, "{json}");

        let asked = Interest { fixed: Some("base".into()), pair: Some(pair.clone()) };
        let v = view(&s, &asked, 0, true, Stamp::ZERO);
        assert_eq!(
            (v.poses.len(), v.poses_error.as_deref(), v.tree_svg),
            (0, Some("no frame \"base\" in the tree"), Some(""))
        );
        assert_eq!(v.lookup.unwrap().matrix.unwrap()[0][2], 1.0);
        assert!(s.answers(Some(&pair)) && !s.answers(Some(&("a".into(), "b".into()))));
        let mut placeholder = Snapshot::unavailable("r", "not yet".into());
        assert!(placeholder.answers(Some(&pair)));
        placeholder.polled = false;
        assert!(!placeholder.answers(None));
    }
}
