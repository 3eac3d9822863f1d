//! The quality of service each kind of message needs, which every backend maps onto its own
//! mechanism (the table in `docs/keys.md`).

use coop_core::message::MessageKind;

/// How a kind of message must be carried (docs/keys.md, "Quality of service").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum QosClass {
    /// MCM and ACK_MCM: who may enter an intersection. Highest priority, sent at once;
    /// the protocol retransmits and acknowledges itself rather than block the transport.
    Negotiation,
    /// DENM: alerts. High priority, sent at once.
    Alert,
    /// CAM and CPM: state that the next message replaces. May be dropped under load.
    Awareness,
}

impl QosClass {
    /// The class of a kind of message.
    pub const fn of(kind: MessageKind) -> Self {
        match kind {
            MessageKind::Mcm | MessageKind::AckMcm => Self::Negotiation,
            MessageKind::Denm => Self::Alert,
            MessageKind::Cam | MessageKind::Cpm => Self::Awareness,
        }
    }

    /// Whether the transport may drop a message of this class rather than wait (the
    /// latest value wins); messages of the other classes are never dropped for congestion.
    pub const fn droppable(self) -> bool {
        matches!(self, Self::Awareness)
    }

    /// Whether a message is sent at once rather than batched with others.
    pub const fn express(self) -> bool {
        !self.droppable()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safety_traffic_outranks_awareness_and_is_never_dropped() {
        assert_eq!(QosClass::of(MessageKind::Mcm), QosClass::Negotiation);
        assert_eq!(QosClass::of(MessageKind::AckMcm), QosClass::Negotiation);
        assert_eq!(QosClass::of(MessageKind::Denm), QosClass::Alert);
        assert!(QosClass::Negotiation < QosClass::Alert && QosClass::Alert < QosClass::Awareness);
        for kind in MessageKind::ALL {
            let class = QosClass::of(kind);
            assert_eq!(
                class.droppable(),
                matches!(kind, MessageKind::Cam | MessageKind::Cpm)
            );
            assert_eq!(class.express(), !class.droppable());
        }
    }
}
