//! The thermal state of a particle: specific enthalpy with the latent-heat
//! hysteresis of the paper (§2.5; docs/design.md §1.5). Pure functions; the heat
//! stage (next) moves enthalpy, this module says what it means.
//!
//! A particle's state is its specific enthalpy `h` (J/kg, f64), measured from
//! the solid at absolute zero, plus its phase. Along `h`:
//!
//! ```text
//!  solid, sensible     latent band (T from solidus to liquidus)     liquid, sensible
//! 0 ────────────── h_s ───────────────────────────────────── h_l ───────────────→ h
//!   T = T₀ + h/c_s        T = T_s + f (T_l − T_s)                  T = T_l + (h − h_l)/c_l
//! ```
//!
//! with `h_s = c_s (T_s − T₀)`, `h_l = h_s + L + c̄ (T_l − T_s)` (`c̄` the mean of
//! the two specific heats: the sensible heat of a melting range) and the
//! latent fraction `f = (h − h_s)/(h_l − h_s)`. For a sharp melting point
//! (water) `T_s = T_l`, the band is all latent heat and the temperature
//! stays at the melting point across it.
//!
//! The phase changes only at the band's ends, which gives the paper's rule:
//! a solid in the band is melting and becomes liquid only once `h ≥ h_l` (it
//! holds the whole latent heat); if it loses heat on the way, `h` falls back
//! below `h_s` and it is a sensible solid again, never having been liquid.
//! A liquid in the band is freezing and becomes solid only at `h ≤ h_s`.
//!
//! A material that softens across its range (`continuous`, wax: its blend
//! weight follows the latent fraction) stiffens across it the same way: a
//! liquid becomes solid as soon as it enters the band from above
//! (`h < h_l`), and then gives up its latent heat as a solid, stiffening
//! as the fraction falls (issue 9). Otherwise liquid wax cooling on a cold
//! plate moved as a liquid through its whole range and set at once at the
//! solidus.

/// Absolute zero in °C.
pub const ABSOLUTE_ZERO: f64 = -273.15;

/// Phase of a particle (the thermal state's other half; `Particles`
/// stores one per particle). Stored as a byte; `0` liquid, `1` solid in outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Phase {
    /// Moved by SPH (its share `β` of the blend aside).
    Liquid = 0,
    /// Part of the solid, moved by shape matching.
    Solid = 1,
}

/// Thermal properties of one material (SI, temperatures in °C).
#[derive(Clone, Debug, PartialEq)]
pub struct ThermalMaterial {
    /// J/(kg·K).
    pub specific_heat_solid: f64,
    /// J/(kg·K).
    pub specific_heat_liquid: f64,
    /// °C; equal to `liquidus` for a sharp melting point.
    pub solidus: f64,
    /// °C.
    pub liquidus: f64,
    /// J/kg.
    pub latent_heat: f64,
}

/// A change of phase at the end of the latent band.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhaseChange {
    /// Solid to liquid: the enthalpy rose past the top of the band.
    Melt,
    /// Liquid to solid: the enthalpy fell below the bottom of the band.
    Freeze,
}

impl ThermalMaterial {
    /// Enthalpy where the latent band starts (J/kg): the solid at the solidus.
    pub fn band_start(&self) -> f64 {
        self.specific_heat_solid * (self.solidus - ABSOLUTE_ZERO)
    }

    /// Enthalpy where the latent band ends (J/kg): the liquid at the liquidus.
    pub fn band_end(&self) -> f64 {
        self.band_start()
            + self.latent_heat
            + self.mean_specific_heat() * (self.liquidus - self.solidus)
    }

    fn mean_specific_heat(&self) -> f64 {
        0.5 * (self.specific_heat_solid + self.specific_heat_liquid)
    }

    /// Temperature (°C) at enthalpy `h`; the same for both phases.
    pub fn temperature(&self, h: f64) -> f64 {
        let (hs, hl) = (self.band_start(), self.band_end());
        if h <= hs {
            ABSOLUTE_ZERO + h / self.specific_heat_solid
        } else if h < hl {
            self.solidus + (h - hs) / (hl - hs) * (self.liquidus - self.solidus)
        } else {
            self.liquidus + (h - hl) / self.specific_heat_liquid
        }
    }

    /// Latent fraction at enthalpy `h`: 0 below the band (nothing absorbed,
    /// or all released), 1 above it (all absorbed), linear across it.
    pub fn latent_fraction(&self, h: f64) -> f64 {
        let (hs, hl) = (self.band_start(), self.band_end());
        if hl > hs {
            ((h - hs) / (hl - hs)).clamp(0.0, 1.0)
        } else if h >= hl {
            1.0
        } else {
            0.0
        }
    }

    /// The enthalpy of a particle of `phase` at temperature `t` (°C). A solid
    /// at or above the solidus starts at the band's start (no latent heat
    /// absorbed); a liquid at or below the liquidus at its end.
    pub fn enthalpy(&self, t: f64, phase: Phase) -> f64 {
        match phase {
            Phase::Solid if t >= self.solidus => self.band_start(),
            Phase::Solid => self.specific_heat_solid * (t - ABSOLUTE_ZERO),
            Phase::Liquid if t <= self.liquidus => self.band_end(),
            Phase::Liquid => self.band_end() + self.specific_heat_liquid * (t - self.liquidus),
        }
    }

    /// The phase after a particle of `phase` reached enthalpy `h`, and the
    /// change if there was one: a solid melts at the band's end; a liquid
    /// freezes at its start (the hysteresis), or, for a `continuous`
    /// material, as soon as it is inside the band.
    pub fn next_phase(
        &self,
        h: f64,
        phase: Phase,
        continuous: bool,
    ) -> (Phase, Option<PhaseChange>) {
        let freezes = if continuous {
            h < self.band_end()
        } else {
            h <= self.band_start()
        };
        match phase {
            Phase::Solid if h >= self.band_end() => (Phase::Liquid, Some(PhaseChange::Melt)),
            Phase::Liquid if freezes => (Phase::Solid, Some(PhaseChange::Freeze)),
            p => (p, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Material;

    fn water() -> ThermalMaterial {
        Material::water().heat.state
    }

    fn wax() -> ThermalMaterial {
        Material::wax().heat.state
    }

    #[test]
    fn temperature_and_enthalpy_round_trip_in_each_phase() {
        for m in [water(), wax()] {
            for t in [-250.0, -10.0, m.solidus - 1.0] {
                let h = m.enthalpy(t, Phase::Solid);
                assert!((m.temperature(h) - t).abs() < 1e-9, "solid at {t}");
            }
            for t in [m.liquidus + 0.5, 80.0, 150.0] {
                let h = m.enthalpy(t, Phase::Liquid);
                assert!((m.temperature(h) - t).abs() < 1e-9, "liquid at {t}");
            }
        }
    }

    #[test]
    fn the_band_holds_exactly_the_latent_heat_and_the_range_s_sensible_heat() {
        let w = water();
        assert!((w.band_end() - w.band_start() - 334_000.0).abs() < 1e-6);
        assert_eq!(w.temperature(w.band_start() + 100_000.0), 0.0);
        let x = wax();
        assert!((x.band_end() - x.band_start() - (200_000.0 + 2500.0 * 14.0)).abs() < 1e-6);
        // Temperature is continuous at both ends of the band.
        for m in [w, x] {
            for h in [m.band_start(), m.band_end()] {
                let (a, b) = (m.temperature(h - 1e-6), m.temperature(h + 1e-6));
                assert!((a - b).abs() < 1e-6, "jump at {h}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn a_continuous_material_freezes_as_it_enters_its_band_and_melts_as_it_leaves_it() {
        let m = wax();
        let h_l = m.band_end();
        // Liquid just above the band: a binary material stays liquid down to
        // the band's start, a continuous one freezes at once inside it.
        let h = h_l - 1.0;
        assert_eq!(m.next_phase(h, Phase::Liquid, false), (Phase::Liquid, None));
        assert_eq!(
            m.next_phase(h, Phase::Liquid, true),
            (Phase::Solid, Some(PhaseChange::Freeze))
        );
        assert_eq!(
            m.next_phase(h_l + 1.0, Phase::Liquid, true),
            (Phase::Liquid, None)
        );
        // Melting is the same for both: at the band's end.
        for continuous in [false, true] {
            assert_eq!(
                m.next_phase(h, Phase::Solid, continuous),
                (Phase::Solid, None)
            );
            assert_eq!(
                m.next_phase(h_l, Phase::Solid, continuous),
                (Phase::Liquid, Some(PhaseChange::Melt))
            );
        }
    }

    #[test]
    fn a_solid_melts_only_after_absorbing_all_the_latent_heat() {
        let m = water();
        let mut h = m.enthalpy(-5.0, Phase::Solid);
        let mut phase = Phase::Solid;
        let step = 1000.0; // J/kg per heating step
        let mut absorbed = 0.0;
        loop {
            h += step;
            absorbed += step;
            let (p, change) = m.next_phase(h, phase, false);
            phase = p;
            if change == Some(PhaseChange::Melt) {
                break;
            }
            assert_eq!(phase, Phase::Solid);
            assert!(m.temperature(h) <= 0.0);
        }
        // 5 K of sensible heat plus the whole latent heat, to one step.
        let needed = 2100.0 * 5.0 + 334_000.0;
        assert!((absorbed - needed).abs() <= step, "{absorbed} vs {needed}");
        assert_eq!(m.latent_fraction(h), 1.0);
    }

    #[test]
    fn reversal_a_solid_cooled_in_its_latent_stage_stays_solid_and_returns_to_its_enthalpy() {
        let m = water();
        let start = m.enthalpy(-3.0, Phase::Solid);
        let mut h = start;
        let mut phase = Phase::Solid;
        let steps = [7_000.0; 20]; // 140 kJ/kg in: 6.3 kJ/kg sensible, the rest latent
        for q in steps {
            h += q;
            phase = m.next_phase(h, phase, false).0;
        }
        assert_eq!(phase, Phase::Solid);
        assert!(m.latent_fraction(h) > 0.3 && m.latent_fraction(h) < 0.5);
        for q in steps {
            h -= q;
            let (p, change) = m.next_phase(h, phase, false);
            assert_eq!(change, None, "a phase change while cooling back");
            phase = p;
        }
        assert_eq!(phase, Phase::Solid);
        assert!((h - start).abs() < 1e-9);
        assert!((m.temperature(h) + 3.0).abs() < 1e-9);
        assert_eq!(m.latent_fraction(h), 0.0);
    }

    #[test]
    fn freezing_mirrors_melting() {
        let m = water();
        let mut h = m.enthalpy(2.0, Phase::Liquid);
        let mut phase = Phase::Liquid;
        let mut released = 0.0_f64;
        while phase == Phase::Liquid {
            h -= 1000.0;
            released += 1000.0;
            phase = m.next_phase(h, phase, false).0;
            if phase == Phase::Liquid {
                assert!(m.temperature(h) >= 0.0);
            }
        }
        assert!((released - (4186.0 * 2.0 + 334_000.0)).abs() <= 1000.0);
        assert_eq!(m.latent_fraction(h), 0.0);
        // A liquid that released part of its latent heat and takes it back
        // stays liquid: the mirror of the reversal rule.
        let start = m.enthalpy(1.0, Phase::Liquid);
        let mut h = start;
        let mut phase = Phase::Liquid;
        for q in [-50_000.0, -50_000.0, 50_000.0, 50_000.0] {
            h += q;
            let (p, change) = m.next_phase(h, phase, false);
            assert_eq!((p, change), (Phase::Liquid, None));
            phase = p;
        }
        assert!((h - start).abs() < 1e-9);
    }
}
