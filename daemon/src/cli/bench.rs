//! `frametree bench`: the latency and throughput harness (see `bench/`), and the hidden
//! `frametree bench-peer` that runs a baseline's server side as its own process.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Args, Subcommand};

use crate::bench::{self, Options, peers};
use crate::svg;

/// Arguments of `frametree bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Seconds each measurement runs.
    #[arg(long, default_value_t = 3.0, value_name = "SECONDS")]
    seconds: f64,
    /// Links on the looked-up path.
    #[arg(long, default_value_t = 5, value_name = "N")]
    depth: usize,
    /// Which scenarios, comma-separated: lookup, stream, ingest, fanout, inprocess, sporadic,
    /// readers, flood, soak, idle, recovery, stack, depth, frames, batch, rate (default all).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    scenarios: Vec<String>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Plot the latency distributions to FILE (SVG).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// The `stack` scenario: the most listener processes (1, 4, 16 and 64 up to it).
    #[arg(long, default_value_t = 16, value_name = "N")]
    max_listeners: usize,
    /// The `stack` scenario: which systems, comma-separated: frametree, iceoryx2, socket, dds
    /// (default all).
    #[arg(long, value_delimiter = ',', value_enum, value_name = "LIST")]
    systems: Vec<bench::stack::System>,
    /// The `stack` scenario: plot the host's CPU against the listeners to FILE (SVG).
    #[arg(long, value_name = "FILE")]
    cpu_svg: Option<PathBuf>,
    /// The growth scenarios (depth, frames, batch, rate): plot each to DIR/growth-NAME.svg.
    #[arg(long, value_name = "DIR")]
    growth_svg: Option<PathBuf>,
}

/// Runs the harness and prints the report.
///
/// # Errors
/// Bad arguments, or a scenario that could not run.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.seconds.is_finite() && args.seconds > 0.0, "--seconds must be positive");
    anyhow::ensure!((1..=50).contains(&args.depth), "--depth must be 1 to 50");
    let opts = Options {
        duration: Duration::from_secs_f64(args.seconds),
        depth: args.depth,
        scenarios: args.scenarios,
        progress: !args.json,
        max_listeners: args.max_listeners.max(1),
        systems: args.systems.iter().map(|s| s.name().to_owned()).collect(),
    };
    let report = bench::run(&opts)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.text());
    }
    if let Some(path) = &args.svg {
        let series: Vec<svg::Series<'_>> = report
            .latencies
            .iter()
            .filter(|l| !l.name.starts_with("fan-out"))
            .map(|l| svg::Series { label: &l.name, points: &l.curve })
            .collect();
        std::fs::write(path, svg::distributions("frametree bench: latency distributions", &series))
            .with_context(|| format!("cannot write {}", path.display()))?;
        if !args.json {
            println!("plot: {}", path.display());
        }
    }
    if let Some(path) = &args.cpu_svg {
        std::fs::write(path, bench::stack::plot(&report.stack))
            .with_context(|| format!("cannot write {}", path.display()))?;
        if !args.json {
            println!("plot: {}", path.display());
        }
    }
    if let Some(dir) = &args.growth_svg {
        for which in ["depth", "frames", "batch", "rate"] {
            if let Some(svg) = bench::growth::plot(&report, which) {
                let path = dir.join(format!("growth-{which}.svg"));
                std::fs::write(&path, svg).with_context(|| format!("cannot write {}", path.display()))?;
                if !args.json {
                    println!("plot: {}", path.display());
                }
            }
        }
    }
    Ok(())
}

/// Arguments of `frametree bench-peer`.
#[derive(Debug, Args)]
pub struct PeerArgs {
    #[command(subcommand)]
    kind: PeerKind,
}

/// The peers.
#[derive(Debug, Subcommand)]
enum PeerKind {
    /// A raw iceoryx2 request/response server.
    Rpc {
        /// Its service root.
        #[arg(long = "service")]
        root: String,
        /// Microseconds it spins before blocking.
        #[arg(long, default_value_t = 200)]
        spin_us: u64,
    },
    /// A blocking Unix-socket lookup server.
    Uds {
        /// The socket path.
        #[arg(long)]
        path: PathBuf,
        /// Links of the chain it serves.
        #[arg(long, default_value_t = 5)]
        depth: usize,
    },
    /// A client looking up on a daemon's mirror as fast as it can.
    Reader {
        /// The daemon's service root.
        #[arg(long = "service")]
        root: String,
        /// Links of the chain it looks up.
        #[arg(long, default_value_t = 5)]
        depth: usize,
        /// Run at the lowest priority.
        #[arg(long)]
        nice: bool,
    },
    /// The `stack` scenario's publisher.
    StackPublisher(StackPeer),
    /// A `stack` scenario listener.
    StackListener(StackPeer),
}

/// A peer of the `stack` scenario.
#[derive(Debug, Args)]
struct StackPeer {
    /// Which system.
    #[arg(long, value_enum)]
    system: bench::stack::System,
    /// Its service root, socket path or DDS domain.
    #[arg(long)]
    root: String,
    /// Where it writes what it saw.
    #[arg(long)]
    out: PathBuf,
}

/// Runs a peer until SIGTERM.
///
/// # Errors
/// When it cannot serve.
pub fn peer(args: PeerArgs) -> anyhow::Result<()> {
    let stop: &'static Arc<AtomicBool> = Box::leak(Box::new(Arc::new(AtomicBool::new(false))));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(stop))?;
    }
    match args.kind {
        PeerKind::Rpc { root, spin_us } => peers::raw_rpc_server(&root, Duration::from_micros(spin_us), stop),
        PeerKind::Uds { path, depth } => peers::uds_server(&path, depth, stop),
        PeerKind::Reader { root, depth, nice } => bench::sporadic::reader_peer(&root, depth, nice, stop),
        PeerKind::StackPublisher(p) => bench::stack::publishers::run(p.system, &p.root, &p.out, stop),
        PeerKind::StackListener(p) => bench::stack::listeners::run(p.system, &p.root, &p.out, stop),
    }
    .map_err(anyhow::Error::msg)
}
