//! `frametree frames`: the daemon's frame tree, as indented text (default), JSON, Graphviz DOT
//! or an SVG picture drawn by frametree itself.
//!
//! The JSON document (`--json`), one object:
//! ```text
//! { "now_ns": i64,                       // the system clock when the tree was read
//!   "frames": [ { "frame": str, "parent": str | null,
//!                 "kind": "static" | "dynamic" | "root",
//!                 "publisher": str | null,    // 16 hex digits; null: stored by a request or the state file
//!                 "rate_hz": f64, "newest_ns": i64 | null,
//!                 "delay_ns": i64 | null,     // now − newest stamp (dynamic links)
//!                 "samples": u64,
//!                 "owner": str | null,        // the owning publisher's name
//!                 "owner_alive": bool | null, "owner_since_ns": i64 | null,
//!                 "contender": str | null,    // the last publisher refused: another owns it
//!                 "contended": u64 } ... ],   // sorted by frame
//!   "publishers": [ { "publisher": str, "name": str, "alive": bool, "since_ns": i64,
//!                     "batches": u64, "updates": u64,
//!                     "refused": u64, "gaps": u64 } ... ] }
//! ```

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::Stamp;
use frametree::ipc::ClientBuilder;
use frametree::wire::PublisherRecord;
use serde::Serialize;

use super::Service;
use crate::svg;

/// Arguments of `frametree frames`.
#[derive(Debug, Args)]
pub struct FramesArgs {
    #[command(flatten)]
    service: Service,
    /// Print the JSON document (schema in the module docs and the README).
    #[arg(long, conflicts_with_all = ["dot", "svg"])]
    json: bool,
    /// Print Graphviz DOT.
    #[arg(long, conflicts_with = "svg")]
    dot: bool,
    /// Draw the tree to FILE as SVG.
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// The JSON document.
#[derive(Debug, Serialize)]
pub struct Document {
    /// The system clock when read.
    pub now_ns: i64,
    /// Every frame, sorted.
    pub frames: Vec<FrameRow>,
    /// Every publisher.
    pub publishers: Vec<PublisherRow>,
}

/// One publisher.
#[derive(Debug, Serialize)]
pub struct PublisherRow {
    /// 16 hex digits.
    pub publisher: String,
    /// Its name.
    pub name: String,
    /// Whether its process lives.
    pub alive: bool,
    /// Since when it is alive or dead.
    pub since_ns: i64,
    /// Batches received.
    pub batches: u64,
    /// Updates received.
    pub updates: u64,
    /// Updates refused.
    pub refused: u64,
    /// Batches lost.
    pub gaps: u64,
}

use crate::frame_rows::{FrameRow, add_owners, graph, rows, seconds, when};

/// The indented text: each root, then its children below it, sorted.
pub fn text(rows: &[FrameRow], now: Stamp) -> String {
    let mut out = String::new();
    fn walk<'a>(
        out: &mut String,
        row: &'a FrameRow,
        depth: usize,
        children: &dyn Fn(&str) -> Vec<&'a FrameRow>,
        now: Stamp,
    ) {
        let indent = "  ".repeat(depth);
        let _ = write!(out, "{indent}{}", row.frame);
        if row.kind != "root" {
            let _ = write!(out, "  [{}", row.kind);
            if row.kind == "dynamic" {
                let _ = write!(out, ", {:.1} Hz", row.rate_hz);
                if let Some(d) = row.delay_ns {
                    let _ = write!(out, ", delay {}", seconds(d));
                }
            }
            if let Some(n) = row.newest_ns {
                let _ = write!(out, ", newest {}", when(n, now));
            }
            let _ = write!(out, ", {} sample{}", row.samples, if row.samples == 1 { "" } else { "s" });
            match (&row.owner, row.owner_alive) {
                (Some(owner), Some(alive)) => {
                    let state = if alive { "alive" } else { "dead" };
                    let _ = write!(out, ", publisher {owner}");
                    if let Some(p) = &row.publisher {
                        let _ = write!(out, " {p}");
                    }
                    let _ = write!(out, " ({state}");
                    if let Some(since) = row.owner_since_ns {
                        let _ = write!(out, " since {}", when(since, now));
                    }
                    out.push(')');
                }
                _ => {
                    if let Some(p) = &row.publisher {
                        let _ = write!(out, ", publisher {p}");
                    }
                }
            }
            if let Some(c) = &row.contender {
                let _ = write!(out, ", {} updates refused from {c}", row.contended);
            }
            out.push(']');
        }
        out.push('\n');
        for child in children(&row.frame) {
            walk(out, child, depth + 1, children, now);
        }
    }
    let list = |p: &str| rows.iter().filter(|r| r.parent.as_deref() == Some(p)).collect::<Vec<_>>();
    for root in rows.iter().filter(|r| r.parent.is_none()) {
        walk(&mut out, root, 0, &list, now);
    }
    out
}

/// Graphviz DOT (petgraph's writer), edges labelled static or dynamic.
pub fn dot(rows: &[FrameRow]) -> String {
    let g = graph(rows);
    let config = [petgraph::dot::Config::EdgeNoLabel, petgraph::dot::Config::NodeNoLabel];
    let dot = petgraph::dot::Dot::with_attr_getters(
        &g,
        &config,
        &|_, e| format!("label = \"{}\"", e.weight()),
        &|_, (_, name)| format!("label = \"{}\"", name.replace('"', "\\\"")),
    );
    format!("{dot:?}")
}

/// Prints (or draws) the tree.
///
/// # Errors
/// No daemon, or an empty tree (a one-line message each).
pub fn run(args: FramesArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    let links = client.links()?;
    let owners = client.owners()?;
    let (_, publishers) = client.stats()?;
    let now = Stamp::now();
    let mut rows = rows(&links, now);
    add_owners(&mut rows, &owners);
    if args.json {
        let doc = Document {
            now_ns: now.as_nanos(),
            frames: rows,
            publishers: publishers.iter().map(publisher_row).collect(),
        };
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    anyhow::ensure!(!rows.is_empty(), "the frame tree of {:?} is empty", args.service.root);
    if args.dot {
        print!("{}", dot(&rows));
    } else if let Some(path) = &args.svg {
        std::fs::write(path, svg::tree(&format!("frames of {}", args.service.root), &rows_for_svg(&rows)))
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("drew {} frames to {}", rows.len(), path.display());
    } else {
        print!("{}", text(&rows, now));
    }
    Ok(())
}

fn publisher_row(p: &PublisherRecord) -> PublisherRow {
    PublisherRow {
        publisher: format!("{:016x}", p.publisher_id),
        name: p.name.decode().unwrap_or("?").to_owned(),
        alive: p.alive != 0,
        since_ns: p.since_ns,
        batches: p.batches,
        updates: p.updates,
        refused: p.refused,
        gaps: p.gaps,
    }
}

fn rows_for_svg(rows: &[FrameRow]) -> Vec<svg::Node<'_>> {
    rows.iter()
        .map(|r| svg::Node {
            name: &r.frame,
            parent: r.parent.as_deref(),
            note: match r.kind {
                "dynamic" => format!("{:.0} Hz", r.rate_hz),
                other => other.to_owned(),
            },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::ipc::LinkStats;
    use frametree::{LinkInfo, LinkKind, Se2};

    fn link(parent: &str, child: &str, kind: LinkKind, newest: i64) -> LinkStats {
        LinkStats {
            info: LinkInfo {
                child: child.into(),
                parent: parent.into(),
                kind,
                samples: if kind == LinkKind::Static { 1 } else { 10 },
                oldest: None,
                newest: Stamp::from_nanos(newest),
                value: Se2::identity(),
                inserts: 10,
                pruned: 0,
            },
            publisher_id: if kind == LinkKind::Static { 0 } else { 0xab },
            rate_hz: 50.0,
            received: None,
            delay_avg_ns: 0,
            delay_max_ns: 0,
        }
    }

    #[test]
    fn text_dot_and_rows_of_a_small_tree() {
        let links = [
            link("map", "odom", LinkKind::Static, 0),
            link("odom", "base_link", LinkKind::Dynamic, 1_000_000_000),
            link("base_link", "laser", LinkKind::Static, 0),
        ];
        let rows = rows(&links, Stamp::from_nanos(1_250_000_000));
        assert_eq!(
            rows.iter().map(|r| r.frame.as_str()).collect::<Vec<_>>(),
            ["base_link", "laser", "map", "odom"]
        );
        let t = text(&rows, Stamp::from_nanos(1_250_000_000));
        assert_eq!(
            t,
            "map\n  odom  [static, newest t = 0.000 s, 1 sample]\n    base_link  [dynamic, 50.0 Hz, delay 0.250 s, newest t = 1.000 s, 10 samples, publisher 00000000000000ab]\n      laser  [static, newest t = 0.000 s, 1 sample]\n"
        );
        let d = dot(&rows);
        assert!(
            d.starts_with("digraph {")
                && d.contains("label = \"base_link\"")
                && d.contains("label = \"dynamic\""),
            "{d}"
        );
        assert_eq!(d.matches("->").count(), 3);
    }
}
