//! Ground models: friction and rolling resistance presets, slope, and
//! patches of different ground.
//!
//! | preset | μ (rolling wheel, peak) | c_rr | locked wheel: along / sideways | sources |
//! |---|---|---|---|---|
//! | `concrete` | 0.85 | 0.015 | 0.60 / 0.80 | rubber on dry concrete μ 0.6–0.85 and car tyre on concrete c_rr 0.010–0.015 (Engineering ToolBox, *Friction coefficients* and *Rolling resistance*) |
//! | `gravel` | 0.60 | 0.020 | 0.50 / 0.75 | firm gravel c_rr 0.012–0.02 (Engineering ToolBox; Marks' *Standard Handbook for Mechanical Engineers*) |
//! | `regolith` | 0.73 | 0.080 | 0.55 / 0.95 | lunar regolith simulant friction angle φ ≈ 35–37°, μ ≈ tan φ; medium-hard soil c_rr 0.04–0.08 (Engineering ToolBox) |
//! | `sand` | 0.58 | 0.250 | 0.50 / 1.00 | Mars-like loose sand φ ≈ 30°, μ ≈ tan φ; loose sand c_rr 0.1–0.4 (Engineering ToolBox) |
//!
//! The locked-wheel coefficients follow the paper's Fig. 10 assumption: a
//! locked wheel dragged along its rolling direction slides on its tread
//! (least friction); dragged sideways it also ploughs (most friction), more
//! so on soft ground. They are modelling assumptions, not measurements.

use newheel_core::strategy::TerrainParams;
use serde::{Deserialize, Serialize};

/// A named ground preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Dry concrete.
    Concrete,
    /// Firm gravel.
    Gravel,
    /// Lunar regolith simulant.
    Regolith,
    /// Loose sand.
    Sand,
}

impl Preset {
    /// All presets.
    pub const ALL: [Preset; 4] = [
        Preset::Concrete,
        Preset::Gravel,
        Preset::Regolith,
        Preset::Sand,
    ];

    /// The coefficients.
    pub fn params(self) -> TerrainParams {
        let (mu, rolling, drag_long, drag_lat) = match self {
            Preset::Concrete => (0.85, 0.015, 0.60, 0.80),
            Preset::Gravel => (0.60, 0.020, 0.50, 0.75),
            Preset::Regolith => (0.73, 0.080, 0.55, 0.95),
            Preset::Sand => (0.58, 0.250, 0.50, 1.00),
        };
        TerrainParams {
            mu,
            rolling,
            drag_long,
            drag_lat,
            // The same rubber tyre on every preset: the tyre's compliance
            // is the module's, not the ground's, to first order.
            cornering_stiffness: newheel_core::strategy::drag::DEFAULT_CORNERING_STIFFNESS,
            slip_damping: newheel_core::strategy::drag::DEFAULT_SLIP_DAMPING,
        }
    }

    /// Parses a preset name.
    pub fn parse(s: &str) -> Option<Preset> {
        match s {
            "concrete" => Some(Preset::Concrete),
            "gravel" => Some(Preset::Gravel),
            "regolith" => Some(Preset::Regolith),
            "sand" => Some(Preset::Sand),
            _ => None,
        }
    }

    /// The name.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Concrete => "concrete",
            Preset::Gravel => "gravel",
            Preset::Regolith => "regolith",
            Preset::Sand => "sand",
        }
    }
}

/// A rectangle of other ground, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patch {
    /// `[x_min, y_min, x_max, y_max]`, m.
    pub rect: [f64; 4],
    /// The ground inside.
    pub preset: Preset,
}

/// The world's ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Terrain {
    /// Ground everywhere outside patches.
    pub preset: Preset,
    /// Slope grade, rad (0 is level).
    #[serde(default)]
    pub slope: f64,
    /// World direction the ground falls towards, rad.
    #[serde(default)]
    pub downhill: f64,
    /// Patches of other ground, first match wins.
    #[serde(default)]
    pub patches: Vec<Patch>,
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain {
            preset: Preset::Concrete,
            slope: 0.0,
            downhill: 0.0,
            patches: Vec::new(),
        }
    }
}

impl Terrain {
    /// Level ground of one preset.
    pub fn level(preset: Preset) -> Self {
        Terrain {
            preset,
            ..Terrain::default()
        }
    }

    /// The ground at world point (x, y).
    pub fn at(&self, x: f64, y: f64) -> TerrainParams {
        for p in &self.patches {
            let [x0, y0, x1, y1] = p.rect;
            if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                return p.preset.params();
            }
        }
        self.preset.params()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_ordered_and_anisotropic() {
        for p in Preset::ALL {
            let t = p.params();
            assert!(t.drag_lat > t.drag_long, "{p:?}");
            assert!(t.mu > 0.0 && t.rolling > 0.0);
            assert_eq!(Preset::parse(p.as_str()), Some(p));
        }
        assert!(Preset::Sand.params().rolling > Preset::Concrete.params().rolling);
    }

    #[test]
    fn patches_override_the_base_ground() {
        let mut t = Terrain::level(Preset::Concrete);
        t.patches.push(Patch {
            rect: [1.0, -1.0, 2.0, 1.0],
            preset: Preset::Sand,
        });
        assert_eq!(t.at(1.5, 0.0), Preset::Sand.params());
        assert_eq!(t.at(0.0, 0.0), Preset::Concrete.params());
    }
}
