//! The Foxglove side of `frametree web --foxglove`, spoken to by a protocol client: a WebSocket
//! client negotiating the Foxglove SDK's subprotocol reads the server info and the channel
//! advertisement (`foxglove.FrameTransforms`, protobuf), subscribes, and decodes the frame
//! transforms it receives: every link, with the values the daemon holds, a moving one moving.

mod common;
mod web_common;

use std::time::Duration;

use common::{Daemon, client, unique_root};
use foxglove::schemas::FrameTransforms;
use frametree::ipc::PublisherBuilder;
use frametree::{Se2, Stamp, StampedTransform};
use futures_util::{SinkExt, StreamExt};
use prost::Message as _;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use web_common::Served;

type Ws = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next JSON message whose `op` is `op`.
async fn next_op(ws: &mut Ws, op: &str) -> serde_json::Value {
    loop {
        match ws.next().await.expect("the server closed").expect("a message") {
            Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                if v["op"] == op {
                    return v;
                }
            }
            _ => continue,
        }
    }
}

/// The next message data of `subscription`, decoded.
async fn next_transforms(ws: &mut Ws, subscription: u32) -> FrameTransforms {
    loop {
        if let Message::Binary(data) = ws.next().await.expect("the server closed").expect("a message") {
            assert_eq!(data[0], 1, "a message-data opcode");
            if u32::from_le_bytes(data[1..5].try_into().unwrap()) == subscription {
                return FrameTransforms::decode(&data[13..]).expect("a FrameTransforms message");
            }
        }
    }
}

#[test]
fn foxglove_clients_receive_the_tree_as_frame_transforms() {
    let daemon = Daemon::start(&unique_root("web-foxglove"), &[]);
    let root = daemon.root.clone();
    client(&root)
        .insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 0.5, 0.3)))
        .unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let robot = {
        let (root, stop) = (root.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut p = PublisherBuilder::new().service(&root).build().unwrap();
            let mut x = 0.0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                x += 0.01;
                // A new publisher's first sends may find the daemon not yet connected to it.
                let _ =
                    p.send(&StampedTransform::new("odom", "base_link", Stamp::now(), Se2::new(x, 0.0, 0.0)));
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let served =
        Served::start(&["web", "--service", &root, "--listen", "127.0.0.1:0", "--foxglove", "127.0.0.1:0"]);
    let addr = served.foxglove.expect("a Foxglove address");

    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    runtime.block_on(async {
        let mut request = format!("ws://{addr}").into_client_request().unwrap();
        request.headers_mut().insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut ws, response) = tokio::time::timeout(Duration::from_secs(10), tokio_tungstenite::connect_async(request))
            .await
            .expect("connect in time")
            .expect("a WebSocket handshake");
        assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");

        let within = Duration::from_secs(20);
        let info = tokio::time::timeout(within, next_op(&mut ws, "serverInfo")).await.expect("serverInfo");
        assert!(info["name"].as_str().unwrap().contains(&root), "{info}");
        let advertise = tokio::time::timeout(within, next_op(&mut ws, "advertise")).await.expect("advertise");
        let channel = advertise["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == "/tf")
            .unwrap_or_else(|| panic!("a /tf channel: {advertise}"));
        assert_eq!(channel["schemaName"], "foxglove.FrameTransforms", "{channel}");
        assert_eq!(channel["encoding"], "protobuf", "{channel}");

        let subscribe = serde_json::json!({ "op": "subscribe", "subscriptions": [{ "id": 7, "channelId": channel["id"] }] });
        ws.send(Message::text(subscribe.to_string())).await.unwrap();

        // The first message with the robot in it: the robot's first updates may reach the
        // daemon after the view's first message.
        let has_robot = |m: &FrameTransforms| m.transforms.iter().any(|t| t.child_frame_id == "base_link");
        let first = tokio::time::timeout(within, async {
            loop {
                let m = next_transforms(&mut ws, 7).await;
                if has_robot(&m) {
                    return m;
                }
            }
        })
        .await
        .expect("frame transforms with the robot");
        let odom = first
            .transforms
            .iter()
            .find(|t| t.parent_frame_id == "map" && t.child_frame_id == "odom")
            .unwrap_or_else(|| panic!("map -> odom in {first:?}"));
        let (v, q) = (odom.translation.unwrap(), odom.rotation.unwrap());
        assert!((v.x - 1.0).abs() < 1e-9 && (v.y - 0.5).abs() < 1e-9 && v.z == 0.0, "{odom:?}");
        assert!((q.z - 0.15f64.sin()).abs() < 1e-9 && (q.w - 0.15f64.cos()).abs() < 1e-9, "{odom:?}");
        let x_of = |m: &FrameTransforms| {
            m.transforms.iter().find(|t| t.child_frame_id == "base_link").map(|t| t.translation.unwrap().x)
        };
        let x0 = x_of(&first).unwrap_or_else(|| panic!("odom -> base_link in {first:?}"));
        let moved = tokio::time::timeout(within, async {
            loop {
                let m = next_transforms(&mut ws, 7).await;
                if x_of(&m).is_some_and(|x| x > x0 + 0.05) {
                    return m;
                }
            }
        })
        .await
        .expect("base_link moves");
        assert!(moved.transforms.iter().any(|t| t.child_frame_id == "odom"), "every link in each message");
    });
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    robot.join().unwrap();
}
