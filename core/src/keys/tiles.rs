//! Tiles: squares of a site's floor that awareness and perception are published under.

use super::*;

/// A square of the site's floor, `size` metres a side; tile (0, 0) has its south-west
/// corner at the site's origin. Sites with many robots publish CAM and CPM under the tile
/// the sender is in, so that a robot can subscribe to the tiles around it and hear its
/// neighbourhood, not the whole fleet (docs/keys.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tile {
    /// The side, m.
    pub size: u16,
    /// East, in tiles from the origin.
    pub x: i32,
    /// North, in tiles from the origin.
    pub y: i32,
}

/// How a site is cut into [`Tile`]s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tiling {
    pub(super) size: u16,
}

impl Tiling {
    /// The largest tile side, m.
    pub const MAX_SIZE: u16 = 1000;

    /// Tiles of `size` metres a side.
    ///
    /// # Errors
    /// [`KeyError::BadTileSize`] unless 1 to [`Tiling::MAX_SIZE`].
    pub fn new(size: u32) -> Result<Self, KeyError> {
        match u16::try_from(size) {
            Ok(size) if (1..=Self::MAX_SIZE).contains(&size) => Ok(Self { size }),
            _ => Err(KeyError::BadTileSize(size)),
        }
    }

    /// The side, m.
    pub const fn size(&self) -> u16 {
        self.size
    }

    /// The tile holding `position` (exact: on the position's millimetres).
    pub fn tile_of(&self, position: &crate::position::Position) -> Tile {
        let side = i32::from(self.size) * 1000;
        Tile {
            size: self.size,
            x: position.x.raw().div_euclid(side),
            y: position.y.raw().div_euclid(side),
        }
    }

    /// Every tile that reaches within `radius` metres of `position` (the tiles a square of
    /// side 2 × `radius` round it overlaps), west to east, south to north. Lazy: a huge
    /// radius over small tiles costs only what is taken. A radius that is negative or not
    /// a number counts as 0, one beyond 20 km (twice any site) as 20 km.
    pub fn around(
        &self,
        position: &crate::position::Position,
        radius: f64,
    ) -> impl Iterator<Item = Tile> + use<> {
        let (size, side) = (self.size, f64::from(self.size));
        let point = position.point();
        let radius = if radius.is_nan() {
            0.0
        } else {
            radius.clamp(0.0, 20_000.0)
        };
        // Within ±30 km over tiles of 1 m or more: always an i32.
        let span = move |centre: f64| {
            let low = ((centre - radius) / side).floor() as i32;
            let high = ((centre + radius) / side).floor() as i32;
            low..=high
        };
        let columns = span(point.x);
        span(point.y).flat_map(move |y| columns.clone().map(move |x| Tile { size, x, y }))
    }
}
