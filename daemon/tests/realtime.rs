//! `serve --realtime PRIO`: the serving loop runs at SCHED_FIFO, or the daemon does not start
//! and says what it lacks; a priority out of range is refused before anything starts.

mod common;

use std::process::{Command, Stdio};

use common::{Daemon, binary, client, unique_root};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

/// The scheduling policy and real-time priority of a thread, from `/proc/PID/task/TID/stat`.
fn policy_and_priority(pid: i32, tid: i32) -> (u32, u32) {
    let stat =
        std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/stat")).expect("read the thread's stat");
    // Fields after the command name (which may hold spaces), counted from field 3.
    let fields: Vec<&str> = stat[stat.rfind(')').expect("a stat line") + 2..].split(' ').collect();
    let field = |n: usize| fields[n - 3].parse::<u32>().expect("a number");
    (field(41), field(40))
}

#[test]
fn a_priority_out_of_range_is_refused_before_anything_starts() {
    for prio in ["0", "100", "fifo"] {
        let root = unique_root("rt-range");
        let out = Command::new(binary())
            .args(["serve", "-q", "--no-state", "--service", &root, "--realtime", prio])
            .stdin(Stdio::null())
            .output()
            .expect("run serve");
        assert!(!out.status.success(), "--realtime {prio} was taken");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--realtime"), "{err}");
        assert!(client(&root).hello().is_err(), "a daemon came up on {root}");
    }
}

#[test]
fn serve_realtime_runs_its_loop_at_sched_fifo_or_says_what_it_lacks() {
    let permitted = std::thread::spawn(|| frametree_daemon::realtime::make_current_thread_realtime(7))
        .join()
        .expect("probe");
    let root = unique_root("rt");
    if let Err(e) = permitted {
        // Not allowed here: the daemon must say why and not serve.
        eprintln!("not permitted to run at SCHED_FIFO here ({e}): checking the refusal instead");
        let out = Command::new(binary())
            .args(["serve", "-q", "--no-state", "--service", &root, "--realtime", "7"])
            .stdin(Stdio::null())
            .output()
            .expect("run serve");
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("CAP_SYS_NICE") && err.contains("CPUSchedulingPolicy"), "{err}");
        return;
    }
    let daemon = Daemon::start(&root, &["--realtime", "7"]);
    let pid = daemon.pid();
    // The main thread serves; every other thread (the statics saver, the heartbeat) stays
    // at normal priority.
    assert_eq!(policy_and_priority(pid, pid), (libc::SCHED_FIFO as u32, 7));
    let others: Vec<i32> = std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("list threads")
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
        .filter(|tid| *tid != pid)
        .collect();
    assert!(!others.is_empty(), "the daemon has no other thread");
    for tid in others {
        assert_eq!(policy_and_priority(pid, tid).0, libc::SCHED_OTHER as u32, "thread {tid}");
    }
    // And it serves.
    let c = client(&root);
    c.insert(&StampedTransform::new("map", "odom", Stamp::from_secs_f64(1.0), Se2::new(1.0, 0.0, 0.0)))
        .expect("insert");
    let t = c.lookup("map", "odom", At::Latest).expect("lookup");
    assert!(t.transform.approx_eq(&Se2::new(1.0, 0.0, 0.0), 1e-12));
}
