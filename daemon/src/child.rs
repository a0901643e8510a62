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
        cpu_time_of(self.pid())
    }

    /// CPU time it and its own children (a daemon's gateway) used so far.
    pub fn cpu_time_with_children(&self) -> Option<Duration> {
        let own = self.cpu_time()?;
        Some(own + children_of(self.pid()).into_iter().filter_map(cpu_time_of).sum::<Duration>())
    }
}

/// The fields of `/proc/PID/stat` after the parenthesised command name (state is the first).
fn stat_fields(pid: u32) -> Option<Vec<String>> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    Some(stat[stat.rfind(')')? + 2..].split_whitespace().map(str::to_owned).collect())
}

/// CPU time process `pid` used so far (user + system, every thread's, ended ones too): its
/// CPU-time clock, to the nanosecond; `/proc/PID/stat`'s clock ticks (10 ms) where that clock
/// cannot be read.
pub fn cpu_time_of(pid: u32) -> Option<Duration> {
    let mut clock: libc::clockid_t = 0;
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointers to fill; a pid that is gone is an error, not undefined behaviour.
    let read = unsafe {
        libc::clock_getcpuclockid(pid as libc::pid_t, &mut clock) == 0
            && libc::clock_gettime(clock, &mut ts) == 0
    };
    if read {
        return Some(Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32));
    }
    cpu_ticks_of(pid)
}

/// CPU time process `pid` used so far, in `/proc/PID/stat`'s clock ticks.
fn cpu_ticks_of(pid: u32) -> Option<Duration> {
    let fields = stat_fields(pid)?;
    // utime is field 14 and stime 15 of the line, 11 and 12 after the command name.
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    // SAFETY: sysconf has no preconditions.
    let per_second = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
    Some(Duration::from_nanos(ticks * 1_000_000_000 / per_second))
}

/// The pids of the live processes whose parent is `pid`.
pub fn children_of(pid: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&p| stat_fields(p).and_then(|f| f.get(1)?.parse::<u32>().ok()) == Some(pid))
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_cpu_time_is_read_to_the_nanosecond_and_agrees_with_the_ticks() {
        let pid = std::process::id();
        let before = cpu_time_of(pid).unwrap();
        let start = Instant::now();
        let mut x = 0u64;
        while start.elapsed() < Duration::from_millis(50) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let after = cpu_time_of(pid).unwrap();
        assert!(after > before, "{before:?} then {after:?}");
        // Not a multiple of a 10 ms tick: read from the process's CPU clock.
        assert_ne!(after.subsec_nanos() % 1_000_000, 0, "{after:?}");
        // The ticks count the same time, to within a few ticks.
        let ticks = cpu_ticks_of(pid).unwrap();
        assert!(after.abs_diff(ticks) < Duration::from_millis(100), "{after:?} against {ticks:?}");
        // Beyond any pid_max (at most 2^22).
        assert_eq!(cpu_time_of(99_999_999), None);
    }
}
