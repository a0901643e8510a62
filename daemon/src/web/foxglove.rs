//! The Foxglove side: the same frames, served in the Foxglove WebSocket protocol (subprotocol
//! `foxglove.sdk.v1`, or the older name `foxglove.websocket.v1`) as `foxglove.FrameTransforms`
//! on the topic [`TOPIC`], so that Foxglove's 3D panel draws frametree's tree. Every link's
//! newest value is sent whenever a poll saw a change (at most the poller's 30 Hz), and at least
//! once a second so that a panel opened later learns the static links too (the protocol does
//! not latch).
//!
//! The server is this module's own (tokio-tungstenite, with the Foxglove SDK's message types
//! and schemas), not the SDK's: the SDK's server answers every handshake, and this one first
//! checks the `Origin` ([`Origins`]) and, on loopback, the `Host`, refusing other web pages
//! with 403 before the upgrade.

use std::sync::Arc;
use std::time::Duration;

use foxglove::Encode as _;
use foxglove::schemas::{FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3};
use foxglove::ws_protocol::client::ClientMessage;
use foxglove::ws_protocol::schema::Schema;
use foxglove::ws_protocol::server::advertise::{Advertise, Channel};
use foxglove::ws_protocol::server::{MessageData, ServerInfo};
use foxglove::ws_protocol::{BinaryMessage as _, JsonMessage as _};
use futures_util::{SinkExt as _, StreamExt as _};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};

use super::origin::Origins;
use super::view::{LinkRow, Snapshot};

/// The topic of the frame transforms.
pub const TOPIC: &str = "/tf";

/// The subprotocols spoken, newest name first.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The id of the one channel.
const CHANNEL_ID: u64 = 1;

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

/// Who may connect: the origins, and (on loopback) the `Host` values answered.
#[derive(Clone, Debug)]
pub struct Gate {
    /// The allowed origins.
    pub origins: Origins,
    /// The `Host` values answered; `None`: any (`--allow-remote`).
    pub hosts: Option<Vec<String>>,
}

impl Gate {
    /// The handshake's answer: the response with the chosen subprotocol, or a refusal.
    #[allow(clippy::result_large_err)] // tungstenite's callback type
    fn check(&self, request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
        let header = |name: &str| request.headers().get(name).and_then(|v| v.to_str().ok());
        let refuse = |status: StatusCode, why: String| {
            let mut refusal = ErrorResponse::new(Some(why));
            *refusal.status_mut() = status;
            refusal
        };
        let host = header("host").unwrap_or("");
        if let Some(hosts) = &self.hosts
            && !hosts.iter().any(|h| h.eq_ignore_ascii_case(host))
        {
            let why = format!(
                "this server answers only to Host {} (pass --allow-remote to serve others)",
                hosts[0]
            );
            return Err(refuse(StatusCode::FORBIDDEN, why));
        }
        if let Some(origin) = header("origin")
            && !self.origins.allows(Some(origin), host)
        {
            return Err(refuse(StatusCode::FORBIDDEN, Origins::refusal(origin)));
        }
        let offered: Vec<&str> = request
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .map(str::trim)
            .collect();
        let Some(chosen) = SUBPROTOCOLS.iter().find(|p| offered.contains(p)) else {
            let why = format!("offer the WebSocket subprotocol {}", SUBPROTOCOLS[0]);
            return Err(refuse(StatusCode::BAD_REQUEST, why));
        };
        response.headers_mut().insert("sec-websocket-protocol", HeaderValue::from_static(chosen));
        Ok(response)
    }
}

/// The running Foxglove server; dropping it stops accepting (connections end with the runtime).
pub struct FoxgloveServer {
    accept: tokio::task::JoinHandle<()>,
}

impl Drop for FoxgloveServer {
    fn drop(&mut self) {
        self.accept.abort();
    }
}

/// The channel advertisement of [`TOPIC`].
fn advertisement() -> String {
    let channel = FrameTransforms::get_schema().and_then(|schema| {
        let schema = Schema::new(schema.name, schema.encoding, schema.data);
        Channel::builder(CHANNEL_ID, TOPIC, FrameTransforms::get_message_encoding())
            .with_schema(schema)
            .build()
            .ok()
    });
    Advertise::new(channel).to_string()
}

/// Starts the Foxglove WebSocket server on `listener` (already bound), fed from `snapshots`,
/// named `name`, admitting what `gate` lets through.
pub fn start(
    listener: TcpListener,
    name: &str,
    snapshots: watch::Receiver<Arc<Snapshot>>,
    gate: Gate,
) -> FoxgloveServer {
    let (name, gate) = (Arc::new(name.to_owned()), Arc::new(gate));
    let accept = tokio::spawn(async move {
        while let Ok((stream, peer)) = listener.accept().await {
            let (name, gate, snapshots) = (Arc::clone(&name), Arc::clone(&gate), snapshots.clone());
            tokio::spawn(async move {
                if let Err(e) = serve(stream, &name, &gate, snapshots).await {
                    tracing::debug!(%peer, "a Foxglove connection ended: {e}");
                }
            });
        }
    });
    FoxgloveServer { accept }
}

/// One connection: the handshake through the gate, the server info and advertisement, then
/// the frame transforms to each of its subscriptions of the channel.
async fn serve(
    stream: TcpStream,
    name: &str,
    gate: &Gate,
    mut snapshots: watch::Receiver<Arc<Snapshot>>,
) -> Result<(), tokio_tungstenite::tungstenite::Error> {
    let mut ws =
        tokio_tungstenite::accept_hdr_async(stream, |req: &Request, res| gate.check(req, res)).await?;
    ws.send(Message::text(ServerInfo::new(name).to_string())).await?;
    ws.send(Message::text(advertisement())).await?;
    let mut subscriptions: Vec<u32> = Vec::new();
    let mut refresh = tokio::time::interval(REFRESH);
    snapshots.mark_changed();
    loop {
        tokio::select! {
            message = ws.next() => {
                let Some(message) = message else { return Ok(()) };
                match ClientMessage::try_from(&message?) {
                    Ok(ClientMessage::Subscribe(s)) => {
                        let new = s.subscriptions.iter().filter(|s| s.channel_id == CHANNEL_ID).map(|s| s.id);
                        subscriptions.extend(new);
                        snapshots.mark_changed();
                    }
                    Ok(ClientMessage::Unsubscribe(u)) => subscriptions.retain(|id| !u.subscription_ids.contains(id)),
                    // Anything else (parameters, services, ...) is not offered: ignored.
                    _ => {}
                }
                continue;
            }
            changed = snapshots.changed() => if changed.is_err() { return Ok(()) },
            _ = refresh.tick() => {}
        }
        let snapshot = Arc::clone(&snapshots.borrow_and_update());
        if subscriptions.is_empty() || !snapshot.daemon.up || snapshot.links.is_empty() {
            continue;
        }
        let mut payload = Vec::new();
        if frame_transforms(&snapshot.links).encode(&mut payload).is_err() {
            continue;
        }
        let now = u64::try_from(frametree::Stamp::now().as_nanos()).unwrap_or(0);
        for &id in &subscriptions {
            ws.send(Message::binary(MessageData::new(id, now, payload.as_slice()).to_bytes())).await?;
        }
    }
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
