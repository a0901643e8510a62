//! Writes a synthetic bag for `frametree play`'s benchmark (BENCHMARKS.md): `SECONDS` of
//! `/tf` at `HZ` messages per second, each with `LINKS` dynamic links (a chain
//! `odom -> base_link -> link1 -> ...`), and one `/tf_static`, with frametree's bag writer.
//!
//! `cargo run --release -p frametree-daemon --example mcap_bag -- FILE [HZ] [SECONDS] [LINKS]`;
//! with `--read FILE`, reads a bag with the library's reader and says how fast (the baseline
//! of `play`: the same reading without a daemon).

use frametree::bag::BagWriter;
use frametree::{Se2, Stamp, StampedTransform};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).peekable();
    if args.peek().is_some_and(|a| a == "--read") {
        let path = std::path::PathBuf::from(args.nth(1).ok_or("usage: mcap_bag --read FILE")?);
        let started = std::time::Instant::now();
        let reader = frametree::bag::BagReader::open(&path)?;
        let opened = started.elapsed();
        let mut transforms = 0u64;
        for msg in reader.messages(&Default::default()) {
            transforms += msg?.links.len() as u64;
        }
        let took = started.elapsed();
        println!(
            "read {}: {transforms} transforms in {:.3} s ({:.0} transforms/s; file read in {:.3} s)",
            path.display(),
            took.as_secs_f64(),
            transforms as f64 / took.as_secs_f64(),
            opened.as_secs_f64()
        );
        return Ok(());
    }
    let path = std::path::PathBuf::from(args.next().ok_or("usage: mcap_bag FILE [HZ] [SECONDS] [LINKS]")?);
    let hz: u64 = args.next().map_or(Ok(2000), |a| a.parse())?;
    let seconds: u64 = args.next().map_or(Ok(60), |a| a.parse())?;
    let links: usize = args.next().map_or(Ok(1), |a| a.parse())?;
    let names: Vec<String> =
        (0..=links).map(|i| if i == 0 { "odom".into() } else { format!("link{i}") }).collect();
    let start = Stamp::now().as_nanos() - (seconds as i64 + 1) * 1_000_000_000;
    let mut bag = BagWriter::create(&path)?;
    let at = Stamp::from_nanos(start);
    bag.write_static(at, &[StampedTransform::new("map", "odom", at, Se2::new(1.0, 2.0, 0.5))])?;
    let mut batch = Vec::with_capacity(links);
    for i in 0..hz * seconds {
        let t = Stamp::from_nanos(start + (i * 1_000_000_000 / hz) as i64);
        batch.clear();
        for l in 0..links {
            let s = i as f64 * 1e-3 + l as f64;
            batch.push(StampedTransform::new(&names[l], &names[l + 1], t, Se2::new(s.cos(), s.sin(), s)));
        }
        bag.write_dynamic(t, &batch)?;
    }
    let summary = bag.finish()?;
    println!("{}: {} messages, {} transforms", path.display(), summary.messages, summary.transforms);
    Ok(())
}
