//! `frametree gc`: removes what dead processes left in the runtime directory (the mirrors of
//! daemons killed with SIGKILL, the iceoryx2 files of dead nodes) and says what it freed.
//! Nothing a live process holds is touched (see `frametree::ipc::domain::collect`); every
//! daemon does the same when it starts.

use clap::Args;
use frametree::ipc::domain;

/// Arguments of `frametree gc`.
#[derive(Debug, Args)]
pub struct GcArgs {}

/// Collects and prints what was freed.
///
/// # Errors
/// When the runtime directory cannot be used.
pub fn run(_args: GcArgs) -> anyhow::Result<()> {
    let dir = domain::runtime_dir();
    domain::ensure_runtime_dir(&dir)?;
    let freed = domain::collect(&dir);
    for (path, bytes) in &freed.mirrors {
        println!("removed {} ({})", path.display(), domain::mib(*bytes));
    }
    println!("{}: {freed}", dir.display());
    Ok(())
}
