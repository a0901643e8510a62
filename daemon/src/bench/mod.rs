//! The latency and throughput harness behind `frametree bench`: every path side by side in one
//! run, each figure a ratio against a baseline measured at the same moment on the same machine.
//!
//! `report.rs` holds what a run reports and judges, `harness.rs` what the scenarios share (a
//! daemon under test, histograms, the publishing loop), `scenarios.rs` the scenarios and the
//! dispatcher; `flood.rs`, `soak.rs` and `sporadic.rs` the longer scenarios.
//!
//! Scenarios (all on private service roots, peers in their own processes):
//! - `lookup`: depth-N interpolated lookup round trip through the daemon, spin-then-block and
//!   pure blocking; against raw iceoryx2 request/response with the same wait strategy, payload
//!   types and wake-ups ([`peers::raw_rpc_server`]), and a blocking Unix-socket server doing the
//!   same lookups ([`peers::uds_server`]).
//! - `stream`: publisher sends → daemon updates → stream reader sees the pose, against raw
//!   iceoryx2 one-way publish/subscribe with the same event wake-up; one monotonic clock.
//! - `ingest`: updates per second from 1 and 4 publishers with zero loss (sequence numbers
//!   checked by the daemon), the daemon's CPU, and its CPU when idle.
//! - `fanout`: 1, 4 and 16 concurrent clients looking up: total lookups per second and p99.
//! - `inprocess`: the `Buffer` against the `transforms` crate, for reference (that baseline is
//!   linked only with the `baselines` feature: `baseline.rs`).
//! - `flood`: one client's lookups alone, then while a publisher floods flat out (p99 ratio),
//!   and how long a SIGTERM takes to end the flooded daemon.
//! - `soak`: 8 publishers × 100 links × 100 Hz and 4 lookup clients for the duration: sent =
//!   received, refused, lost, lookup p99, the daemon's RSS at start and end.
//! - `sporadic` and `readers`: lookups now and then through every path, and ingest under 16
//!   reader processes (see [`sporadic`]).
//! - `idle`: a daemon serving nobody for 30 s, against polling housekeeping.
//! - `recovery`: how soon after its gateway's death the peers connected before are served again.
//! - `depth`, `frames`, `batch`, `rate`: how cost grows with the work (see [`growth`]).
//! - `stack`: the host's CPU and memory for a robot workload and N listener processes, one
//!   shared tree against tf2's model (a buffer in every listener) over iceoryx2, a socket per
//!   listener and DDS (see [`stack`]).

mod baseline;
mod flood;
pub mod growth;
mod harness;
mod idle;
pub mod peers;
mod recovery;
mod report;
mod scenarios;
mod soak;
pub mod sporadic;
pub mod stack;

pub use growth::Curve;
pub use report::{Goal, Latency, Options, Report, Throughput};
pub use scenarios::run;
