//! How rmw_zenoh lays ROS 2 out on Zenoh, for the `coop_msgs` types: topic keys, liveliness
//! tokens, the attachment of each sample and the publisher's GID. Plain functions of their
//! inputs, so each is tested against the strings rmw_zenoh documents.
//!
//! Read from rmw_zenoh's `docs/design.md` and `rmw_zenoh_cpp/src/detail/`
//! (`liveliness_utils.cpp`, `attachment_helpers.cpp`, `qos.cpp`, `rmw_publisher_data.cpp`);
//! see [`RMW_ZENOH_VERSIONS`].

use coop_core::message::MessageKind;

/// The rmw_zenoh releases whose layout this is: the attachment took its present form in
/// 0.6.0 (Kilted, Rolling; #601), backported to 0.2.4 (Jazzy) and 0.1.2 (Humble).
pub const RMW_ZENOH_VERSIONS: &str =
    "rmw_zenoh_cpp >= 0.6.0 (Kilted, Rolling), >= 0.2.4 (Jazzy), >= 0.1.2 (Humble)";

/// The name of the bridge's node in the ROS 2 graph.
pub const NODE_NAME: &str = "coop_bridge";

/// The DDS type name rmw_zenoh puts in keys for a message type of package `coop_msgs`.
pub const fn dds_type_name(kind: MessageKind) -> &'static str {
    match kind {
        MessageKind::Cam => "coop_msgs::msg::dds_::Cam_",
        MessageKind::Denm => "coop_msgs::msg::dds_::Denm_",
        MessageKind::Cpm => "coop_msgs::msg::dds_::Cpm_",
        MessageKind::Mcm => "coop_msgs::msg::dds_::Mcm_",
        MessageKind::AckMcm => "coop_msgs::msg::dds_::AckMcm_",
    }
}

/// The RIHS01 type hash (REP 2016) of each type of `ros2/coop_msgs/msg`, which ROS 2 (Iron and
/// later) computes from the definitions and rmw_zenoh puts in every key. A change to a `.msg`
/// file changes it: `tests/interop/ros2_cdr.py` prints the hashes rosbags computes from the
/// definitions, and `tests/interop/ros2_zenoh.py` fails unless the bridge's keys carry them.
pub const fn type_hash(kind: MessageKind) -> &'static str {
    match kind {
        MessageKind::Cam => {
            "RIHS01_b8b9022a8df2431b35af05e329b6c9efd47988fc5936de30fa3a9f241d04673a"
        }
        MessageKind::Denm => {
            "RIHS01_8d00a12292f4a6d6ca96b2de2e373ee100fac269d88d4266f2d6ca1afae6bd7a"
        }
        MessageKind::Cpm => {
            "RIHS01_a63ee650fed4d2736d9e8037166cff4b303d16c162c93487edc0a71d3fed8f4f"
        }
        MessageKind::Mcm => {
            "RIHS01_3df9fcc33d234103f53196aebcad7227dcf75d0cd95c1c37e93301a7a3743eb8"
        }
        MessageKind::AckMcm => {
            "RIHS01_790d671fc26df3aaf5a3a85e46957d7e61af52863e905cd7e0c70b13fdca67eb"
        }
    }
}

/// A name that ROS 2 refuses where a topic name or namespace is expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{0:?} is not a ROS 2 namespace: `/` then tokens of A-Z a-z 0-9 _ separated by `/`, none starting with a digit, no `__`"
)]
pub struct BadRosName(pub String);

/// Where the five topics of a site live: `{namespace}/cam`, `{namespace}/denm`, ... in one
/// ROS 2 domain.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosTopics {
    domain: u32,
    namespace: String,
}

impl RosTopics {
    /// The topics under an absolute `namespace` (`/coop/plant1`) of `domain` (ROS_DOMAIN_ID).
    ///
    /// # Errors
    /// [`BadRosName`] when the namespace is not a valid ROS 2 name.
    pub fn new(domain: u32, namespace: &str) -> Result<Self, BadRosName> {
        let bad = || BadRosName(namespace.to_owned());
        let tokens = namespace.strip_prefix('/').ok_or_else(bad)?;
        if !tokens.split('/').all(is_ros_token) {
            return Err(bad());
        }
        Ok(Self {
            domain,
            namespace: namespace.to_owned(),
        })
    }

    /// The domain.
    pub fn domain(&self) -> u32 {
        self.domain
    }

    /// The fully qualified topic name of a message kind: `/coop/plant1/ack_mcm`.
    pub fn topic(&self, kind: MessageKind) -> String {
        format!("{}/{}", self.namespace, kind.name())
    }

    /// The Zenoh key of a topic's samples: `{domain}/{topic without its leading /}/{type}/{hash}`.
    pub fn data_key(&self, kind: MessageKind) -> String {
        self.key_of(&self.topic(kind), dds_type_name(kind), type_hash(kind))
    }

    /// The key of any topic and type in this domain.
    fn key_of(&self, topic: &str, type_name: &str, type_hash: &str) -> String {
        format!(
            "{}/{}/{type_name}/{type_hash}",
            self.domain,
            topic.trim_start_matches('/')
        )
    }
}

/// One token of a ROS 2 name: a letter or `_` first, then letters, digits and `_`, never
/// two `_` in a row.
fn is_ros_token(token: &str) -> bool {
    let mut chars = token.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !token.contains("__")
}

/// What a liveliness token announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
}

impl EntityKind {
    const fn code(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// The QoS of the bridge's publishers and subscriptions in rmw_zenoh's compact form: each
/// policy left empty where it equals rmw_zenoh's default (reliable, volatile, keep last,
/// infinite deadline, lifespan and lease, automatic liveliness), so only the depth, 10
/// (rmw_zenoh's default is 42), is written out.
pub const QOS: &str = "::,10:,:,:,,";

/// A node of the ROS 2 graph, in one Zenoh session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// ROS_DOMAIN_ID.
    pub domain: u32,
    /// The Zenoh session's id, as Zenoh prints it.
    pub zid: String,
    /// The node's number in its session.
    pub id: u32,
    /// The node's name.
    pub name: String,
}

impl Node {
    /// The node's liveliness token:
    /// `@ros2_lv/{domain}/{zid}/{node}/{node}/NN/{enclave}/{namespace}/{name}`, enclave and
    /// namespace empty (`%`).
    pub fn token(&self) -> String {
        self.prefix(self.id, EntityKind::Node)
    }

    /// The liveliness token of the node's publisher or subscription number `entity` on the
    /// topic of `kind`:
    /// `{node token fields}/{mangled topic}/{type}/{hash}/{qos}`.
    pub fn entity_token(
        &self,
        entity: u32,
        kind: EntityKind,
        topics: &RosTopics,
        message: MessageKind,
    ) -> String {
        self.token_of(
            entity,
            kind,
            &topics.topic(message),
            dds_type_name(message),
            type_hash(message),
            QOS,
        )
    }

    /// The token of an entity on any topic, type and QoS (the fields rmw_zenoh's
    /// `Entity` joins).
    fn token_of(
        &self,
        entity: u32,
        kind: EntityKind,
        topic: &str,
        type_name: &str,
        type_hash: &str,
        qos: &str,
    ) -> String {
        format!(
            "{}/{}/{type_name}/{type_hash}/{qos}",
            self.prefix(entity, kind),
            mangle(topic)
        )
    }

    fn prefix(&self, entity: u32, kind: EntityKind) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{entity}/{}/%/%/{}",
            self.domain,
            self.zid,
            self.id,
            kind.code(),
            mangle(&self.name)
        )
    }
}

/// The liveliness tokens of every coop bridge's publishers in `domain`, as a key
/// expression. What those publishers carry is a site's own traffic, which no bridge
/// forwards back to a site.
pub fn bridge_publishers(domain: u32) -> String {
    format!(
        "@ros2_lv/{domain}/*/*/*/{}/%/%/{}/**",
        EntityKind::Publisher.code(),
        mangle(NODE_NAME)
    )
}

/// `/` as `%`, since a token's chunks are separated by `/`; the empty name as `%`.
fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_owned()
    } else {
        name.replace('/', "%")
    }
}

/// The GID rmw_zenoh gives an entity: XXH3-128 of its liveliness token, the low 64 bits then
/// the high 64 bits, each little-endian.
pub fn gid(token: &str) -> [u8; 16] {
    let hash = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut gid = [0; 16];
    gid[..8].copy_from_slice(&(hash as u64).to_le_bytes());
    gid[8..].copy_from_slice(&((hash >> 64) as u64).to_le_bytes());
    gid
}

/// What rmw_zenoh attaches to every sample: the publisher's sequence number (from 1), the
/// time of publication and the publisher's GID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// Counts the publisher's samples, from 1.
    pub sequence_number: i64,
    /// Nanoseconds since the Unix epoch.
    pub source_timestamp: i64,
    /// The publisher's GID.
    pub source_gid: [u8; 16],
}

/// An attachment that is not rmw_zenoh's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// No attachment: rmw_zenoh drops such samples too.
    #[error("no attachment")]
    Missing,
    /// Not the 33 bytes of rmw_zenoh's layout.
    #[error("an attachment of {0} bytes, not rmw_zenoh's 33")]
    Length(usize),
    /// The GID's length prefix is not 16.
    #[error("a GID of {0} bytes, not 16")]
    GidLength(u8),
}

impl Attachment {
    /// The encoded length.
    pub const LEN: usize = 33;

    /// zenoh-ext's serialisation of (i64, i64, [u8; 16]) as rmw_zenoh writes it: the two
    /// integers little-endian, then the GID as a sequence (its length, 16, as one LEB128 byte).
    pub fn encode(&self) -> [u8; Self::LEN] {
        let mut out = [0; Self::LEN];
        out[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        out[16] = 16;
        out[17..].copy_from_slice(&self.source_gid);
        out
    }

    /// Reads an attachment written by [`Attachment::encode`] or by rmw_zenoh.
    ///
    /// # Errors
    /// [`AttachmentError`] for anything but those 33 bytes.
    pub fn parse(bytes: Option<&[u8]>) -> Result<Self, AttachmentError> {
        let bytes = bytes.ok_or(AttachmentError::Missing)?;
        let bytes: &[u8; Self::LEN] = bytes
            .try_into()
            .map_err(|_| AttachmentError::Length(bytes.len()))?;
        if bytes[16] != 16 {
            return Err(AttachmentError::GidLength(bytes[16]));
        }
        let word = |at: usize| {
            let mut le = [0; 8];
            le.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(le)
        };
        let mut source_gid = [0; 16];
        source_gid.copy_from_slice(&bytes[17..]);
        Ok(Self {
            sequence_number: word(0),
            source_timestamp: word(8),
            source_gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridge_publishers_are_told_from_other_entities() {
        let topics = RosTopics::new(4, "/coop/plant1").unwrap();
        let node = |name: &str| Node {
            domain: 4,
            zid: "a1b2".into(),
            id: 0,
            name: name.into(),
        };
        let bridges = bridge_publishers(4);
        let token = |name, kind| node(name).entity_token(1, kind, &topics, MessageKind::Mcm);
        let bridge = token(NODE_NAME, EntityKind::Publisher);
        assert!(
            coop_transport::keyexpr::includes(&bridges, &bridge),
            "{bridges} {bridge}"
        );
        for other in [
            token("planner", EntityKind::Publisher),
            token(NODE_NAME, EntityKind::Subscription),
        ] {
            assert!(
                !coop_transport::keyexpr::includes(&bridges, &other),
                "{other}"
            );
        }
        assert!(!coop_transport::keyexpr::includes(
            &bridge_publishers(5),
            &bridge
        ));
    }

    #[test]
    fn keys_follow_rmw_zenohs_layout() {
        let topics = RosTopics::new(0, "/coop/plant1").unwrap();
        assert_eq!(topics.topic(MessageKind::AckMcm), "/coop/plant1/ack_mcm");
        assert_eq!(
            topics.data_key(MessageKind::Cam),
            "0/coop/plant1/cam/coop_msgs::msg::dds_::Cam_/\
             RIHS01_b8b9022a8df2431b35af05e329b6c9efd47988fc5936de30fa3a9f241d04673a"
        );
        for kind in MessageKind::ALL {
            let hash = type_hash(kind);
            assert!(
                hash.starts_with("RIHS01_") && hash.len() == 7 + 64,
                "{kind}"
            );
            assert!(topics.data_key(kind).contains(dds_type_name(kind)));
        }
    }

    const STRING_HASH: &str =
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

    fn demo_node(zid: &str, name: &str) -> Node {
        Node {
            domain: 2,
            zid: zid.to_owned(),
            id: 0,
            name: name.to_owned(),
        }
    }

    #[test]
    fn tokens_are_those_of_rmw_zenohs_design_document() {
        // The examples of rmw_zenoh's docs/design.md, "Graph Cache": demo_nodes_cpp's
        // listener and talker on `chatter`, domain 2.
        let listener = demo_node("aac3178e146ba6f1fc6e6a4085e77f21", "listener");
        assert_eq!(
            listener.token(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        assert_eq!(
            listener.token_of(
                10,
                EntityKind::Subscription,
                "/chatter",
                "std_msgs::msg::dds_::String_",
                STRING_HASH,
                QOS
            ),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
             std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        let talker = demo_node("8b20917502ee955ac4476e0266340d5c", "talker");
        assert_eq!(
            talker.token_of(
                10,
                EntityKind::Publisher,
                "/chatter",
                "std_msgs::msg::dds_::String_",
                STRING_HASH,
                "::,7:,:,:,,"
            ),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/\
             std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
        );
        // The same layout for coop's topics.
        let topics = RosTopics::new(2, "/coop/site").unwrap();
        assert_eq!(
            talker.entity_token(3, EntityKind::Publisher, &topics, MessageKind::Mcm),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/3/MP/%/%/talker/%coop%site%mcm/\
             coop_msgs::msg::dds_::Mcm_/\
             RIHS01_3df9fcc33d234103f53196aebcad7227dcf75d0cd95c1c37e93301a7a3743eb8/::,10:,:,:,,"
        );
    }

    #[test]
    fn data_keys_are_those_of_rmw_zenohs_design_document() {
        // "Topic and Service name mapping": `chatter` in domain 0, and under /robot1.
        let domain_0 = RosTopics::new(0, "/coop").unwrap();
        let string = "std_msgs::msg::dds_::String_";
        assert_eq!(
            domain_0.key_of("/chatter", string, STRING_HASH),
            "0/chatter/std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            domain_0.key_of("/robot1/chatter", string, STRING_HASH),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
    }

    #[test]
    fn namespaces_must_be_ros_names() {
        for good in ["/coop", "/coop/plant_1", "/_x/y2"] {
            assert!(RosTopics::new(0, good).is_ok(), "{good}");
        }
        for bad in [
            "coop", "/", "/coop/", "/1plant", "/pl-ant", "/a__b", "/a//b", "/a.b",
        ] {
            assert_eq!(
                RosTopics::new(0, bad),
                Err(BadRosName(bad.to_owned())),
                "{bad}"
            );
        }
    }

    #[test]
    fn the_gid_is_xxh3_128_of_the_token() {
        // XXH3-128 of the empty input, seed 0, as the xxHash reference gives it:
        // 99aa06d3014798d86001c324468d497f (high 64 bits first).
        let empty = gid("");
        assert_eq!(empty[..8], 0x6001_c324_468d_497f_u64.to_le_bytes());
        assert_eq!(empty[8..], 0x99aa_06d3_0147_98d8_u64.to_le_bytes());
        assert_ne!(gid("a"), gid("b"));
    }

    #[test]
    fn attachments_are_33_bytes_and_read_back() {
        let attachment = Attachment {
            sequence_number: 1,
            source_timestamp: 1_765_000_000_123_456_789,
            source_gid: gid("@ros2_lv/0/x/0/1/MP"),
        };
        let bytes = attachment.encode();
        assert_eq!(bytes[..8], [1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(bytes[16], 16);
        assert_eq!(Attachment::parse(Some(&bytes)), Ok(attachment));
        assert_eq!(Attachment::parse(None), Err(AttachmentError::Missing));
        assert_eq!(
            Attachment::parse(Some(&bytes[..32])),
            Err(AttachmentError::Length(32))
        );
        let mut other = bytes;
        other[16] = 24;
        assert_eq!(
            Attachment::parse(Some(&other)),
            Err(AttachmentError::GidLength(24))
        );
    }
}
