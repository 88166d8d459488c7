//! The `[whitewater]` settings: every parameter of the diffuse-particle model with its unit and
//! default. Defaults are the values of Ihmsen et al. 2012 (Table 1), as SPlisHSPlasH's
//! FoamGenerator also ships them; where the paper states a per-step factor, the rate here is
//! that factor per 20 ms step (the paper's and FoamGenerator's step), so that the result does
//! not depend on the number of substeps.

use serde::{Deserialize, Serialize};

/// Settings of the whitewater stage (`[whitewater]` in a pipeline).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WhitewaterParams {
    /// Clamping range of the trapped-air potential, the scaled velocity difference
    /// sum_j |v_ij| (1 - v^_ij . x^_ij) W~_ij (m/s). Default [5, 20].
    pub trapped_air: [f64; 2],
    /// Clamping range of the wave-crest potential, the convex curvature sum_j (1 - n_i . n_j) W~_ij
    /// of surface particles moving along their normal (dimensionless). Default [2, 8].
    pub wave_crest: [f64; 2],
    /// Clamping range of the kinetic-energy potential 1/2 |v|^2 (J/kg; the paper's 1/2 m v^2
    /// per unit mass, so the range does not depend on the particle size). Default [5, 50].
    pub kinetic_energy: [f64; 2],
    /// Diffuse particles per fluid particle and second at full trapped-air potential k_ta (1/s).
    /// Default 4000.
    pub trapped_air_rate: f64,
    /// Diffuse particles per fluid particle and second at full wave-crest potential k_wc (1/s).
    /// Default 50000.
    pub wave_crest_rate: f64,
    /// Lifetime of a foam particle (s): drawn uniformly in this range at birth, spent only
    /// while the particle is foam. Default [2, 5].
    pub lifetime: [f64; 2],
    /// Buoyancy of bubbles k_b, in multiples of -gravity. Default 2.
    pub buoyancy: f64,
    /// Drag rate pulling a bubble's velocity towards the fluid's (1/s): the paper's k_d = 0.8
    /// per 20 ms step. Default 40.
    pub bubble_drag: f64,
    /// Air drag rate on spray (1/s); 0 keeps spray ballistic, as in the paper. Default 0.
    pub spray_drag: f64,
    /// A diffuse particle with fewer fluid neighbours than this is spray. Default 6.
    pub spray_neighbors: f64,
    /// A diffuse particle with more fluid neighbours than this is a bubble. Default 20.
    pub bubble_neighbors: f64,
    /// Multiplies both generation rates (an artist's global amount). Default 1.
    pub rate_scale: f64,
    /// Upper bound on the diffuse particles generated per fluid particle and frame. Default 64.
    pub max_per_particle: u32,
    /// Seed of the deterministic random numbers (with frame and particle id). Default 0.
    pub seed: u64,
}

/// The stage's numerical method, part of the settings fingerprint: 2 = substeps per particle
/// (1 was one substep length for every particle, set by the fastest fluid particle).
const METHOD: &str = "rankine whitewater method 2";

impl Default for WhitewaterParams {
    fn default() -> Self {
        Self {
            trapped_air: [5.0, 20.0],
            wave_crest: [2.0, 8.0],
            kinetic_energy: [5.0, 50.0],
            trapped_air_rate: 4000.0,
            wave_crest_rate: 50000.0,
            lifetime: [2.0, 5.0],
            buoyancy: 2.0,
            bubble_drag: 40.0,
            spray_drag: 0.0,
            spray_neighbors: 6.0,
            bubble_neighbors: 20.0,
            rate_scale: 1.0,
            max_per_particle: 64,
            seed: 0,
        }
    }
}

impl WhitewaterParams {
    /// Checks every field; the error names the field and how to fix it.
    pub fn validate(&self) -> Result<(), String> {
        let range = |name: &str, r: [f64; 2]| {
            if r.iter().all(|v| v.is_finite() && *v >= 0.0) && r[0] < r[1] {
                Ok(())
            } else {
                Err(format!(
                    "field `whitewater.{name}` is {r:?}; it needs two finite values 0 <= min < max"
                ))
            }
        };
        range("trapped_air", self.trapped_air)?;
        range("wave_crest", self.wave_crest)?;
        range("kinetic_energy", self.kinetic_energy)?;
        range("lifetime", self.lifetime)?;
        for (name, v) in [
            ("trapped_air_rate", self.trapped_air_rate),
            ("wave_crest_rate", self.wave_crest_rate),
            ("buoyancy", self.buoyancy),
            ("bubble_drag", self.bubble_drag),
            ("spray_drag", self.spray_drag),
            ("spray_neighbors", self.spray_neighbors),
            ("bubble_neighbors", self.bubble_neighbors),
            ("rate_scale", self.rate_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "field `whitewater.{name}` is {v}; it must be a finite number >= 0"
                ));
            }
        }
        if self.spray_neighbors > self.bubble_neighbors {
            return Err(format!(
                "field `whitewater.spray_neighbors` ({}) is above `bubble_neighbors` ({}); spray needs fewer neighbours than bubbles",
                self.spray_neighbors, self.bubble_neighbors
            ));
        }
        if self.bubble_drag == 0.0 {
            return Err("field `whitewater.bubble_drag` is 0: bubbles would never follow the fluid; use a rate > 0 (1/s), default 40".into());
        }
        if self.max_per_particle > 4096 {
            return Err(format!(
                "field `whitewater.max_per_particle` is {}; at most 4096",
                self.max_per_particle
            ));
        }
        Ok(())
    }

    /// A fingerprint of the settings and of the stage's numerical method (CRC-32 of their
    /// TOML after the `METHOD` line), recorded in every output frame: frames made by an earlier method
    /// count as stale and are recomputed.
    pub fn fingerprint(&self) -> String {
        let text = toml::to_string(self).expect("whitewater settings serialise");
        format!(
            "{:08x}",
            crc32fast::hash(format!("{METHOD}\n{text}").as_bytes())
        )
    }
}
