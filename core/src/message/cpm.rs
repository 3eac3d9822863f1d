//! CPM, the Collective Perception Message (paper Figs. 1.7, 1.8; the Obstacle_msg of the
//! authors' earlier work).

use crate::RangeError;
use crate::codes::{ObjectClass, SensorConfidence, SensorType, StationType};
use crate::ids::{StationId, TrackId};
use crate::position::{Offset, Position};
use crate::units::{Acceleration, Distance, GenerationTime, Heading};

/// What a station's sensors perceive within its observation distance (paper Fig. 1.7:
/// ItsPduHeader, GenerationTime, BasicContainer, SensorInformationContainer,
/// PerceivedObjectContainer, NumberOfPerceivedObjects).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Cpm {
    /// The sender.
    pub station_id: StationId,
    /// When the CPM was generated.
    pub generation_time: GenerationTime,
    /// The sender's kind.
    pub station_type: StationType,
    /// The sender's position.
    pub current_position: Position,
    /// The sensor behind the perception.
    pub sensor_information: SensorInformation,
    /// The objects perceived. The paper's parallel arrays (distance[], acceleration[],
    /// yaw_angle[]) are one list of objects here; its length is the paper's
    /// NumberOfPerceivedObjects ([`Cpm::number_of_perceived_objects`]).
    pub perceived_objects: PerceivedObjects,
}

impl Cpm {
    /// The paper's NumberOfPerceivedObjects.
    pub fn number_of_perceived_objects(&self) -> usize {
        self.perceived_objects.len()
    }
}

/// The sensor behind a CPM (paper Fig. 1.8: sensor_information).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SensorInformation {
    /// Which sensor.
    pub sensor_type: SensorType,
    /// How far its output can be trusted.
    pub confidence: SensorConfidence,
}

/// One perceived object (paper Fig. 1.8: perceive_object, one entry of its arrays).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PerceivedObject {
    /// The object's identity across this sender's CPMs; added.
    pub track_id: TrackId,
    /// What the object is (the paper calls this field objectID).
    pub object_class: ObjectClass,
    /// Distance from the sender.
    pub distance: Distance,
    /// The object's acceleration.
    pub acceleration: Acceleration,
    /// The object's orientation in the site frame.
    pub yaw_angle: Heading,
    /// Where the object is, from the sender's position; added.
    pub relative_position: Offset,
}

/// The objects of one CPM: at most [`PerceivedObjects::MAX`] (the ASN.1 size constraint).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct PerceivedObjects(Vec<PerceivedObject>);

impl PerceivedObjects {
    /// The most objects one CPM carries.
    pub const MAX: usize = 128;

    /// An empty list.
    pub const fn new() -> Self {
        Self(Vec::new())
    }

    /// Adds an object.
    ///
    /// # Errors
    /// [`RangeError::TooManyItems`] when the list already holds [`Self::MAX`] objects.
    pub fn push(&mut self, object: PerceivedObject) -> Result<(), RangeError> {
        if self.0.len() >= Self::MAX {
            return Err(Self::too_many(self.0.len() + 1));
        }
        self.0.push(object);
        Ok(())
    }

    /// The objects.
    pub fn as_slice(&self) -> &[PerceivedObject] {
        &self.0
    }

    /// How many objects.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The objects as a vector.
    pub fn into_vec(self) -> Vec<PerceivedObject> {
        self.0
    }

    fn too_many(len: usize) -> RangeError {
        RangeError::TooManyItems {
            list: "PerceivedObjects",
            len,
            max: Self::MAX,
        }
    }
}

impl TryFrom<Vec<PerceivedObject>> for PerceivedObjects {
    type Error = RangeError;

    fn try_from(objects: Vec<PerceivedObject>) -> Result<Self, RangeError> {
        if objects.len() > Self::MAX {
            return Err(Self::too_many(objects.len()));
        }
        Ok(Self(objects))
    }
}

impl core::ops::Deref for PerceivedObjects {
    type Target = [PerceivedObject];

    fn deref(&self) -> &[PerceivedObject] {
        &self.0
    }
}

impl<'a> IntoIterator for &'a PerceivedObjects {
    type Item = &'a PerceivedObject;
    type IntoIter = core::slice::Iter<'a, PerceivedObject>;

    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for PerceivedObjects {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(serializer)
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for PerceivedObjects {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::{Error, SeqAccess, Visitor};

        struct ObjectsVisitor;
        impl<'de> Visitor<'de> for ObjectsVisitor {
            type Value = PerceivedObjects;

            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(
                    f,
                    "a list of at most {} perceived objects",
                    PerceivedObjects::MAX
                )
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                // Refuse a hostile length before reading (or allocating for) any element.
                if let Some(len) = seq.size_hint().filter(|&len| len > PerceivedObjects::MAX) {
                    return Err(A::Error::custom(PerceivedObjects::too_many(len)));
                }
                let mut objects = PerceivedObjects::new();
                while let Some(object) = seq.next_element()? {
                    objects.push(object).map_err(A::Error::custom)?;
                }
                Ok(objects)
            }
        }
        deserializer.deserialize_seq(ObjectsVisitor)
    }
}
