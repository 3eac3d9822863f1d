//! Which maneuvers at an intersection conflict: two vehicles whose maneuvers conflict must
//! not be inside the intersection at once; others may cross together.

use std::collections::BTreeSet;

use crate::codes::Direction;
use crate::ids::EntryArm;
use crate::message::ManeuverContainer;

/// A maneuver at one intersection: where the vehicle enters, and where it leaves.
pub type Movement = (EntryArm, Direction);

/// The conflicts of one intersection.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub enum ConflictTable {
    /// Every maneuver conflicts with every other: one vehicle inside at a time (the default).
    #[default]
    All,
    /// Only the listed pairs conflict (the table is symmetric), as (arm, direction code).
    Pairs(BTreeSet<((u8, u8), (u8, u8))>),
}

impl ConflictTable {
    /// A table from the pairs that conflict, in either order.
    pub fn from_pairs(pairs: impl IntoIterator<Item = (Movement, Movement)>) -> Self {
        let mut table = BTreeSet::new();
        for (a, b) in pairs {
            let (a, b) = (code(a), code(b));
            table.insert((a, b));
            table.insert((b, a));
        }
        Self::Pairs(table)
    }

    /// A four-arm crossroads with right-hand traffic, arms numbered counter-clockwise
    /// (0 east, 1 north, 2 west, 3 south), where each path runs straight from the lane it
    /// comes in by to the lane it leaves by: two paths conflict when they cross, leave by
    /// the same arm or enter by the same arm. Opposite straights, and right turns into
    /// different arms, do not conflict; a U-turn meets only what enters or leaves by its
    /// arm.
    pub fn four_way() -> Self {
        let movements: Vec<Movement> = (0..4u8)
            .flat_map(|arm| {
                [
                    Direction::Straight,
                    Direction::Left,
                    Direction::Right,
                    Direction::UTurn,
                ]
                .map(|direction| (EntryArm(arm), direction))
            })
            .collect();
        let mut pairs = Vec::new();
        for (i, a) in movements.iter().enumerate() {
            for b in &movements[i..] {
                if paths_conflict(*a, *b) {
                    pairs.push((*a, *b));
                }
            }
        }
        Self::from_pairs(pairs)
    }

    /// Whether two maneuvers (at the same intersection) conflict. A direction this build
    /// does not know conflicts with everything: its path is not known.
    pub fn conflicts(&self, a: &ManeuverContainer, b: &ManeuverContainer) -> bool {
        match self {
            Self::All => true,
            _ if !(a.direction.is_known() && b.direction.is_known()) => true,
            Self::Pairs(pairs) => pairs.contains(&(code(movement(a)), code(movement(b)))),
        }
    }
}

fn movement(maneuver: &ManeuverContainer) -> Movement {
    (maneuver.entry_arm, maneuver.direction)
}

fn code((arm, direction): Movement) -> (u8, u8) {
    (arm.0, direction.code())
}

/// Where a path from `arm` in `direction` leaves a four-arm crossroads.
fn exit_arm(arm: u8, direction: Direction) -> u8 {
    match direction {
        Direction::Left => (arm + 3) % 4,
        Direction::Right => (arm + 1) % 4,
        Direction::UTurn => arm,
        // Straight (`conflicts` keeps unknown codes out of the table).
        _ => (arm + 2) % 4,
    }
}

/// Paths are chords of a circle around the crossroads. Going round it counter-clockwise,
/// each arm has its outgoing lane (position 2·arm) then its incoming lane (2·arm + 1): with
/// right-hand traffic a vehicle enters on the right of its arm, seen from the centre.
/// Two chords cross when their ends interleave.
fn paths_conflict(a: Movement, b: Movement) -> bool {
    let chord = |(arm, direction): Movement| {
        let entry = 2 * (arm.0 % 4) + 1;
        let exit = 2 * exit_arm(arm.0 % 4, direction);
        (entry.min(exit), entry.max(exit))
    };
    if a.0 == b.0 || exit_arm(a.0.0 % 4, a.1) == exit_arm(b.0.0 % 4, b.1) {
        return true; // the same lane in or out
    }
    let ((a0, a1), (b0, b1)) = (chord(a), chord(b));
    let inside = |p: u8| a0 < p && p < a1;
    inside(b0) != inside(b1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::IntersectionId;

    fn m(arm: u8, direction: Direction) -> ManeuverContainer {
        ManeuverContainer {
            id_intersection: IntersectionId(1),
            direction,
            entry_arm: EntryArm(arm),
        }
    }

    const EAST: u8 = 0;
    const NORTH: u8 = 1;
    const WEST: u8 = 2;
    const SOUTH: u8 = 3;

    #[test]
    fn by_default_everything_conflicts() {
        let table = ConflictTable::default();
        assert!(table.conflicts(&m(SOUTH, Direction::Right), &m(NORTH, Direction::Right)));
    }

    #[test]
    fn the_four_way_table_follows_the_geometry() {
        let table = ConflictTable::four_way();
        let conflict = |a, b| table.conflicts(&a, &b) && table.conflicts(&b, &a);
        let free = |a, b| !table.conflicts(&a, &b) && !table.conflicts(&b, &a);
        // Opposite straights pass each other; crossing straights do not.
        assert!(free(
            m(SOUTH, Direction::Straight),
            m(NORTH, Direction::Straight)
        ));
        assert!(conflict(
            m(SOUTH, Direction::Straight),
            m(EAST, Direction::Straight)
        ));
        // A left turn crosses the opposite straight.
        assert!(conflict(
            m(SOUTH, Direction::Left),
            m(NORTH, Direction::Straight)
        ));
        // Right turns from opposite arms stay in their corners.
        assert!(free(m(SOUTH, Direction::Right), m(NORTH, Direction::Right)));
        // Two paths that leave by the same arm merge: south-right and west-straight both exit east.
        assert!(conflict(
            m(SOUTH, Direction::Right),
            m(WEST, Direction::Straight)
        ));
        // The same entry arm.
        assert!(conflict(
            m(WEST, Direction::Right),
            m(WEST, Direction::Left)
        ));
        // A right turn and the straight from its right-hand arm do not meet.
        assert!(free(
            m(SOUTH, Direction::Right),
            m(EAST, Direction::Straight)
        ));
        // Opposite left turns pass in front of each other, each in its own half.
        assert!(free(m(SOUTH, Direction::Left), m(NORTH, Direction::Left)));
        // A U-turn crosses its own arm at the zone's edge: it meets what comes in or goes
        // out by that arm, and nothing else.
        let u_turn = m(SOUTH, Direction::UTurn);
        assert!(conflict(u_turn, m(SOUTH, Direction::Straight)));
        assert!(conflict(u_turn, m(NORTH, Direction::Straight)));
        assert!(conflict(u_turn, m(WEST, Direction::Right)));
        assert!(conflict(u_turn, m(EAST, Direction::Left)));
        assert!(free(u_turn, m(EAST, Direction::Straight)));
        assert!(free(u_turn, m(NORTH, Direction::UTurn)));
        assert!(free(u_turn, m(WEST, Direction::Left)));
        // Two vehicles making the same movement share its lanes.
        for arm in 0..4 {
            for direction in [
                Direction::Straight,
                Direction::Left,
                Direction::Right,
                Direction::UTurn,
            ] {
                let a = m(arm, direction);
                assert!(conflict(a, a));
            }
        }
        // A direction this build does not know meets everything, itself included.
        let unknown = m(SOUTH, Direction::Unrecognized(9));
        assert!(conflict(unknown, m(EAST, Direction::Straight)));
        assert!(conflict(unknown, m(NORTH, Direction::Right)));
        assert!(conflict(unknown, unknown));
        // A straight path meets 8 of the 11 other movements: its own arm's two, both
        // crossing straights, the three left turns, and the right turn that also exits north.
        let straight = m(SOUTH, Direction::Straight);
        let others = (0..4)
            .flat_map(|arm| {
                [Direction::Straight, Direction::Left, Direction::Right].map(|d| m(arm, d))
            })
            .filter(|other| *other != straight && table.conflicts(&straight, other))
            .count();
        assert_eq!(others, 8);
    }

    #[test]
    fn an_explicit_table_is_symmetric() {
        let table = ConflictTable::from_pairs([(
            (EntryArm(0), Direction::Straight),
            (EntryArm(1), Direction::Left),
        )]);
        assert!(table.conflicts(&m(1, Direction::Left), &m(0, Direction::Straight)));
        assert!(!table.conflicts(&m(1, Direction::Right), &m(0, Direction::Straight)));
    }
}
