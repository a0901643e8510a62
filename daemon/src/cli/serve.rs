//! `frametree serve`: the daemon in the foreground.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;

use super::Service;
use crate::planar::Planar;
use crate::server::{Group, ServeOptions, Server};
use crate::static_links::StaticSet;

/// Arguments of `frametree serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    service: Service,
    /// Seconds of history kept per link.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    cache: f64,
    /// Save static links to this file whenever they change, and load them at start. Default:
    /// `$XDG_STATE_HOME/frametree/ROOT.json` (or `~/.local/state/frametree/ROOT.json`), in a
    /// directory only you can read.
    #[arg(long, value_name = "FILE", conflicts_with = "no_state")]
    state: Option<PathBuf>,
    /// Keep static links only as long as the daemon runs: no state file.
    #[arg(long)]
    no_state: bool,
    /// Load these static links at start, after the state file (a URDF's fixed joints, or a
    /// TOML list as `frametree static --file` takes); any problem and the daemon does not start.
    #[arg(long, value_name = "FILE")]
    statics: Option<PathBuf>,
    /// Microseconds the loop spins for more work before it blocks (0: block at once).
    #[arg(long, default_value_t = 200, value_name = "MICROS")]
    spin_us: u64,
    /// Store publishers' batches at most this often: after one is stored, those that come
    /// within this many milliseconds wait and are stored together (0: each as it comes). It
    /// saves the daemon's wake-ups (most of its CPU at 100 Hz) for answers up to this much
    /// older; a request (a lookup through the daemon, a `flush`) stores what came before it
    /// at once. A publisher that sends more than its queue holds (512 batches) within one
    /// hold waits in `send` for its end.
    #[arg(long, default_value_t = 0.0, value_name = "MS")]
    coalesce_ms: f64,
    /// Most samples kept per link (each link of the shared-memory mirror holds this many).
    #[arg(long, default_value_t = crate::mirror::DEFAULT_MAX_SAMPLES, value_name = "N")]
    max_samples: usize,
    /// Most frames the tree holds: the shared-memory mirror is sized for them (about 112 KiB a
    /// frame at the default --max-samples: 28 MiB for 256), and a transform naming one more is
    /// refused with a message that names this option.
    #[arg(long, default_value_t = crate::mirror::DEFAULT_MAX_FRAMES, value_name = "N")]
    max_frames: usize,
    /// Clients the services are made for.
    #[arg(long, default_value_t = 128, value_name = "N")]
    max_clients: usize,
    /// Publishers the services are made for.
    #[arg(long, default_value_t = 64, value_name = "N")]
    max_publishers: usize,
    /// Pose streams open at once.
    #[arg(long, default_value_t = 256, value_name = "N")]
    max_streams: usize,
    /// Refuse updates stamped further ahead of the daemon's clock than this many seconds
    /// (`off`: no check, for publishers on simulated time).
    #[arg(long, default_value = "60", value_name = "SECONDS|off")]
    max_ahead: String,
    /// Let the members of this group (a name or a number) read the tree: look up transforms
    /// from the daemon's shared-memory mirror (the runtime directory becomes 0750 and the
    /// mirror and state file 0640, of this group; members set FRAMETREE_RUNTIME_DIR to it).
    /// Without it only the daemon's user can.
    #[arg(long, value_name = "GROUP")]
    group: Option<String>,
    /// With --group: its members may also publish, insert and open streams (the runtime
    /// directory becomes 2770, the group's); they are then as trusted as the daemon's user.
    #[arg(long, requires = "group")]
    group_write: bool,
    /// Serve at this SCHED_FIFO priority (1-99), so that busy processes on a host with few
    /// cores cannot take the daemon's CPU (needs CAP_SYS_NICE or `ulimit -r`; under systemd,
    /// CPUSchedulingPolicy=fifo does the same). Saving statics stays at normal priority.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(1..=99))]
    realtime: Option<u8>,
}

/// Runs the daemon until SIGINT or SIGTERM.
///
/// # Errors
/// When the root is taken, the state file is unusable, or iceoryx2 fails.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    if !(args.cache.is_finite() && args.cache > 0.0) {
        anyhow::bail!("--cache must be a positive number of seconds, not {}", args.cache);
    }
    let mut opts = ServeOptions::new(&args.service.root);
    opts.buffer.cache_duration = Duration::from_secs_f64(args.cache);
    opts.buffer.max_samples_per_link = args.max_samples.max(1);
    opts.state = match (args.state, args.no_state) {
        (Some(path), _) => Some(path),
        (None, true) => None,
        (None, false) => Some(default_state(&args.service.root)?),
    };
    if let Some(path) = &opts.state {
        tracing::info!(path = %path.display(), "static links are saved in the state file");
    }
    opts.spin = Duration::from_micros(args.spin_us);
    if !(args.coalesce_ms.is_finite() && (0.0..=1000.0).contains(&args.coalesce_ms)) {
        anyhow::bail!("--coalesce-ms must be between 0 and 1000 milliseconds, not {}", args.coalesce_ms);
    }
    opts.coalesce = Duration::from_secs_f64(args.coalesce_ms / 1000.0);
    // The gateway serves at the owner's priority: both are on the path of every update.
    opts.realtime = args.realtime;
    // This binary runs the gateway (`frametree __gateway`), whatever its file is called.
    opts.gateway_exe = Some(std::env::current_exe().context("cannot find this binary to run the gateway")?);
    opts.limits.clients = args.max_clients.max(1);
    opts.limits.publishers = args.max_publishers.max(1);
    opts.limits.streams = args.max_streams.max(1);
    opts.max_frames = args.max_frames.max(1);
    opts.rules.max_publishers = opts.limits.publishers * 4;
    // A tree of N frames has fewer than N links: the frame bound bounds the link tables too.
    opts.rules.max_links = opts.max_frames;
    opts.rules.max_ahead = match args.max_ahead.as_str() {
        "off" => None,
        secs => {
            let s: f64 =
                secs.parse().ok().filter(|s: &f64| s.is_finite() && *s >= 0.0).with_context(|| {
                    format!("--max-ahead must be a number of seconds or `off`, not {secs:?}")
                })?;
            Some(Duration::from_secs_f64(s))
        }
    };
    opts.group = match args.group.as_deref() {
        Some(g) => Some(Group { gid: group_id(g)?, write: args.group_write }),
        None => None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let statics = match &args.statics {
        Some(path) => Some(
            StaticSet::load(path, Planar::default())
                .map_err(|p| anyhow::anyhow!("--statics {}: {p}", path.display()))?,
        ),
        None => None,
    };
    let mut server = Server::new(opts).with_context(|| format!("cannot serve {:?}", args.service.root))?;
    if let (Some(set), Some(path)) = (statics, &args.statics) {
        load_statics(&server, &set).with_context(|| format!("--statics {}", path.display()))?;
        tracing::info!(count = set.links.len(), skipped_moving_joints = set.moving.len(), path = %path.display(), "static links loaded");
    }
    if let Some(priority) = args.realtime {
        // After `Server::new`: the thread that saves statics was started there, at normal
        // priority; only the serving loop (this thread) becomes real-time.
        crate::realtime::make_current_thread_realtime(priority).context("--realtime")?;
        tracing::info!(priority, "serving at SCHED_FIFO priority");
    }
    server.run(&stop)?;
    Ok(())
}

/// The id of a group named by name or number.
fn group_id(group: &str) -> anyhow::Result<u32> {
    if let Ok(gid) = group.parse::<u32>() {
        return Ok(gid);
    }
    let name =
        std::ffi::CString::new(group).map_err(|_| anyhow::anyhow!("--group {group:?}: not a group name"))?;
    // SAFETY: a valid C string; the result is read at once, before any other call that could
    // reuse its static storage (the daemon is single-threaded here).
    let entry = unsafe { libc::getgrnam(name.as_ptr()) };
    if entry.is_null() {
        anyhow::bail!("--group {group:?}: there is no such group");
    }
    // SAFETY: non-null, so it points to a valid group entry.
    Ok(unsafe { (*entry).gr_gid })
}

/// Stores a checked set in the daemon's buffer before it serves: checked against what the
/// state file brought first, so that it goes in whole or the daemon does not start.
fn load_statics(server: &Server, set: &StaticSet) -> anyhow::Result<()> {
    set.check_against(&server.buffer().links())?;
    let now = frametree::Stamp::now();
    for (t, source) in set.links.iter().zip(&set.sources) {
        server
            .buffer()
            .insert_static(frametree::StampedTransform { stamp: now, ..t.clone() })
            .with_context(|| format!("{source} refused"))?;
    }
    Ok(())
}

/// The state file of `root` in the user's state directory (`$XDG_STATE_HOME/frametree`, or
/// `~/.local/state/frametree`), made (mode 0700) if missing. `/` and `%` in the root are
/// written as `%2F` and `%25`, so that two roots never share a file.
fn default_state(root: &str) -> anyhow::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    let base = env("XDG_STATE_HOME")
        .filter(|p| p.is_absolute())
        .or_else(|| env("HOME").map(|home| home.join(".local/state")))
        .context(
            "no state directory (neither XDG_STATE_HOME nor HOME is set): give --state FILE or --no-state",
        )?;
    let dir = base.join("frametree");
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(&dir)
        .with_context(|| format!("cannot make the state directory {}", dir.display()))?;
    Ok(dir.join(format!("{}.json", root.replace('%', "%25").replace('/', "%2F"))))
}
