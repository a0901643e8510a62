//! The [`MessageFilter`] as a [`Stream`] of [`Ready`] messages, for tokio: it wakes on the
//! source's [`ChangeSignal`](super::ChangeSignal) (for a `Client`, the daemon's announcements
//! of changes) and on a timer for the next waiting message's timeout; a source without a
//! signal is looked at again every 0.5–10 ms. Needs a tokio runtime with its timer enabled.

use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Instant;

use futures_core::Stream;

use super::{MAX_PAUSE, MIN_PAUSE, MessageFilter, Ready};
use crate::source::TransformSource;

impl<M: Unpin, S: TransformSource + Unpin> Stream for MessageFilter<M, S> {
    type Item = Ready<M>;

    /// The next ready message; the stream never ends.
    fn poll_next(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Ready<M>>> {
        let this = self.get_mut();
        loop {
            if let Some((_, ready)) = this.ready.pop_front() {
                this.pause = MIN_PAUSE;
                return Poll::Ready(Some(ready));
            }
            let seen = this.signal.as_ref().map(|s| s.generation());
            this.refresh();
            if !this.ready.is_empty() {
                continue;
            }
            let wake_at = match (&this.signal, seen) {
                (Some(signal), Some(seen)) => {
                    if !signal.register(seen, cx.waker()) {
                        continue; // changed while we looked: look again
                    }
                    this.next_deadline()
                }
                _ if this.waiting.is_empty() => None,
                _ => {
                    let next = Instant::now() + this.pause;
                    this.pause = (this.pause * 2).min(MAX_PAUSE);
                    Some(this.next_deadline().map_or(next, |d| d.min(next)))
                }
            };
            let Some(wake_at) = wake_at else {
                this.timer = None;
                return Poll::Pending;
            };
            let deadline = tokio::time::Instant::from_std(wake_at);
            match this.timer.as_mut() {
                Some(timer) => timer.as_mut().reset(deadline),
                None => this.timer = Some(Box::pin(tokio::time::sleep_until(deadline))),
            }
            if let Some(timer) = this.timer.as_mut()
                && timer.as_mut().poll(cx).is_pending()
            {
                return Poll::Pending;
            }
        }
    }
}

impl<M: Unpin, S: TransformSource + Unpin> MessageFilter<M, S> {
    /// The next ready message: the stream's next item, without `futures::StreamExt`.
    pub async fn next_ready(&mut self) -> Ready<M> {
        loop {
            if let Some(ready) = std::future::poll_fn(|cx| Pin::new(&mut *self).poll_next(cx)).await {
                return ready;
            }
        }
    }
}
