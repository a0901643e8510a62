//! Whether a new peer can still open the daemon's own services and make an iceoryx2 node.
//! Garbage written into a service's dynamic config, or into iceoryx2's node-id generator (by a
//! buggy process of the same user), can leave the gateway, which has its services open and
//! its node made already, running as before while every new client or publisher fails, for as
//! long as the gateway lives. So after the runtime directory saw a file written
//! ([`DirWatch`](frametree::ipc::domain::DirWatch)), the gateway opens each service as a peer
//! would and makes a node; a service it cannot open for damage (not for being busy or full),
//! or a node it cannot make, ends the gateway, and the owner starts the next one after
//! scrubbing the daemon's services and the node counter (made anew).

use frametree::ipc::domain;
use frametree::ipc::names::Names;
use frametree::wire::{Record, Reply, Request, UpdateHeader, WireTransform};
use iceoryx2::node::Node;
use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;

/// An error of opening a service that says a new peer cannot open it for good: not one of
/// being interrupted, in creation or removal, or full.
trait Damage: std::fmt::Debug {
    fn damaged(&self) -> bool;
}

/// `Damage` for an iceoryx2 open error: every variant but the transient ones named.
macro_rules! damage_but {
    ($error:ty: $($transient:ident)|+) => {
        impl Damage for $error {
            fn damaged(&self) -> bool {
                !matches!(self, $(Self::$transient)|+)
            }
        }
    };
}

damage_but!(EventOpenError: Interrupt | HangsInCreation | ExceedsMaxNumberOfNodes | InsufficientPermissions);
damage_but!(PublishSubscribeOpenError: Interrupt | HangsInCreation | IsMarkedForDestruction
    | ExceedsMaxNumberOfNodes | UnableToCreateServiceTag | InsufficientPermissions);
damage_but!(RequestResponseOpenError: Interrupt | HangsInCreation | IsMarkedForDestruction
    | ExceedsMaxNumberOfNodes | UnableToCreateServiceTag | InsufficientPermissions);

/// The first of the daemon's services that a new peer cannot open for damage, and why.
pub(crate) fn damaged_service(node: &Node<domain::Service>, names: &Names) -> Option<String> {
    fn check<S, E: Damage>(name: impl std::fmt::Display, opened: Result<S, E>) -> Option<String> {
        match opened {
            Err(e) if e.damaged() => Some(format!("{name}: {e:?}")),
            _ => None,
        }
    }
    let event =
        |name: iceoryx2::prelude::ServiceName| check(name, node.service_builder(&name).event().open());
    check(
        names.rpc(),
        node.service_builder(&names.rpc())
            .request_response::<Request, [Record]>()
            .response_user_header::<Reply>()
            .open(),
    )
    .or_else(|| {
        check(
            names.updates(),
            node.service_builder(&names.updates())
                .publish_subscribe::<[WireTransform]>()
                .user_header::<UpdateHeader>()
                .open(),
        )
    })
    .or_else(|| event(names.daemon_wake()))
    .or_else(|| event(names.updates_wake()))
    .or_else(|| event(names.changed()))
}

/// Whether a new peer cannot make an iceoryx2 node in the runtime directory because its
/// node ids cannot be made: garbage in iceoryx2's node-id generator leaves every existing node
/// working while no new one can be made. Other failures (a full file system, say) are not
/// damage a new gateway would mend.
pub(crate) fn no_new_node() -> Option<String> {
    use iceoryx2::node::{NodeBuilder, NodeCreationFailure};
    use iceoryx2::prelude::SignalHandlingMode;
    let config = domain::config_in(&domain::runtime_dir());
    // As every node of frametree's: no signal handlers of iceoryx2's (the gateway ignores
    // SIGINT and SIGTERM).
    let made = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<domain::Service>();
    match made {
        Err(e @ NodeCreationFailure::UnableToGenerateUniqueNodeId) => Some(format!("{e:?}")),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn busy_or_full_services_are_not_damaged_and_corrupted_or_missing_ones_are() {
        assert!(!EventOpenError::HangsInCreation.damaged());
        assert!(!EventOpenError::ExceedsMaxNumberOfNodes.damaged());
        assert!(EventOpenError::ServiceInCorruptedState.damaged());
        assert!(EventOpenError::DoesNotExist.damaged());
        assert!(!PublishSubscribeOpenError::IsMarkedForDestruction.damaged());
        assert!(PublishSubscribeOpenError::InternalFailure.damaged());
        assert!(!RequestResponseOpenError::Interrupt.damaged());
        assert!(RequestResponseOpenError::ServiceInCorruptedState.damaged());
    }
}
