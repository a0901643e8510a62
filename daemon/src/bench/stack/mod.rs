//! The `stack` scenario: what one shared tree costs a host against tf2's model, where every
//! listener keeps its own. The robot workload of [`workload`] (2,100 updates/s and two
//! statics) with N listener processes looking up 5 pairs at 30 Hz, for N = 1, 4, 16 (and 64
//! with `--max-listeners 64`), on each [`System`]: frametree (a real `serve` process, a
//! publisher process, listeners reading the mirror), and tf2's model over iceoryx2, over a
//! Unix socket per listener, and over DDS (ROS 2's own transport).
//!
//! Every process involved is a child of the harness (`frametree bench-peer stack-*`), which
//! only sleeps while they run: the host's CPU is the sum of their utime + stime from `/proc`
//! over the measured window (opened with SIGUSR1 after a warm-up), split into daemon,
//! publisher and listeners; memory is each one's PSS (`/proc/PID/smaps_rollup`), plus what the
//! daemon's mirror file reserves on tmpfs. The peers write what they saw to JSON files.

#[cfg(feature = "ros2")]
mod dds;
pub mod listeners;
pub mod publishers;
mod report;
mod run;
pub mod transport;
pub mod workload;

pub use report::{Row, break_even, break_even_against, judge, plot, text};
pub use run::{run, steps};

/// One architecture the scenario measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum System {
    /// frametree: one daemon holds the tree; listeners read its shared-memory mirror.
    Frametree,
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
        let mut all = vec![System::Frametree, System::Iceoryx2, System::Socket];
        if cfg!(feature = "ros2") {
            all.push(System::Dds);
        }
        all
    }

    /// Its name in reports and on the peers' command lines.
    pub fn name(self) -> &'static str {
        match self {
            System::Frametree => "frametree",
            System::Iceoryx2 => "iceoryx2",
            System::Socket => "socket",
            System::Dds => "dds",
        }
    }

    /// Its label in tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            System::Frametree => "frametree (daemon + publisher + listeners)",
            System::Iceoryx2 => "tf2's model, iceoryx2",
            System::Socket => "tf2's model, a socket per listener",
            System::Dds => "tf2's model, DDS",
        }
    }
}
