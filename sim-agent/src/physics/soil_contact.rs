//! A wheel on soil: the terramechanics tables turned into the contact
//! solver's coefficients for one step (see
//! [`SoilTable::ground`](crate::terramech::table::SoilTable::ground)).

use newheel_core::strategy::TerrainParams;

use super::{Module, SLIP_SPEED_FLOOR};
use crate::soil::Soil;
use crate::terramech::WheelSize;
use crate::terramech::table::{SoilTable, TableKey};

/// The coefficients of `soil` under module `m` this step, with its ground
/// speed `vl` along and `vt` across the wheel, m/s, in gravity `g`; sets
/// the module's sinkage.
pub(super) fn ground(m: &mut Module, soil: Soil, g: f64, vl: f64, vt: f64) -> TerrainParams {
    let key = TableKey {
        soil,
        wheel: WheelSize {
            radius: m.limits.radius,
            width: m.limits.width,
        },
        gravity: g,
    };
    if m.soil.as_ref().is_none_or(|t| t.key() != key) {
        m.soil = Some(SoilTable::get(key));
        m.soil_load = None;
    }
    let Some(table) = m.soil.as_ref() else {
        return TerrainParams::default();
    };
    // A caster rolls freely (no slip); a locked wheel's rim stands still.
    let rim = if m.limits.passive {
        vl
    } else if m.drives() {
        m.rim_speed
    } else {
        0.0
    };
    let load = match m.soil_load {
        Some(l) if l.load() == m.load => l,
        _ => {
            let l = table.locate(m.load);
            m.soil_load = Some(l);
            l
        }
    };
    let (params, z) = table.ground_at(load, rim, vl, vt, SLIP_SPEED_FLOOR);
    m.sinkage = if m.drives() || m.limits.passive {
        z
    } else {
        load.locked_sinkage()
    };
    params
}
