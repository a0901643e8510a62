//! A child process of the `frametree` binary (a daemon, a benchmark peer), stopped with SIGTERM
//! (then SIGKILL after 3 s) when dropped, so that nothing is left running.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running child process.
pub struct ChildProcess(Child);

impl ChildProcess {
    /// Runs this binary (`current_exe`) with `args`, stdin closed.
    ///
    /// # Errors
    /// When it cannot be started.
    pub fn spawn_self(args: &[&str]) -> std::io::Result<ChildProcess> {
        let exe = std::env::current_exe()?;
        Command::new(exe).args(args).stdin(Stdio::null()).spawn().map(ChildProcess)
    }

    /// [`ChildProcess::spawn_self`] with one more environment variable.
    ///
    /// # Errors
    /// When it cannot be started.
    pub fn spawn_self_with(
        args: &[&str],
        var: &str,
        value: &std::ffi::OsStr,
    ) -> std::io::Result<ChildProcess> {
        let exe = std::env::current_exe()?;
        Command::new(exe).args(args).env(var, value).stdin(Stdio::null()).spawn().map(ChildProcess)
    }

    /// Its pid.
    pub fn pid(&self) -> u32 {
        self.0.id()
    }

    /// CPU time it used so far (user + system), from `/proc`.
    pub fn cpu_time(&self) -> Option<Duration> {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.pid())).ok()?;
        // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
        let rest = &stat[stat.rfind(')')? + 2..];
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
        // SAFETY: sysconf has no preconditions.
        let per_second = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
        Some(Duration::from_nanos(ticks * 1_000_000_000 / per_second))
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
