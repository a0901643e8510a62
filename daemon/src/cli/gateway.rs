//! `frametree __gateway`: the daemon's iceoryx2 side, started by `frametree serve` with the
//! channel to it inherited (hidden: never run by hand).

use clap::Args;
use frametree::ipc::names::Limits;

use super::Service;

/// Arguments of `frametree __gateway`.
#[derive(Debug, Args)]
pub struct GatewayArgs {
    #[command(flatten)]
    service: Service,
    /// The services' limits: clients, publishers, update queue, streams, stream subscribers,
    /// answer records.
    #[arg(long, value_name = "C,P,Q,S,SS,A")]
    limits: String,
    /// Microseconds the loop spins for more work before it blocks.
    #[arg(long, default_value_t = 200)]
    spin_us: u64,
    /// Microseconds update batches wait after a forward, at most (0: each goes as it comes).
    #[arg(long, default_value_t = 0)]
    coalesce_us: u64,
    /// Make the daemon's services anew (the gateways before died as they opened them).
    #[arg(long)]
    recover: bool,
    /// Serve at this `SCHED_FIFO` priority, as the owner does (`serve --realtime`).
    #[arg(long, value_name = "PRIORITY")]
    realtime: Option<u8>,
}

/// Runs the gateway until the daemon closes its channel.
///
/// # Errors
/// When it was not started by the daemon, or cannot open its ports.
pub fn run(args: GatewayArgs) -> anyhow::Result<()> {
    let n: Vec<usize> = args
        .limits
        .split(',')
        .map(|v| v.parse().map_err(|_| anyhow::anyhow!("--limits: {v:?} is not a number")))
        .collect::<anyhow::Result<_>>()?;
    let [clients, publishers, update_queue, streams, stream_subscribers, answer_records] = n[..] else {
        anyhow::bail!("--limits takes six numbers, not {}", n.len());
    };
    let limits = Limits { clients, publishers, update_queue, streams, stream_subscribers, answer_records };
    if let Some(priority) = args.realtime {
        crate::realtime::make_current_thread_realtime(priority)
            .map_err(|e| anyhow::anyhow!("--realtime: {e}"))?;
    }
    match crate::gateway::run(
        &args.service.root,
        limits,
        crate::gateway::Pace {
            spin: std::time::Duration::from_micros(args.spin_us),
            coalesce: std::time::Duration::from_micros(args.coalesce_us),
        },
        args.recover,
    ) {
        // The owner was told why, and says it (once, where the user looks): nothing to print.
        Err(crate::gateway::GatewayError::Serve(_)) => std::process::exit(1),
        outcome => Ok(outcome?),
    }
}
