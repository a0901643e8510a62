//! Who may attach to a daemon's services: a real daemon, and a stranger (this test process,
//! with iceoryx2 ports of its own) trying every port only the daemon may hold. Each attempt is
//! refused when the port is made; a stranger that made a service first, or holds the daemon's
//! port, stops the daemon's start with the reason; and a publisher beside the refused stranger
//! gets every update stored.

mod common;

use std::time::Duration;

use common::{Daemon, run, unique_root};
use frametree::ipc::names::{Limits, Names};
use frametree::ipc::{PublisherBuilder, domain};
use frametree::wire::{Record, Reply, Request, UpdateHeader, WireTransform};
use frametree::{Se2, Stamp, StampedTransform};
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::server::ServerCreateError;

fn stranger() -> Node<domain::Service> {
    NodeBuilder::new().config(&domain::config()).create::<domain::Service>().expect("a node")
}

#[test]
fn a_stranger_is_refused_every_port_only_the_daemon_holds_and_publishers_keep_their_rate() {
    let daemon = Daemon::start(&unique_root("authority"), &[]);
    let names = Names::new(&daemon.root).unwrap();
    let node = stranger();

    // The updates: a subscriber that never reads would make every publisher's send wait.
    let updates = node
        .service_builder(&names.updates())
        .publish_subscribe::<[WireTransform]>()
        .user_header::<UpdateHeader>()
        .open()
        .expect("the update service is open to publishers");
    let squatter = updates.subscriber_builder().create();
    assert!(
        matches!(squatter, Err(SubscriberCreateError::ExceedsMaxSupportedSubscribers)),
        "a second subscriber of the updates is refused: {squatter:?}"
    );
    let wider = node
        .service_builder(&names.updates())
        .publish_subscribe::<[WireTransform]>()
        .user_header::<UpdateHeader>()
        .max_subscribers(2)
        .open();
    assert!(wider.is_err(), "the update service cannot be opened as one with room for two subscribers");

    let wake = node.service_builder(&names.daemon_wake()).event().open().expect("the wake-up is open");
    let listener = wake.listener_builder().create();
    assert!(matches!(listener, Err(ListenerCreateError::ExceedsMaxSupportedListeners)), "{listener:?}");

    let changed = node.service_builder(&names.changed()).event().open().expect("the change event is open");
    let notifier = changed.notifier_builder().create();
    assert!(matches!(notifier, Err(NotifierCreateError::ExceedsMaxSupportedNotifiers)), "{notifier:?}");

    let rpc = node
        .service_builder(&names.rpc())
        .request_response::<Request, [Record]>()
        .response_user_header::<Reply>()
        .open()
        .expect("the request service is open to clients");
    let server = rpc.server_builder().create();
    assert!(matches!(server, Err(ServerCreateError::ExceedsMaxSupportedServers)), "{server:?}");

    // Beside the refused stranger, more updates than the daemon's queue holds all arrive.
    let sends = Limits::default().update_queue * 3;
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let start = Stamp::now();
    let update = |i: usize| {
        let stamp = start.saturating_add(Duration::from_micros(i as u64));
        StampedTransform::new("odom", "base", stamp, Se2::new(i as f64, 0.0, 0.0))
    };
    // A new publisher's first send may find the daemon not connected to it yet.
    let first = common::eventually(Duration::from_secs(5), || publisher.send(&update(0)).ok());
    assert!(first.is_some(), "the daemon takes the publisher's first update");
    for i in 1..sends {
        publisher.send(&update(i)).unwrap_or_else(|e| panic!("send {i} of {sends}: {e}"));
        std::thread::sleep(Duration::from_micros(100));
    }
    publisher.flush().expect("everything sent is settled");
    let delivery = publisher.delivery();
    assert_eq!((delivery.sent, delivery.stored), (sends as u64, sends as u64), "{delivery:?}");
    assert_eq!((delivery.refused, delivery.lost, delivery.pending), (0, 0, 0), "{delivery:?}");
}

/// The update service of `root` made by a stranger as the daemon makes it, but for
/// `subscribers` subscribers.
fn updates_made_like_the_daemons(
    node: &Node<domain::Service>,
    root: &str,
    subscribers: usize,
) -> PubSubFactory<domain::Service, [WireTransform], UpdateHeader> {
    let limits = Limits::default();
    node.service_builder(&Names::new(root).unwrap().updates())
        .publish_subscribe::<[WireTransform]>()
        .user_header::<UpdateHeader>()
        .max_publishers(limits.publishers)
        .max_subscribers(subscribers)
        .max_nodes(limits.nodes())
        .subscriber_max_buffer_size(limits.update_queue)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(false)
        .create()
        .expect("the stranger makes the update service")
}

/// `frametree serve` on `root`: it must fail; its error message.
fn refused_start(root: &str) -> String {
    let out = run(&["serve", "-q", "--no-state", "--service", root]);
    assert!(!out.status.success(), "the daemon must not start");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn an_update_service_made_by_a_stranger_with_room_for_two_stops_the_daemon_with_the_reason() {
    let root = unique_root("authority-made");
    let node = stranger();
    let _made = updates_made_like_the_daemons(&node, &root, 2);
    let error = refused_start(&root);
    assert!(error.contains("admits 2 subscribers where frametree's daemon is the only one"), "{error}");
    assert!(!error.contains("{ ") && !error.contains("(Some("), "no Debug dump: {error}");
}

#[test]
fn a_stranger_holding_the_daemons_only_subscriber_is_named_by_its_pid() {
    let root = unique_root("authority-taken");
    let node = stranger();
    // Made as the daemon makes it, so that only the port is in the way.
    let updates = updates_made_like_the_daemons(&node, &root, 1);
    let _squatter = updates.subscriber_builder().create().unwrap();
    let error = refused_start(&root);
    assert!(error.contains("another process holds the subscriber port of"), "{error}");
    assert!(error.contains(&format!("pid {}", std::process::id())), "the holder is named: {error}");
}
