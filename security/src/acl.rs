//! Zenoh access control for a site, written from its roster (`coop acl`,
//! docs/security.md "Access control").
//!
//! A router (or a peer) loading it lets station N, identified on a mutual-TLS link by its
//! certificate's common name (`station-N.{site}`, [`crate::certificates`]), put only on its
//! own keys ([`coop_core::keys::published_by`]) and declare only its own presence token;
//! every station may subscribe to the whole site and is sent what it subscribed to. Anything
//! else is denied, and so is everything on a link without a station's certificate.
//!
//! Zenoh checks each message kind in each direction separately: a put reaches a subscriber
//! only if the publisher's ingress `put`, the subscriber's egress `put` and, for the
//! publisher to learn of the subscriber, its egress `declare_subscriber` are all allowed.
//! The rules say each of them once.

use coop_core::keys::{KeyError, Selection, Site, Topic, published_by};
use serde_json::{Value, json};

use crate::Roster;
use crate::certificates::Subject;

/// The `access_control` section of a Zenoh configuration for the roster's site, inside a
/// configuration object (`{ "access_control": { … } }`): a file that Zenoh reads as it is,
/// or that is merged into a router's own.
pub fn zenoh_access_control(roster: &Roster) -> Result<Value, KeyError> {
    let site = Site::new(roster.site())?;
    let all_site = Selection::site_key_expr(&site);
    let mut rules = vec![
        json!({
            "id": "hear-the-site",
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [all_site],
        }),
        json!({
            "id": "be-sent-the-site",
            "messages": ["put", "declare_subscriber", "liveliness_token",
                         "declare_liveliness_subscriber", "liveliness_query", "reply"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [all_site],
        }),
    ];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let mut everyone = Vec::new();
    for (&station, member) in roster.members() {
        let subject = format!("station-{station}");
        let publish = format!("publish-own-{station}");
        let presence = format!("presence-own-{station}");
        rules.push(json!({
            "id": publish,
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": published_by(&site, station),
        }));
        rules.push(json!({
            "id": presence,
            "messages": ["liveliness_token"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [Topic::alive(member.station_type, station).key(&site)],
        }));
        subjects.push(json!({
            "id": subject,
            "cert_common_names": [Subject::Station(station).common_name(site.as_str())],
        }));
        policies.push(json!({
            "id": format!("own-keys-of-{station}"),
            "rules": [publish, presence],
            "subjects": [subject],
        }));
        everyone.push(subject);
    }
    policies.push(json!({
        "id": "stations-hear-the-site",
        "rules": ["hear-the-site", "be-sent-the-site"],
        "subjects": everyone,
    }));
    Ok(json!({
        "access_control": {
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        }
    }))
}

#[cfg(test)]
mod tests {
    use coop_core::codes::StationType;
    use coop_core::ids::{IntersectionId, SequenceNumber, StationId};
    use coop_core::keys::Tile;
    use coop_transport::keyexpr::includes;

    use super::*;
    use crate::roster::Member;

    fn roster() -> Roster {
        let mut roster = Roster::new("plant-a", Default::default());
        for (id, station_type) in [(3, StationType::Iav), (4, StationType::Beacon)] {
            let key = ed25519_dalek::SigningKey::from_bytes(&[id as u8; 32]).verifying_key();
            roster
                .insert(StationId(id), Member { station_type, key })
                .expect("insert");
        }
        roster
    }

    fn topics_of(station: StationId, other: StationId) -> Vec<Topic> {
        let tile = Tile {
            size: 10,
            x: -3,
            y: 7,
        };
        vec![
            Topic::Cam { station },
            Topic::Cpm { station },
            Topic::TileCam { tile, station },
            Topic::TileCpm { tile, station },
            Topic::Denm {
                station,
                sequence: SequenceNumber(9),
            },
            Topic::Mcm {
                intersection: IntersectionId(2),
                station,
            },
            Topic::Ack {
                intersection: IntersectionId(2),
                to: other,
                from: station,
            },
        ]
    }

    fn rule<'a>(config: &'a Value, id: &str) -> &'a Value {
        config["access_control"]["rules"]
            .as_array()
            .and_then(|rules| rules.iter().find(|rule| rule["id"] == id))
            .unwrap_or_else(|| panic!("no rule {id}"))
    }

    fn allows(rule: &Value, key: &str) -> bool {
        rule["key_exprs"]
            .as_array()
            .expect("key_exprs")
            .iter()
            .any(|expr| includes(expr.as_str().expect("a string"), key))
    }

    #[test]
    fn a_station_may_put_on_every_key_of_its_own_and_on_no_key_of_another() {
        let config = zenoh_access_control(&roster()).expect("a valid site");
        let site = Site::new("plant-a").expect("site");
        let (three, four) = (StationId(3), StationId(4));
        let own = rule(&config, "publish-own-3");
        for topic in topics_of(three, four) {
            assert!(allows(own, &topic.key(&site)), "{topic:?}");
        }
        for topic in topics_of(four, three) {
            assert!(!allows(own, &topic.key(&site)), "{topic:?}");
        }
        let presence = rule(&config, "presence-own-4");
        assert!(allows(
            presence,
            &Topic::alive(StationType::Beacon, four).key(&site)
        ));
        assert!(!allows(
            presence,
            &Topic::alive(StationType::Iav, four).key(&site)
        ));
        assert!(!allows(
            presence,
            &Topic::alive(StationType::Beacon, three).key(&site)
        ));
    }

    #[test]
    fn each_station_is_its_certificate_and_nothing_else_is_allowed() {
        let config = zenoh_access_control(&roster()).expect("a valid site");
        let acl = &config["access_control"];
        assert_eq!(acl["enabled"], true);
        assert_eq!(acl["default_permission"], "deny");
        let subjects = acl["subjects"].as_array().expect("subjects");
        assert_eq!(subjects.len(), 2);
        assert_eq!(
            subjects[0],
            json!({"id": "station-3", "cert_common_names": ["station-3.plant-a"]})
        );
        let policies = acl["policies"].as_array().expect("policies");
        let own = policies
            .iter()
            .find(|policy| policy["id"] == "own-keys-of-4")
            .expect("policy of 4");
        assert_eq!(own["subjects"], json!(["station-4"]));
        assert_eq!(own["rules"], json!(["publish-own-4", "presence-own-4"]));
        // Hearing is the whole site and no more.
        let hear = rule(&config, "hear-the-site");
        assert!(allows(hear, "coop/v1/plant-a/station/4/cam"));
        assert!(!allows(hear, "coop/v1/plant-b/station/4/cam"));
    }
}
