//! A robot's frame tree in one process: `map → odom → base_link → laser`, a robot driving a
//! circle, and the lookups a navigation stack makes, including the errors frametree gives
//! instead of extrapolating.
//!
//! Run it with `cargo run --release -p frametree --example frame_tree`: it builds the library
//! alone (and its dev-dependency proptest), none of the daemon, bench or ROS 2 crates.

use std::f64::consts::PI;

use frametree::nalgebra::Point2;
use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let buffer = Buffer::new();
    let ms = |n: i64| Stamp::from_nanos(n * 1_000_000);

    // Static links: where odom's origin is on the map, and the laser mounted on the robot.
    buffer.insert_static(StampedTransform::new("map", "odom", ms(0), Se2::new(5.0, 2.0, PI / 2.0)))?;
    buffer.insert_static(StampedTransform::new("base_link", "laser", ms(0), Se2::new(0.3, 0.0, 0.0)))?;

    // Odometry at 50 Hz for 2 s: a circle of radius 1 m at 0.5 m/s.
    for i in 0..=100 {
        let t = i as f64 * 0.02;
        let theta = 0.5 * t;
        let pose = Se2::new(theta.sin(), 1.0 - theta.cos(), theta);
        buffer.insert(StampedTransform::new("odom", "base_link", ms(i * 20), pose))?;
    }

    println!("frames: {:?}", buffer.frames()?);
    let latest = buffer.lookup("map", "laser", At::Latest)?;
    println!("laser in map at the latest common time {} s: {:.4}", latest.stamp, latest.transform);

    let between = buffer.lookup("map", "laser", At::Stamp(ms(1_010)))?;
    println!("laser in map at 1.010 s (interpolated): {:.4}", between.transform);

    // A laser return 2 m straight ahead, expressed on the map.
    let hit = between.transform.transform_point(Point2::new(2.0, 0.0));
    println!("a return 2 m ahead of the laser is at ({:.4}, {:.4}) on the map", hit.x, hit.y);

    println!("path of that lookup: {:?}", buffer.chain("map", "laser", At::Latest)?);

    // Where was the laser 1 s ago, seen from where it is now? (through the fixed odom frame)
    let ago = buffer.lookup_between("laser", At::Latest, "laser", At::Stamp(ms(1_000)), "odom")?;
    println!("the laser 1 s ago, in today's laser frame: {:.4}", ago.transform);

    // No extrapolation: asking past the newest odometry is an error that says why.
    match buffer.lookup("map", "laser", At::Stamp(ms(2_500))) {
        Ok(t) => println!("unexpected: {t:?}"),
        Err(e) => println!("at 2.5 s: {e}"),
    }
    match buffer.lookup("map", "gripper", At::Latest) {
        Ok(t) => println!("unexpected: {t:?}"),
        Err(e) => println!("gripper: {e}"),
    }
    Ok(())
}
