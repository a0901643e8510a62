//! The Foxglove side: the same frames, served in the Foxglove WebSocket protocol
//! (`foxglove.websocket.v1`) by the Foxglove SDK, as `foxglove.FrameTransforms` on the topic
//! [`TOPIC`], so that Foxglove's 3D panel draws frametree's tree. Every link's newest value is
//! sent whenever a poll saw a change (at most the poller's 30 Hz), and at least once a second
//! so that a panel opened later learns the static links too (the protocol does not latch).

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use foxglove::schemas::{FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3};
use foxglove::{Context, WebSocketServer, WebSocketServerHandle};
use tokio::sync::watch;

use super::view::{LinkRow, Snapshot};

/// The topic of the frame transforms.
pub const TOPIC: &str = "/tf";

/// How often the tree is resent when nothing changed.
const REFRESH: Duration = Duration::from_secs(1);

/// The links as Foxglove frame transforms: one per link, `parent_from_child` in 3D (z = 0,
/// a rotation about z), stamped with the link's newest stamp.
pub fn frame_transforms(links: &[LinkRow]) -> FrameTransforms {
    let stamp = |ns: i64| {
        let ns = ns.max(0);
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        Timestamp::new(sec, (ns % 1_000_000_000) as u32)
    };
    FrameTransforms {
        transforms: links
            .iter()
            .map(|l| FrameTransform {
                timestamp: Some(stamp(l.newest_ns)),
                parent_frame_id: l.parent.clone(),
                child_frame_id: l.child.clone(),
                translation: Some(Vector3 { x: l.pose.x, y: l.pose.y, z: 0.0 }),
                rotation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: (l.pose.theta / 2.0).sin(),
                    w: (l.pose.theta / 2.0).cos(),
                }),
            })
            .collect(),
    }
}

/// Starts the Foxglove WebSocket server on `addr` (port 0: any free port) and the task that
/// feeds it from `snapshots`; returns the server's handle and its address.
///
/// # Errors
/// The SDK's, e.g. when the address is taken.
pub async fn start(
    addr: SocketAddr,
    name: &str,
    mut snapshots: watch::Receiver<Arc<Snapshot>>,
) -> Result<(WebSocketServerHandle, SocketAddr), foxglove::FoxgloveError> {
    let context = Context::new();
    let channel = context.channel_builder(TOPIC).build::<FrameTransforms>();
    let server = WebSocketServer::new()
        .name(name)
        .bind(addr.ip().to_string(), addr.port())
        .context(&context)
        .start()
        .await?;
    let bound = SocketAddr::new(addr.ip(), server.port());
    tokio::spawn(async move {
        loop {
            tokio::select! {
                changed = snapshots.changed() => if changed.is_err() { break },
                () = tokio::time::sleep(REFRESH) => {}
            }
            let snapshot = Arc::clone(&snapshots.borrow_and_update());
            if snapshot.daemon.up && !snapshot.links.is_empty() {
                channel.log(&frame_transforms(&snapshot.links));
            }
        }
        // Keep the context (and with it the channel's sink) alive as long as the feed runs.
        drop(context);
    });
    Ok((server, bound))
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::Se2;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn a_link_becomes_a_rotation_about_z_and_its_stamp() {
        let link = LinkRow::bare("odom", "base", "dynamic", Se2::new(1.0, -2.0, FRAC_PI_2), 3_250_000_000);
        let t = &frame_transforms(&[link]).transforms[0];
        assert_eq!((t.parent_frame_id.as_str(), t.child_frame_id.as_str()), ("odom", "base"));
        assert_eq!(t.timestamp, Some(Timestamp::new(3, 250_000_000)));
        let (v, q) = (t.translation.unwrap(), t.rotation.unwrap());
        assert_eq!((v.x, v.y, v.z), (1.0, -2.0, 0.0));
        let half = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.z - half).abs() < 1e-12 && (q.w - half).abs() < 1e-12 && q.x == 0.0 && q.y == 0.0);
    }
}
