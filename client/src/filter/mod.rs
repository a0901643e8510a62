//! [`MessageFilter`]: holds messages until their transform can be looked up, as
//! `tf2_ros::MessageFilter` does, over any [`TransformSource`].
//!
//! Add a message with its frame id and stamp; the filter hands it back with
//! `target ← frame` at its stamp (one transform per target frame) once that can be looked up,
//! or gives it up with a [`FailureReason`]:
//! - `queue_full`: more than `queue_size` messages wait, so the oldest waiting one is dropped
//!   (`queue_size` 0: no limit);
//! - `out_the_back`: the message is older than what the source still holds for its path;
//! - `no_transform`: not answerable within the filter's timeout (none by default: it waits
//!   until one of the other reasons applies);
//! - `empty_frame_id`, `invalid_frame_id`: it names no frame, or one that can never exist.
//!
//! A message answerable when added is handed back at once (it never waits, so it never counts
//! toward the queue). Messages come back in the order they were added among those ready at
//! the same moment. With a tolerance the filter waits until the data reaches `stamp +
//! tolerance` (tf2's `setTolerance`).
//!
//! Use it by calling [`MessageFilter::poll`] when convenient, blocking in
//! [`MessageFilter::wait`], or as a tokio [`Stream`](futures_core::Stream) of [`Ready`]
//! messages (`filter.next().await` with `futures::StreamExt`). Waits wake on the source's
//! [`ChangeSignal`]: for a [`Client`](crate::ipc::Client), the daemon's announcements of
//! changes; for a source without one (an in-process [`Buffer`](crate::Buffer)) they look again
//! every 0.5–10 ms. Failures are counted ([`MessageFilter::counters`]), kept for
//! [`MessageFilter::failures`] (or handed to [`MessageFilter::on_failure`]'s callback), and
//! logged once with counts (see `report`) rather than a line per message.
//!
//! ```
//! use frametree::{At, Buffer, FailureReason, MessageFilter, Se2, Stamp, StampedTransform};
//! let buffer = Buffer::new();
//! let mut filter = MessageFilter::new(&buffer, "odom", 10);
//! filter.add("base_link", Stamp::from_nanos(150), "scan 1");
//! filter.add("", Stamp::from_nanos(150), "scan without a frame");
//! assert!(filter.poll().is_empty(), "nothing known yet: it waits");
//! for ns in [100, 200] {
//!     let t = StampedTransform::new("odom", "base_link", Stamp::from_nanos(ns), Se2::new(ns as f64, 0.0, 0.0));
//!     buffer.insert(t)?;
//! }
//! let ready = filter.poll();
//! assert_eq!(ready[0].message, "scan 1");
//! assert!(ready[0].transforms[0].transform.approx_eq(&Se2::new(150.0, 0.0, 0.0), 1e-9));
//! assert_eq!(filter.failures()[0].reason, FailureReason::EmptyFrameId);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod changes;
mod check;
mod reason;
mod report;
mod stream;

use std::collections::VecDeque;
use std::pin::Pin;
use std::time::{Duration, Instant};

pub use changes::ChangeSignal;
pub use reason::{Failure, FailureReason, FilterCounters};
pub use report::REPORT_EVERY;

use check::{Check, check};
use report::DropReport;

use crate::frame::FrameName;
use crate::source::TransformSource;
use crate::stamped::StampedTransform;
use crate::time::Stamp;

/// How many given-up messages a filter keeps for [`MessageFilter::failures`] unless told
/// otherwise; older ones are dropped (and counted) when nobody collects them.
pub const DEFAULT_FAILURE_CAPACITY: usize = 1000;

/// A message handed back with its transforms.
#[derive(Clone, Debug, PartialEq)]
pub struct Ready<M> {
    /// The message.
    pub message: M,
    /// Its frame id.
    pub frame_id: FrameName,
    /// Its stamp.
    pub stamp: Stamp,
    /// `target ← frame_id` at `stamp`, one per target frame, in the order they were given.
    pub transforms: Vec<StampedTransform>,
}

impl<M> Ready<M> {
    /// The transform to the first target frame.
    pub fn transform(&self) -> &StampedTransform {
        &self.transforms[0]
    }
}

/// A message that waits for its transforms.
struct Waiting<M> {
    seq: u64,
    frame: FrameName,
    stamp: Stamp,
    deadline: Option<Instant>,
    message: M,
}

/// Builds a [`MessageFilter`].
#[derive(Clone, Debug)]
pub struct MessageFilterBuilder<S> {
    source: S,
    targets: Vec<FrameName>,
    queue_size: usize,
    timeout: Option<Duration>,
    tolerance: Duration,
    failure_capacity: usize,
}

impl<S: TransformSource> MessageFilterBuilder<S> {
    /// A filter to `target` on `source`: no queue limit, no timeout, no tolerance.
    pub fn new(source: S, target: &str) -> MessageFilterBuilder<S> {
        MessageFilterBuilder {
            source,
            targets: vec![FrameName::new(target)],
            queue_size: 0,
            timeout: None,
            tolerance: Duration::ZERO,
            failure_capacity: DEFAULT_FAILURE_CAPACITY,
        }
    }

    /// Also hand back the transform to `frame` (messages wait until every target's is there).
    pub fn target(mut self, frame: &str) -> MessageFilterBuilder<S> {
        self.targets.push(FrameName::new(frame));
        self
    }

    /// How many messages may wait (0: no limit); default 0.
    pub fn queue_size(mut self, queue_size: usize) -> MessageFilterBuilder<S> {
        self.queue_size = queue_size;
        self
    }

    /// Give a message up as `no_transform` once it waited this long; default: never.
    pub fn timeout(mut self, timeout: Duration) -> MessageFilterBuilder<S> {
        self.timeout = Some(timeout);
        self
    }

    /// Wait until the data reaches `stamp + tolerance`; default zero.
    pub fn tolerance(mut self, tolerance: Duration) -> MessageFilterBuilder<S> {
        self.tolerance = tolerance;
        self
    }

    /// How many given-up messages to keep for [`MessageFilter::failures`].
    pub fn failure_capacity(mut self, capacity: usize) -> MessageFilterBuilder<S> {
        self.failure_capacity = capacity;
        self
    }

    /// The filter; it asks the source for its [`ChangeSignal`] now.
    pub fn build<M>(self) -> MessageFilter<M, S> {
        let signal = self.source.changes();
        MessageFilter {
            signal,
            targets: self.targets,
            queue_size: self.queue_size,
            timeout: self.timeout,
            tolerance: self.tolerance,
            failure_capacity: self.failure_capacity,
            source: self.source,
            next_seq: 0,
            waiting: VecDeque::new(),
            spare: VecDeque::new(),
            ready: VecDeque::new(),
            failures: VecDeque::new(),
            on_failure: None,
            counters: FilterCounters::default(),
            report: DropReport::default(),
            timer: None,
            pause: MIN_PAUSE,
        }
    }
}

/// Holds messages until their transforms can be looked up; see the [module docs](self).
///
/// ```
/// use frametree::{Buffer, FailureReason, MessageFilter, Se2, Stamp, StampedTransform};
/// use std::time::Duration;
/// let buffer = Buffer::new();
/// buffer.insert_static(StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(1.0, 0.0, 0.0)))?;
/// for ns in [100, 200] {
///     buffer.insert(StampedTransform::new("odom", "laser", Stamp::from_nanos(ns), Se2::identity()))?;
/// }
/// // Each message comes back with one transform per target frame, in the order given.
/// let mut filter = MessageFilter::builder(&buffer, "odom").target("map").queue_size(1).build();
/// filter.add("laser", Stamp::from_nanos(150), 1);
/// filter.add("laser", Stamp::from_nanos(300), 2);
/// filter.add("laser", Stamp::from_nanos(400), 3);
/// let ready = filter.poll();
/// assert_eq!((ready.len(), ready[0].message), (1, 1));
/// assert_eq!(ready[0].transforms[1].parent, "map");
/// assert!(ready[0].transforms[1].transform.approx_eq(&Se2::new(1.0, 0.0, 0.0), 1e-12));
/// // A queue of one: the message at 300 ns made room for the one at 400 ns.
/// assert_eq!((filter.waiting(), filter.failures()[0].reason), (1, FailureReason::QueueFull));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct MessageFilter<M, S: TransformSource> {
    source: S,
    targets: Vec<FrameName>,
    queue_size: usize,
    timeout: Option<Duration>,
    tolerance: Duration,
    failure_capacity: usize,
    signal: Option<ChangeSignal>,
    next_seq: u64,
    waiting: VecDeque<Waiting<M>>,
    /// The allocation `refresh` moves the still-waiting messages into.
    spare: VecDeque<Waiting<M>>,
    ready: VecDeque<(u64, Ready<M>)>,
    failures: VecDeque<Failure<M>>,
    on_failure: Option<Box<dyn FnMut(Failure<M>) + Send>>,
    counters: FilterCounters,
    report: DropReport,
    /// The stream's wake-up for the next deadline (or the next look of a source without a
    /// change signal).
    timer: Option<Pin<Box<tokio::time::Sleep>>>,
    /// The current pause between looks of a source without a change signal.
    pause: Duration,
}

/// The pauses between looks of a source without a change signal.
const MIN_PAUSE: Duration = Duration::from_micros(500);
const MAX_PAUSE: Duration = Duration::from_millis(10);

impl<M, S: TransformSource> std::fmt::Debug for MessageFilter<M, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageFilter")
            .field("targets", &self.targets)
            .field("waiting", &self.waiting.len())
            .field("counters", &self.counters)
            .finish()
    }
}

impl<S: TransformSource> MessageFilter<(), S> {
    /// A builder for a filter to `target` on `source` (the message type is chosen at
    /// [`MessageFilterBuilder::build`]).
    pub fn builder(source: S, target: &str) -> MessageFilterBuilder<S> {
        MessageFilterBuilder::new(source, target)
    }
}

impl<M, S: TransformSource> MessageFilter<M, S> {
    /// A filter handing messages back with `target ← frame`, at most `queue_size` waiting
    /// (0: no limit), no timeout, no tolerance.
    pub fn new(source: S, target: &str, queue_size: usize) -> MessageFilter<M, S> {
        MessageFilterBuilder::new(source, target).queue_size(queue_size).build()
    }

    /// The source it looks up in.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// The target frames.
    pub fn targets(&self) -> &[FrameName] {
        &self.targets
    }

    /// What it did so far.
    pub fn counters(&self) -> FilterCounters {
        self.counters
    }

    /// How many messages wait.
    pub fn waiting(&self) -> usize {
        self.waiting.len()
    }

    /// The signal its waits wake on, if the source has one.
    pub fn change_signal(&self) -> Option<&ChangeSignal> {
        self.signal.as_ref()
    }

    /// Hands every given-up message to `callback` from now on, instead of keeping them.
    pub fn on_failure(&mut self, callback: impl FnMut(Failure<M>) + Send + 'static) {
        self.on_failure = Some(Box::new(callback));
    }

    /// Adds a message of `frame_id` at `stamp`: ready for [`MessageFilter::poll`] at once if
    /// its transforms can be looked up now, given up if it never can be, waiting otherwise
    /// (which may give the oldest waiting message up as `queue_full`).
    pub fn add(&mut self, frame_id: &str, stamp: Stamp, message: M) {
        self.counters.added += 1;
        let seq = self.next_seq;
        self.next_seq += 1;
        let frame = FrameName::new(frame_id);
        match check(&self.source, &self.targets, frame_id, stamp, self.tolerance) {
            Check::Ready(transforms) => self.pass(seq, Ready { message, frame_id: frame, stamp, transforms }),
            Check::Fail(reason) => self.fail(Failure { message, frame_id: frame, stamp, reason }),
            Check::Wait { .. } => {
                if self.queue_size > 0
                    && self.waiting.len() >= self.queue_size
                    && let Some(oldest) = self.waiting.pop_front()
                {
                    self.fail_waiting(oldest, FailureReason::QueueFull);
                }
                let deadline = self.timeout.map(|t| Instant::now() + t);
                self.waiting.push_back(Waiting { seq, frame, stamp, deadline, message });
            }
        }
    }

    /// Looks again at every waiting message and returns those ready now (and any handed back
    /// at `add`), in the order they were added. Messages whose time is up are given up.
    pub fn poll(&mut self) -> Vec<Ready<M>> {
        self.refresh();
        self.ready.drain(..).map(|(_, r)| r).collect()
    }

    /// Like [`MessageFilter::poll`], but when nothing is ready blocks until something is, or a
    /// waiting message is given up (its time is up, it fell out the back), for at most
    /// `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> Vec<Ready<M>> {
        let deadline = Instant::now() + timeout;
        let mut pause = MIN_PAUSE;
        let failed = self.counters.failed();
        loop {
            let seen = self.signal.as_ref().map(ChangeSignal::generation);
            let ready = self.poll();
            let now = Instant::now();
            if !ready.is_empty() || self.counters.failed() != failed || now >= deadline {
                return ready;
            }
            let until = self.next_deadline().map_or(deadline, |d| d.min(deadline));
            let left = until.saturating_duration_since(now);
            match (&self.signal, seen) {
                (Some(signal), Some(seen)) => {
                    signal.wait(seen, left);
                }
                _ => {
                    std::thread::sleep(pause.min(left));
                    pause = (pause * 2).min(MAX_PAUSE);
                }
            }
        }
    }

    /// The messages given up since the last call (at most the failure capacity: older ones
    /// are only counted).
    pub fn failures(&mut self) -> Vec<Failure<M>> {
        self.failures.drain(..).collect()
    }

    /// Gives up every waiting message and forgets the ready ones (nothing is counted).
    pub fn clear(&mut self) {
        self.waiting.clear();
        self.ready.clear();
    }

    /// The earliest time a waiting message's time is up (when a wait should look again even
    /// if nothing changed).
    pub fn next_deadline(&self) -> Option<Instant> {
        self.waiting.iter().filter_map(|w| w.deadline).min()
    }

    fn pass(&mut self, seq: u64, ready: Ready<M>) {
        self.counters.passed += 1;
        self.ready.push_back((seq, ready));
    }

    fn fail_waiting(&mut self, w: Waiting<M>, reason: FailureReason) {
        self.fail(Failure { message: w.message, frame_id: w.frame, stamp: w.stamp, reason });
    }

    fn fail(&mut self, failure: Failure<M>) {
        self.counters.count(failure.reason);
        if let Some(line) = self.report.note(failure.reason, Instant::now()) {
            tracing::warn!(target: "frametree::filter", targets = ?self.targets, "message filter: {line}");
        }
        if let Some(callback) = self.on_failure.as_mut() {
            return callback(failure);
        }
        if self.failures.len() >= self.failure_capacity {
            self.failures.pop_front();
            self.counters.failures_not_kept += 1;
        }
        if self.failure_capacity > 0 {
            self.failures.push_back(failure);
        }
    }

    /// Looks again at the waiting messages: ready ones move to `ready` (kept in the order they
    /// were added), failed ones are given up. A message later than one of the same frame that
    /// is not answerable yet for a reason that holds for later stamps too is not looked up.
    fn refresh(&mut self) {
        let now = Instant::now();
        let mut blocked: Vec<(FrameName, Stamp)> = Vec::new();
        let mut spare = std::mem::take(&mut self.spare);
        let mut waiting = std::mem::take(&mut self.waiting);
        let had_ready = self.ready.back().map(|(seq, _)| *seq);
        let mut moved = false;
        while let Some(w) = waiting.pop_front() {
            let expired = w.deadline.is_some_and(|d| now >= d);
            if !expired && blocked.iter().any(|(f, s)| *f == w.frame && w.stamp >= *s) {
                spare.push_back(w);
                continue;
            }
            match check(&self.source, &self.targets, &w.frame, w.stamp, self.tolerance) {
                Check::Ready(transforms) => {
                    moved = true;
                    let ready = Ready { message: w.message, frame_id: w.frame, stamp: w.stamp, transforms };
                    self.pass(w.seq, ready);
                }
                Check::Fail(reason) => self.fail_waiting(w, reason),
                Check::Wait { .. } if expired => self.fail_waiting(w, FailureReason::NoTransform),
                Check::Wait { later_too } => {
                    if later_too {
                        blocked.push((w.frame.clone(), w.stamp));
                    }
                    spare.push_back(w);
                }
            }
        }
        self.waiting = spare;
        self.spare = waiting;
        // Messages handed back at `add` may be later than ones that became ready now.
        if moved && had_ready.is_some() {
            self.ready.make_contiguous().sort_by_key(|(seq, _)| *seq);
        }
    }
}

impl<M, S: TransformSource> Drop for MessageFilter<M, S> {
    fn drop(&mut self) {
        if let Some(line) = self.report.take() {
            tracing::warn!(target: "frametree::filter", targets = ?self.targets, "message filter: {line}");
        }
    }
}
