//! The ROS 2 bridge, measured: a ROS 2 node (ros2-client, in this process) publishes
//! `odom -> base_link` on `/tf` at a fixed rate, stamped with the system clock; `frametree
//! ros2` forwards it to a `frametree serve` daemon; a frametree pose stream (in this process
//! too) sees each new pose. Reported: the latency from the ROS publish to the pose being seen
//! through frametree (p50 / p99 / max from an HDR histogram, same clock on both ends), poses
//! seen against published, and the CPU the bridge and the daemon used (from /proc).
//!
//! DDS stays on loopback (`--interface 127.0.0.1`). Both binaries are the release build next
//! to this example:
//!
//! ```sh
//! cargo build --release -p frametree-daemon
//! cargo run --release -p frametree-daemon --example ros2_latency -- [RATE_HZ] [SECONDS]   # default 1000 10
//! ```

use std::net::{IpAddr, Ipv4Addr};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use frametree::ipc::ClientBuilder;
use frametree::{Se2, Stamp, StampedTransform};
use frametree_daemon::ros2::convert::to_ros;
use frametree_daemon::ros2::dds::{self, TF_QOS};
use frametree_daemon::ros2::msgs::TfMessage;
use hdrhistogram::Histogram;

/// CPU seconds (user + system) a process has used, from /proc.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (ticks(11) + ticks(12)) / hz
}

struct Kill(Child);

impl Drop for Kill {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let rate: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(1000.0);
    let seconds: f64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(10.0);
    let bin = std::env::current_exe()?
        .parent()
        .and_then(|p| p.parent())
        .map(|p| p.join("frametree"))
        .ok_or("no dir")?;
    if !bin.exists() {
        return Err(format!("{} is missing: cargo build --release -p frametree-daemon", bin.display()).into());
    }
    let root = format!("ft-ros2-latency-{}", std::process::id());
    let domain = 200 + (std::process::id() % 30) as u16;
    let quiet = |c: &mut Command| {
        c.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    };
    let mut serve = Command::new(&bin);
    serve.args(["serve", "--no-state", "--service", &root]);
    quiet(&mut serve);
    let daemon = Kill(serve.spawn()?);
    let client = ClientBuilder::new().service(&root).timeout(Duration::from_secs(2)).build()?;
    let up = Instant::now();
    while client.hello().is_err() {
        if up.elapsed() > Duration::from_secs(10) {
            return Err("the daemon did not come up".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let log_path = std::env::temp_dir().join(format!("{root}-bridge.log"));
    let mut ros2 = Command::new(&bin);
    ros2.args([
        "ros2",
        "--service",
        &root,
        "--domain",
        &domain.to_string(),
        "--interface",
        "127.0.0.1",
        "--direction",
        "in",
    ]);
    quiet(&mut ros2);
    ros2.stderr(std::fs::File::create(&log_path)?);
    let bridge = Kill(ros2.spawn()?);

    // The ROS side: a thread publishing at `rate` for `seconds` (after discovery settles).
    let publishing = std::thread::spawn(move || -> Result<u64, String> {
        let rt =
            tokio::runtime::Builder::new_current_thread().enable_time().build().map_err(|e| e.to_string())?;
        rt.block_on(async move {
            let context =
                dds::context(domain, &[IpAddr::V4(Ipv4Addr::LOCALHOST)]).map_err(|e| e.to_string())?;
            let mut node = dds::node(&context, "/", "odometry").map_err(|e| e.to_string())?;
            let (tf, _) = dds::tf_topics(&node, &dds::TfTopics::default()).map_err(|e| e.to_string())?;
            let publisher =
                node.create_publisher::<TfMessage>(&tf, Some(TF_QOS)).map_err(|e| format!("{e:?}"))?;
            let spin = node.spinner().map_err(|e| format!("{e:?}"))?.spin();
            let publish = async {
                // Let discovery match the bridge's subscription first.
                tokio::time::sleep(Duration::from_secs(3)).await;
                let period = Duration::from_secs_f64(1.0 / rate);
                let (start, mut sent) = (Instant::now(), 0u64);
                let mut next = tokio::time::Instant::now();
                while start.elapsed().as_secs_f64() < seconds {
                    next += period;
                    tokio::time::sleep_until(next).await;
                    let t = StampedTransform::new(
                        "odom",
                        "base_link",
                        Stamp::now(),
                        Se2::new(sent as f64 * 1e-3, 0.0, 0.0),
                    );
                    let _ = publisher.async_publish(TfMessage { transforms: vec![to_ros(&t)] }).await;
                    sent += 1;
                }
                sent
            };
            tokio::select! {
                _ = spin => Err("spinner ended".to_owned()),
                sent = publish => Ok(sent),
            }
        })
    });

    // The frametree side: a pose stream of base_link in odom.
    let mut stream = client.stream("odom", "base_link")?;
    let mut latency = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let (cpu_bridge0, cpu_daemon0) = (cpu_seconds(bridge.0.id()), cpu_seconds(daemon.0.id()));
    let mut first_seen = None;
    let deadline = Instant::now() + Duration::from_secs_f64(seconds + 8.0);
    while Instant::now() < deadline && !publishing.is_finished() {
        if let Ok(pose) = stream.wait_next(Duration::from_millis(200)) {
            let now = Stamp::now();
            first_seen.get_or_insert_with(Instant::now);
            latency.record(now.nanos_since(pose.stamp).max(1) as u64)?;
        }
    }
    let busy = first_seen.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let sent = publishing.join().map_err(|_| "publisher thread panicked")??;
    let (cpu_bridge, cpu_daemon) =
        (cpu_seconds(bridge.0.id()) - cpu_bridge0, cpu_seconds(daemon.0.id()) - cpu_daemon0);
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "ROS /tf at {rate} Hz for {seconds} s: published {sent}, seen through frametree {}, stream skipped {}",
        latency.len(),
        stream.skipped()
    );
    println!(
        "ROS publish -> frametree pose seen: p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.1} µs",
        us(latency.value_at_quantile(0.5)),
        us(latency.value_at_quantile(0.99)),
        us(latency.value_at_quantile(0.999)),
        us(latency.max())
    );
    if busy > 0.0 {
        println!(
            "CPU over {busy:.1} s: bridge {:.1} % of a core, daemon {:.1} % of a core",
            100.0 * cpu_bridge / busy,
            100.0 * cpu_daemon / busy
        );
    }
    // The bridge's own count of what it received and forwarded, from its last log line.
    drop(bridge);
    let log = std::fs::read_to_string(&log_path).unwrap_or_default();
    let _ = std::fs::remove_file(&log_path);
    if let Some(line) = log.lines().rev().find(|l| l.contains("bridge stopped")) {
        println!("{}", line.trim());
    }
    Ok(())
}
