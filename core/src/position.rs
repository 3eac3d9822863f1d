//! Positions in the site frame and offsets from them.

use nalgebra::{Point2, Point3, Vector2};

use crate::RangeError;
use crate::units::{Altitude, Coordinate, RelativeCoordinate};

/// A position in the site frame (paper: float64[] current_position): x and y, and z where
/// the sender knows it. The site frame is the map's: x east, y north, z up.
///
/// Held as millimetres, ±10 km horizontally and ±100 m vertically.
///
/// ```
/// use coop_core::position::Position;
/// use nalgebra::Point2;
///
/// let p = Position::from_metres(Point2::new(12.5, -3.25))?;
/// assert_eq!(p.point(), Point2::new(12.5, -3.25));
/// assert_eq!(p.x.raw(), 12_500);
/// # Ok::<(), coop_core::RangeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Position {
    /// East.
    pub x: Coordinate,
    /// North.
    pub y: Coordinate,
    /// Up, when known.
    #[cfg_attr(feature = "serde", serde(default))]
    pub z: Option<Altitude>,
}

// Optional fields are left out of JSON when absent, kept in binary formats.
#[cfg(feature = "serde")]
crate::serde_support::serialize_with_optionals!(Position { x, y ; z });

impl Position {
    /// The site's origin.
    pub const ORIGIN: Self = Self {
        x: Coordinate::ZERO,
        y: Coordinate::ZERO,
        z: None,
    };

    /// A position on the floor plan, without height, rounded to millimetres.
    ///
    /// # Errors
    /// [`RangeError`] when a coordinate is beyond ±10 km or not finite.
    pub fn from_metres(point: Point2<f64>) -> Result<Self, RangeError> {
        Ok(Self {
            x: Coordinate::from_metres(point.x)?,
            y: Coordinate::from_metres(point.y)?,
            z: None,
        })
    }

    /// A position with height, rounded to millimetres.
    ///
    /// # Errors
    /// [`RangeError`] when a coordinate is out of range or not finite.
    pub fn from_metres_3d(point: Point3<f64>) -> Result<Self, RangeError> {
        Ok(Self {
            x: Coordinate::from_metres(point.x)?,
            y: Coordinate::from_metres(point.y)?,
            z: Some(Altitude::from_metres(point.z)?),
        })
    }

    /// The position on the floor plan, in metres.
    pub fn point(&self) -> Point2<f64> {
        Point2::new(self.x.metres(), self.y.metres())
    }

    /// The position in metres, with z = 0 where the sender gave no height.
    pub fn point_3d(&self) -> Point3<f64> {
        let z = self.z.map_or(0.0, Altitude::metres);
        Point3::new(self.x.metres(), self.y.metres(), z)
    }
}

/// An offset from the sender's position along the site axes (not the vehicle's), so a
/// receiver places the object without knowing the sender's heading. Millimetres, ±200 m.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Offset {
    /// Along the site x axis.
    pub dx: RelativeCoordinate,
    /// Along the site y axis.
    pub dy: RelativeCoordinate,
}

impl Offset {
    /// The offset `vector` metres, rounded to millimetres.
    ///
    /// # Errors
    /// [`RangeError`] when a component is beyond ±200 m or not finite.
    pub fn from_metres(vector: Vector2<f64>) -> Result<Self, RangeError> {
        Ok(Self {
            dx: RelativeCoordinate::from_metres(vector.x)?,
            dy: RelativeCoordinate::from_metres(vector.y)?,
        })
    }

    /// The offset in metres.
    pub fn vector(&self) -> Vector2<f64> {
        Vector2::new(self.dx.metres(), self.dy.metres())
    }
}
