//! Containers and types that several messages share.
//!
//! Each is inlined into the messages that use it (`#[inline(always)]`). Called, it takes
//! the reader or writer by `&mut`, whose state then goes to memory and back at each call;
//! inlined, the state stays in registers, and an encode or a decode of every type runs
//! fewer instructions (callgrind on `examples/uper_typical_profile.rs`). Left to itself,
//! the compiler inlined some and not others, and changed its mind when the code round them
//! changed: inlining only the readers once slowed the CPM's writer.

use coop_core::codes::StationType;
use coop_core::message::ManeuverContainer;
use coop_core::position::{Offset, Position};

use super::bits::{BitReader, BitWriter, within};
use crate::DecodeError;

/// The extension bit of an extensible SEQUENCE. This version adds nothing, so it is 0.
#[inline(always)]
pub(super) fn write_no_extensions(w: &mut BitWriter<'_>) {
    w.bool(false);
}

/// Reads past extension additions when a newer sender included some.
#[inline(always)]
pub(super) fn skip_extensions_if(r: &mut BitReader<'_>, extended: bool) -> Result<(), DecodeError> {
    if extended {
        r.skip_extension_additions()?;
    }
    Ok(())
}

/// ReferencePosition ::= SEQUENCE { x, y, z OPTIONAL } (no extension marker).
#[inline(always)]
pub(super) fn write_position(w: &mut BitWriter<'_>, position: &Position) {
    let Position { x, y, z } = position;
    w.bool(z.is_some());
    w.bounded(*x);
    w.bounded(*y);
    if let Some(z) = z {
        w.bounded(*z);
    }
}

#[inline(always)]
pub(super) fn read_position(
    r: &mut BitReader<'_>,
    name: &'static str,
) -> Result<Position, DecodeError> {
    read_position_fields(r).map_err(within(name))
}

/// A closure here was left out of line (the compiler's choice), which cost a call per
/// position.
#[inline(always)]
fn read_position_fields(r: &mut BitReader<'_>) -> Result<Position, DecodeError> {
    let has_z = r.bool("z present")?;
    let x = r.bounded("x")?;
    let y = r.bounded("y")?;
    let z = if has_z { Some(r.bounded("z")?) } else { None };
    Ok(Position { x, y, z })
}

/// RelativePosition ::= SEQUENCE { dx, dy }.
#[inline(always)]
pub(super) fn write_offset(w: &mut BitWriter<'_>, offset: &Offset) {
    let Offset { dx, dy } = offset;
    w.bounded(*dx);
    w.bounded(*dy);
}

#[inline(always)]
pub(super) fn read_offset(
    r: &mut BitReader<'_>,
    name: &'static str,
) -> Result<Offset, DecodeError> {
    let read = |r: &mut BitReader<'_>| {
        let dx = r.bounded("dx")?;
        let dy = r.bounded("dy")?;
        Ok(Offset { dx, dy })
    };
    read(r).map_err(within(name))
}

/// BasicContainer ::= SEQUENCE { stationType, currentPosition, ... }.
#[inline(always)]
pub(super) fn write_basic_container(
    w: &mut BitWriter<'_>,
    station_type: StationType,
    position: &Position,
) {
    write_no_extensions(w);
    w.bounded(station_type);
    write_position(w, position);
}

#[inline(always)]
pub(super) fn read_basic_container(
    r: &mut BitReader<'_>,
) -> Result<(StationType, Position), DecodeError> {
    let extended = r.bool("basic_container extension")?;
    let station_type = r.bounded("station_type")?;
    let position = read_position(r, "current_position")?;
    skip_extensions_if(r, extended)?;
    Ok((station_type, position))
}

/// ManeuverContainer ::= SEQUENCE { idIntersection, direction, entryArm, ... }.
#[inline(always)]
pub(super) fn write_maneuver(w: &mut BitWriter<'_>, maneuver: &ManeuverContainer) {
    let ManeuverContainer {
        id_intersection,
        direction,
        entry_arm,
    } = maneuver;
    write_no_extensions(w);
    w.bounded(*id_intersection);
    w.bounded(*direction);
    w.bounded(*entry_arm);
}

#[inline(always)]
pub(super) fn read_maneuver(r: &mut BitReader<'_>) -> Result<ManeuverContainer, DecodeError> {
    let extended = r.bool("extension")?;
    let id_intersection = r.bounded("id_intersection")?;
    let direction = r.bounded("direction")?;
    let entry_arm = r.bounded("entry_arm")?;
    skip_extensions_if(r, extended)?;
    Ok(ManeuverContainer {
        id_intersection,
        direction,
        entry_arm,
    })
}
