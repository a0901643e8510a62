//! The message filter over an in-process buffer: each failure reason, the order messages come
//! back in, messages ready at `add`, several targets, the tolerance, the blocking wait and the
//! tokio stream.

use std::sync::Arc;
use std::time::Duration;

use frametree::{At, Buffer, FailureReason, MessageFilter, Se2, Stamp, StampedTransform, TransformSource};

fn s(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs)
}

/// odom ← base_link at `secs`, with x = the time, so a lookup's answer says when it was for.
fn drive(buffer: &Buffer, secs: &[f64]) {
    for t in secs {
        buffer.insert(StampedTransform::new("odom", "base_link", s(*t), Se2::new(*t, 0.0, 0.0))).unwrap();
    }
}

fn messages<M: Clone, S: TransformSource>(filter: &mut MessageFilter<M, S>) -> Vec<M> {
    filter.poll().into_iter().map(|r| r.message).collect()
}

#[test]
fn a_message_answerable_when_added_comes_back_and_never_counts_toward_the_queue() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 1);
    filter.add("base_link", s(5.0), "waits");
    for i in 0..3 {
        filter.add("base_link", s(0.5), i.to_string().leak() as &str);
    }
    let ready = filter.poll();
    assert_eq!(ready.iter().map(|r| r.message).collect::<Vec<_>>(), ["0", "1", "2"]);
    assert!(ready[0].transform().transform.approx_eq(&Se2::new(0.5, 0.0, 0.0), 1e-9));
    assert_eq!(ready[0].transform().parent, "odom");
    assert_eq!(filter.waiting(), 1);
    assert_eq!(filter.counters().queue_full, 0);
    assert_eq!(filter.counters().passed, 3);
}

#[test]
fn queue_full_gives_up_the_oldest_waiting_message() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 2);
    for (i, t) in [2.0, 3.0, 4.0].iter().enumerate() {
        filter.add("base_link", s(*t), i);
    }
    let failures = filter.failures();
    assert_eq!(failures.len(), 1);
    assert_eq!((failures[0].message, failures[0].reason), (0, FailureReason::QueueFull));
    assert_eq!(failures[0].stamp, s(2.0));
    drive(&buffer, &[5.0]);
    assert_eq!(messages(&mut filter), [1, 2]);
    assert_eq!(filter.counters().queue_full, 1);
}

#[test]
fn a_message_older_than_the_data_is_out_the_back_at_once_or_once_the_data_moves_on() {
    let buffer = Buffer::with_cache_duration(Duration::from_secs(1));
    drive(&buffer, &[10.0, 11.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    filter.add("base_link", s(9.0), "too old");
    filter.add("base_link", s(11.5), "waits, then too old");
    assert_eq!(filter.waiting(), 1);
    // The cache keeps 1 s: 10 and 11 go, and 11.5 is then before the oldest sample.
    drive(&buffer, &[12.0, 13.0]);
    assert!(filter.poll().is_empty());
    let failures = filter.failures();
    let got: Vec<_> = failures.iter().map(|f| (f.message, f.reason)).collect();
    assert_eq!(
        got,
        [("too old", FailureReason::OutTheBack), ("waits, then too old", FailureReason::OutTheBack)]
    );
    assert_eq!(filter.counters().out_the_back, 2);
}

#[test]
fn no_transform_when_the_timeout_passes() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    let mut filter =
        MessageFilter::builder(&buffer, "odom").timeout(Duration::from_millis(30)).build::<&str>();
    filter.add("laser", s(0.5), "laser never comes");
    // `wait` returns once the waiting message's time is up (the 30 s are only a guard).
    assert!(filter.wait(Duration::from_secs(30)).is_empty());
    let failures = filter.failures();
    assert_eq!(failures.len(), 1);
    assert_eq!((failures[0].message, failures[0].reason), ("laser never comes", FailureReason::NoTransform));
    assert_eq!(filter.waiting(), 0);
}

#[test]
fn empty_and_invalid_frame_ids_are_given_up_at_once() {
    let buffer = Buffer::new();
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    filter.add("", s(1.0), 1);
    filter.add("/leading_slash", s(1.0), 2);
    let reasons: Vec<_> = filter.failures().iter().map(|f| (f.message, f.reason)).collect();
    assert_eq!(reasons, [(1, FailureReason::EmptyFrameId), (2, FailureReason::InvalidFrameId)]);
    let c = filter.counters();
    assert_eq!((c.added, c.empty_frame_id, c.invalid_frame_id, c.failed()), (2, 1, 1, 2));
}

#[test]
fn messages_ready_at_the_same_time_come_back_in_the_order_added() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    filter.add("base_link", s(3.0), "first, waits");
    filter.add("base_link", s(0.5), "second, ready at add");
    filter.add("base_link", s(2.0), "third, waits");
    drive(&buffer, &[4.0]);
    assert_eq!(messages(&mut filter), ["first, waits", "second, ready at add", "third, waits"]);
}

#[test]
fn later_messages_of_a_frame_wait_behind_an_earlier_one_and_all_come_back() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    for i in 1..=100 {
        filter.add("base_link", s(i as f64 * 0.01), i);
    }
    filter.add("unknown", s(0.5), 0);
    drive(&buffer, &[0.5]);
    assert_eq!(messages(&mut filter), (1..=50).collect::<Vec<_>>());
    drive(&buffer, &[1.0]);
    assert_eq!(messages(&mut filter), (51..=100).collect::<Vec<_>>());
    assert_eq!(filter.waiting(), 1, "the message of the unknown frame still waits");
}

#[test]
fn several_targets_and_a_tolerance() {
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    buffer
        .insert_static(StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(10.0, 0.0, 0.0)))
        .unwrap();
    let mut filter = MessageFilter::builder(&buffer, "odom")
        .target("map")
        .tolerance(Duration::from_millis(600))
        .build::<u8>();
    filter.add("base_link", s(0.5), 7);
    assert!(filter.poll().is_empty(), "the data must reach 0.5 s + 0.6 s");
    drive(&buffer, &[1.2]);
    let ready = filter.poll();
    assert_eq!(ready.len(), 1);
    let [odom, map] = &ready[0].transforms[..] else { panic!("two transforms") };
    assert!(odom.parent == "odom" && map.parent == "map");
    assert!(map.transform.approx_eq(&Se2::new(10.5, 0.0, 0.0), 1e-9));
}

#[test]
fn failures_go_to_the_callback_when_there_is_one() {
    let buffer = Buffer::new();
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
    let sink = Arc::clone(&seen);
    filter.on_failure(move |f| sink.lock().unwrap().push((f.message, f.reason)));
    filter.add("", s(0.0), 'a');
    assert_eq!(*seen.lock().unwrap(), [('a', FailureReason::EmptyFrameId)]);
    assert!(filter.failures().is_empty());
}

#[test]
fn uncollected_failures_beyond_the_capacity_are_counted() {
    let buffer = Buffer::new();
    let mut filter = MessageFilter::builder(&buffer, "odom").failure_capacity(2).build::<u32>();
    for i in 0..5 {
        filter.add("", s(0.0), i);
    }
    assert_eq!(filter.failures().iter().map(|f| f.message).collect::<Vec<_>>(), [3, 4]);
    assert_eq!((filter.counters().empty_frame_id, filter.counters().failures_not_kept), (5, 3));
}

#[test]
fn wait_blocks_until_another_thread_provides_the_transform() {
    let buffer = Arc::new(Buffer::new());
    drive(&buffer, &[0.0]);
    let mut filter = MessageFilter::new(Arc::clone(&buffer), "odom", 0);
    filter.add("base_link", s(0.5), "scan");
    let writer = Arc::clone(&buffer);
    let t = std::thread::spawn(move || drive(&writer, &[1.0]));
    let mut ready = Vec::new();
    while ready.is_empty() {
        ready = filter.wait(Duration::from_secs(30));
    }
    t.join().unwrap();
    assert_eq!(ready[0].message, "scan");
}

#[tokio::test(flavor = "current_thread")]
async fn as_a_stream_it_yields_messages_as_their_transforms_arrive() {
    let buffer = Arc::new(Buffer::new());
    drive(&buffer, &[0.0]);
    let mut filter = MessageFilter::new(Arc::clone(&buffer), "odom", 0);
    filter.add("base_link", s(0.25), 1);
    filter.add("base_link", s(0.75), 2);
    let writer = Arc::clone(&buffer);
    let t = std::thread::spawn(move || drive(&writer, &[0.5, 1.0]));
    let mut got = Vec::new();
    while got.len() < 2 {
        let next = tokio::time::timeout(Duration::from_secs(30), filter.next_ready())
            .await
            .expect("a message within the guard");
        got.push(next.message);
    }
    t.join().unwrap();
    assert_eq!(got, [1, 2]);
}

#[test]
fn at_latest_is_not_what_a_filter_uses() {
    // The filter looks up each message at its own stamp, never at the latest time.
    let buffer = Buffer::new();
    drive(&buffer, &[0.0, 1.0]);
    let mut filter = MessageFilter::new(&buffer, "odom", 0);
    filter.add("base_link", s(0.25), ());
    let ready = filter.poll();
    assert_eq!(ready[0].stamp, s(0.25));
    assert_eq!(
        ready[0].transform().stamp,
        buffer.lookup("odom", "base_link", At::Stamp(s(0.25))).unwrap().stamp
    );
}
