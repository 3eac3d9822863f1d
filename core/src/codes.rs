//! The paper's code lists. Each is open: a code a newer sender uses decodes to
//! `Unrecognized(n)` rather than failing or being mistaken for a known value. (The paper
//! already names value 0 `UNKNOWN` in several lists, so the catch-all is `Unrecognized`.)

use crate::macros::code_list;

code_list! {
    /// What kind of station sent a message (paper Fig. 1.4: StationType).
    StationType = "StationType" {
        /// UNKNOWN = 0.
        Unknown = 0 => "unknown",
        /// PEDESTRIAN = 1: a person's tag.
        Pedestrian = 1 => "pedestrian",
        /// IAV = 2: an industrial autonomous vehicle.
        Iav = 2 => "iav",
        /// BEACON = 3: infrastructure, such as an intersection beacon.
        Beacon = 3 => "beacon",
        /// A human-driven vehicle with a tag (forklift, tugger); added.
        ManualVehicle = 4 => "manual_vehicle",
    }
}

code_list! {
    /// The cause of a DENM event (paper Fig. 1.6: CauseCode, ETSI numbers).
    CauseCode = "CauseCode" {
        /// TRAFFIC_CONDITION = 1.
        TrafficCondition = 1 => "traffic_condition",
        /// ACCIDENT = 2.
        Accident = 2 => "accident",
        /// An obstacle in an aisle (ETSI hazardousLocation-ObstacleOnTheRoad); added.
        Obstacle = 10 => "obstacle",
        /// SLOW_VIA = 26 (ETSI slowVehicle).
        SlowVia = 26 => "slow_via",
        /// COLLISION_RISK = 97.
        CollisionRisk = 97 => "collision_risk",
    }
}

code_list! {
    /// The sub-cause of a DENM event (paper Fig. 1.6; the names are those of COLLISION_RISK).
    SubCauseCode = "SubCauseCode" {
        /// UNAVAILABLE = 0.
        Unavailable = 0 => "unavailable",
        /// LONGITUDINAL_COLLISION_RISK = 1: something ahead, within ±45°.
        LongitudinalCollisionRisk = 1 => "longitudinal_collision_risk",
        /// CROSSING_COLLISION_RISK = 2: a crossing path.
        CrossingCollisionRisk = 2 => "crossing_collision_risk",
        /// LATERAL_COLLISION_RISK = 3: something at the side.
        LateralCollisionRisk = 3 => "lateral_collision_risk",
        /// INVOLVING_VULNERABLE_USER = 4: a pedestrian.
        InvolvingVulnerableUser = 4 => "involving_vulnerable_user",
    }
}

code_list! {
    /// The sensor behind a CPM (paper Fig. 1.8: SensorInformation type).
    SensorType = "SensorType" {
        /// UNKNOWN = 0.
        Unknown = 0 => "unknown",
        /// LIDAR = 1.
        Lidar = 1 => "lidar",
        /// Radar; added.
        Radar = 2 => "radar",
        /// Camera; added.
        Camera = 3 => "camera",
        /// Ultrasonic sensor; added.
        Ultrasonic = 4 => "ultrasonic",
    }
}

code_list! {
    /// How far a CPM's sensor information can be trusted (paper Fig. 1.8: confidence).
    SensorConfidence = "SensorConfidence" {
        /// UNKNOWN = 0.
        Unknown = 0 => "unknown",
        /// LOW = 1.
        Low = 1 => "low",
        /// MEDIUM = 2.
        Medium = 2 => "medium",
        /// HIGH = 3.
        High = 3 => "high",
    }
}

code_list! {
    /// What a perceived object is (paper Fig. 1.8: objectID, which holds the class).
    ObjectClass = "ObjectClass" {
        /// UNKNOWN = 0.
        Unknown = 0 => "unknown",
        /// PEDESTRIAN = 1.
        Pedestrian = 1 => "pedestrian",
        /// IAV = 2.
        Iav = 2 => "iav",
        /// OBJECT = 3: goods, a pallet, anything static.
        Object = 3 => "object",
    }
}

code_list! {
    /// Where a vehicle leaves an intersection, seen from its entry arm (paper Fig. 1.17).
    Direction = "Direction" {
        /// STRAIGHT = 0.
        Straight = 0 => "straight",
        /// LEFT = 1.
        Left = 1 => "left",
        /// RIGHT = 2.
        Right = 2 => "right",
        /// U_TURN = 3; added: back out by the arm it came in by.
        UTurn = 3 => "u_turn",
    }
}

code_list! {
    /// Where an MCM's sender is in its negotiation for an intersection; added.
    ManeuverPhase = "ManeuverPhase" {
        /// Asking to cross; waiting before the stop line until every answer accepts.
        Request = 0 => "request",
        /// Inside the intersection.
        Crossing = 1 => "crossing",
        /// Out of the intersection: the claim is released.
        Cleared = 2 => "cleared",
        /// The request is withdrawn without crossing.
        Cancelled = 3 => "cancelled",
    }
}

code_list! {
    /// Why an ACK_MCM answers as it does; added.
    AckReason = "AckReason" {
        /// No reason given.
        Unspecified = 0 => "unspecified",
        /// The responder holds the intersection for a conflicting maneuver.
        Holding = 1 => "holding",
        /// The responder's own request goes first by the shared order.
        HigherPriority = 2 => "higher_priority",
        /// The responder is inside the intersection.
        Crossing = 3 => "crossing",
        /// The answered request id is not the requester's current one.
        OutdatedRequest = 4 => "outdated_request",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unrecognized_codes_survive_and_equal_their_named_value() {
        assert_eq!(StationType::from_code(9), StationType::Unrecognized(9));
        assert_eq!(StationType::from_code(9).code(), 9);
        assert!(!StationType::from_code(9).is_known());
        assert_eq!(StationType::Unrecognized(2), StationType::Iav);
        assert_eq!(StationType::Unrecognized(2).name(), Some("iav"));
        assert_eq!(CauseCode::from_code(97), CauseCode::CollisionRisk);
        assert_eq!(CauseCode::from_code(0), CauseCode::Unrecognized(0));
    }

    #[test]
    fn names_and_codes_match_the_paper() {
        let codes: Vec<u8> = CauseCode::KNOWN.iter().map(|c| c.code()).collect();
        assert_eq!(codes, [1, 2, 10, 26, 97]);
        assert_eq!(SubCauseCode::InvolvingVulnerableUser.code(), 4);
        assert_eq!(Direction::from_name("right"), Some(Direction::Right));
        assert_eq!(Direction::from_name("up"), None);
        assert_eq!(StationType::Beacon.to_string(), "beacon");
        assert_eq!(StationType::Unrecognized(200).to_string(), "200");
    }
}
