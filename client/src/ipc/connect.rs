//! The steps a [`Client`](super::Client) and a [`Publisher`](super::Publisher) share when they
//! connect to the daemon: open one of its services (one that does not exist means no daemon
//! serves the root: [`ConnectError::NoDaemon`]), and its wake-up event, through which they
//! wake its loop. Each maps a [`ConnectError`] to its own error type.

use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;

use super::domain;
use super::names::Names;

/// Why connecting to the daemon failed.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub(super) enum ConnectError {
    /// No daemon serves the root: its service does not exist (or nobody serves it).
    #[error("no daemon serves the root")]
    NoDaemon,
    /// The daemon's service carries other message types: another protocol version.
    #[error("the daemon speaks another protocol version")]
    OtherProtocol,
    /// iceoryx2 failed: what was tried, and its error.
    #[error("{0}")]
    Transport(String),
}

impl ConnectError {
    /// A failed step: `what` was tried.
    pub(super) fn transport(what: &str, e: &dyn std::fmt::Display) -> ConnectError {
        ConnectError::Transport(format!("{what}: {e}"))
    }
}

/// An error of opening an existing iceoryx2 service.
pub(super) trait OpenError: std::fmt::Display {
    /// The service does not exist.
    fn does_not_exist(&self) -> bool;
    /// It exists with other message types.
    fn other_types(&self) -> bool;
}

impl OpenError for RequestResponseOpenError {
    fn does_not_exist(&self) -> bool {
        matches!(self, RequestResponseOpenError::DoesNotExist)
    }

    fn other_types(&self) -> bool {
        matches!(self, RequestResponseOpenError::IncompatibleRequestOrResponseType)
    }
}

impl OpenError for PublishSubscribeOpenError {
    fn does_not_exist(&self) -> bool {
        matches!(self, PublishSubscribeOpenError::DoesNotExist)
    }

    fn other_types(&self) -> bool {
        matches!(self, PublishSubscribeOpenError::IncompatibleTypes)
    }
}

/// The daemon's service `what`, as its builder's `open()` answered.
///
/// # Errors
/// [`ConnectError::NoDaemon`] when it does not exist, [`ConnectError::OtherProtocol`] when its
/// types differ, [`ConnectError::Transport`] otherwise.
pub(super) fn open_service<S, E: OpenError>(what: &str, opened: Result<S, E>) -> Result<S, ConnectError> {
    opened.map_err(|e| match e {
        e if e.does_not_exist() => ConnectError::NoDaemon,
        e if e.other_types() => ConnectError::OtherProtocol,
        e => ConnectError::transport(&format!("cannot open the daemon's {what} service"), &e),
    })
}

/// One of the daemon's wake-up events and a notifier on it.
pub(super) struct DaemonWake {
    /// Held so that the service lives as long as the notifier.
    _service: EventFactory<domain::Service>,
    notifier: Notifier<domain::Service>,
}

impl DaemonWake {
    /// Opens the wake-up event of the daemon of `names`.
    ///
    /// # Errors
    /// [`ConnectError::NoDaemon`] when it does not exist (the daemon is gone),
    /// [`ConnectError::Transport`] when it is damaged (its daemon makes it anew) or no notifier
    /// can be made.
    pub(super) fn open(node: &Node<domain::Service>, names: &Names) -> Result<DaemonWake, ConnectError> {
        let service = node.service_builder(&names.daemon_wake()).event().open().map_err(|e| match e {
            EventOpenError::VersionMismatch
            | EventOpenError::ServiceInCorruptedState
            | EventOpenError::InternalFailure => {
                ConnectError::transport("cannot open the daemon's wake-up event", &e)
            }
            // Gone, or being made anew: no daemon serves now.
            _ => ConnectError::NoDaemon,
        })?;
        DaemonWake::notifying(service)
    }

    /// Opens the event through which a publisher wakes the daemon of `names` for its batches
    /// (the request event of a daemon that has none: an older build).
    ///
    /// # Errors
    /// As [`DaemonWake::open`].
    pub(super) fn open_for_updates(
        node: &Node<domain::Service>,
        names: &Names,
    ) -> Result<DaemonWake, ConnectError> {
        match node.service_builder(&names.updates_wake()).event().open() {
            Ok(service) => DaemonWake::notifying(service),
            Err(_) => DaemonWake::open(node, names),
        }
    }

    fn notifying(service: EventFactory<domain::Service>) -> Result<DaemonWake, ConnectError> {
        let notifier = service
            .notifier_builder()
            .create()
            .map_err(|e| ConnectError::transport("cannot notify the daemon", &e))?;
        Ok(DaemonWake { _service: service, notifier })
    }

    /// Wakes the daemon's loop. A failed notify only costs latency: the daemon also wakes on
    /// its own interval.
    pub(super) fn wake(&self) {
        let _ = self.notifier.notify();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_service_is_no_daemon_and_other_types_another_protocol() {
        let open = |e: RequestResponseOpenError| open_service::<(), _>("request", Err(e));
        assert_eq!(open(RequestResponseOpenError::DoesNotExist), Err(ConnectError::NoDaemon));
        assert_eq!(
            open(RequestResponseOpenError::IncompatibleRequestOrResponseType),
            Err(ConnectError::OtherProtocol)
        );
        let Err(ConnectError::Transport(detail)) = open(RequestResponseOpenError::InsufficientPermissions)
        else {
            panic!("not a transport error")
        };
        assert!(detail.starts_with("cannot open the daemon's request service: "), "{detail}");
        let open = |e: PublishSubscribeOpenError| open_service::<(), _>("update", Err(e));
        assert_eq!(open(PublishSubscribeOpenError::DoesNotExist), Err(ConnectError::NoDaemon));
        assert_eq!(open(PublishSubscribeOpenError::IncompatibleTypes), Err(ConnectError::OtherProtocol));
        assert_eq!(open_service::<u8, PublishSubscribeOpenError>("update", Ok(7)), Ok(7));
    }

    #[test]
    fn without_a_daemon_its_wake_up_event_is_no_daemon() {
        let node = domain::node("frametree-connect-test").unwrap();
        let names = Names::new(&format!("ft-test/connect/{}", std::process::id())).unwrap();
        assert!(matches!(DaemonWake::open(&node, &names), Err(ConnectError::NoDaemon)));
    }
}
