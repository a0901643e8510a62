//! The `stack` scenario: what one shared tree costs a host against tf2's model, where every
//! listener keeps its own. The robot workload of [`workload`] (2,100 updates/s and two
//! statics) with N listener processes looking up 5 pairs at 30 Hz, for N = 1, 4, 16 (and 64
//! with `--max-listeners 64`), on each [`System`]: frametree (a real `serve` process, a
//! publisher process, listeners reading the mirror), the same with the daemon coalescing
//! batches for a listener's period (answers as old as tf2's model gives), and tf2's model over
//! iceoryx2, over a Unix socket per listener, and over DDS (ROS 2's own transport).
//!
//! Every process involved is a child of the harness (`frametree bench-peer stack-*`), which
//! only sleeps while they run: the host's CPU is the sum of their utime + stime from `/proc`
//! over the measured window (opened with SIGUSR1 after a warm-up), split into daemon,
//! publisher and listeners; memory is each one's PSS (`/proc/PID/smaps_rollup`), plus what the
//! daemon's mirror file reserves on tmpfs. The peers write what they saw to JSON files.

#[cfg(feature = "ros2")]
mod dds;
pub mod floor;
pub mod listeners;
pub mod publishers;
mod report;
mod run;
pub mod transport;
pub mod workload;

pub use floor::Floor;
pub use report::{Row, break_even, break_even_against, judge, plot, text};
pub use run::{run, steps};

/// One architecture the scenario measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum System {
    /// frametree: one daemon holds the tree; listeners read its shared-memory mirror.
    Frametree,
    /// frametree with `serve --coalesce-ms` at the listeners' period: the daemon stores the
    /// batches of one period together, so answers are at most as old as in tf2's model, whose
    /// listeners drain their queue once a period.
    #[value(name = "coalesced")]
    #[serde(rename = "coalesced")]
    Coalesced,
    /// tf2's model over iceoryx2 publish/subscribe: a `Buffer` in every listener.
    Iceoryx2,
    /// tf2's model over a Unix socket per listener.
    Socket,
    /// tf2's model over DDS, as a ROS 2 tf2 listener runs it.
    Dds,
}

impl System {
    /// Every system this build can measure.
    pub fn all() -> Vec<System> {
        let mut all = vec![System::Frametree, System::Coalesced, System::Iceoryx2, System::Socket];
        if cfg!(feature = "ros2") {
            all.push(System::Dds);
        }
        all
    }

    /// Its name in reports and on the peers' command lines.
    pub fn name(self) -> &'static str {
        match self {
            System::Frametree => "frametree",
            System::Coalesced => "coalesced",
            System::Iceoryx2 => "iceoryx2",
            System::Socket => "socket",
            System::Dds => "dds",
        }
    }

    /// Its label in tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            System::Frametree => "frametree (daemon + publisher + listeners)",
            System::Coalesced => "frametree, serve --coalesce-ms 33",
            System::Iceoryx2 => "tf2's model, iceoryx2",
            System::Socket => "tf2's model, a socket per listener",
            System::Dds => "tf2's model, DDS",
        }
    }

    /// Whether it is one of frametree's (a daemon, listeners reading its mirror).
    pub fn is_frametree(self) -> bool {
        matches!(self, System::Frametree | System::Coalesced)
    }

    /// The `serve` arguments of its daemon, if it has one.
    pub fn serve_args(self) -> Option<Vec<String>> {
        match self {
            System::Frametree => Some(Vec::new()),
            System::Coalesced => {
                let ms = workload::LOOKUP_PERIOD.as_secs_f64() * 1e3;
                Some(vec!["--coalesce-ms".into(), format!("{ms:.3}")])
            }
            _ => None,
        }
    }
}
