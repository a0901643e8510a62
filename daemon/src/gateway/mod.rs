//! The gateway: the daemon's iceoryx2 side, in a supervised child process.
//!
//! iceoryx2 trusts the bookkeeping it keeps in shared files: a process of the same user that
//! writes garbage into them can make iceoryx2 panic or fault in every process that maps them.
//! So the daemon's process (the **owner**: the tree, its mirror, the state file and the rules)
//! never maps an iceoryx2 file. A child, `frametree __gateway` ([`process`]), holds every port,
//! copies what arrives out of shared memory and hands it to the owner over a private
//! `SOCK_SEQPACKET` socket pair ([`channel`], [`message`]); answers, acknowledgements and
//! stream samples come back the same way, all of one pass of the owner's loop in one datagram
//! ([`bundle`]); a bundle that holds only what nobody waits for (acknowledgements, the count
//! of what the owner handled) goes over a second socket pair, which the gateway reads on each
//! pass but does not wait on, so a batch costs it one wake-up, not two. The owner checks every message as untrusted bytes,
//! and when the child dies or hangs ([`supervisor`]) it starts another, which cleans up its
//! predecessor's node before it opens the services: the tree and the mirror never stop
//! answering, and what was in flight is counted and logged.
//!
//! The requests that only read the tree the gateway answers itself, from the owner's mirror
//! mapped read-only, with the owner's own code ([`reads`](crate::reads)): a lookup costs one
//! hop and never wakes the owner.
//!
//! Both loops spin only while spinning pays ([`spin`]), and block on events otherwise; after
//! forwarding a request the gateway spins for the owner's answer (a client waits for it; the
//! acknowledgement of a batch wakes it instead). With `serve --coalesce-ms` the gateway holds
//! publishers' batches for a while after each forward ([`hold`]), so that the daemon wakes
//! once a coalescing time rather than once a batch.

pub mod bundle;
pub mod channel;
mod health;
pub mod hold;
pub mod message;
pub(crate) mod ports;
pub mod process;
pub mod spin;
pub mod supervisor;

pub use process::{GatewayError, Pace, run};
pub use supervisor::{Gateway, Heard, Launch};
