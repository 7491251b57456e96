//! Train-wide uncertain factors (ptc.md "Confidence"): each is the value times (1 + sd·z), z a
//! standard normal truncated at ±3, one draw per sample. [`perturb`] is the one place a draw
//! becomes a scenario.

use super::rng::SplitMix64;
use super::screening::{sample, Sampled, Scheme};
use crate::engine::adhesion::{Adhesion, Table};
use crate::engine::predict::{Budget, EngineError};
use crate::engine::scenario::Scenario;

/// Where each factor's normal draw is truncated (standard deviations).
pub const TRUNCATION_SD: f64 = 3.0;
/// μ after scaling is clipped to this range (-), the request's μ bound (`api::bounds::MU`).
pub const MU_RANGE: (f64, f64) = (0.01, 1.0);

/// The uncertainty of one prediction: relative standard deviations of the factors, how many
/// samples, the seed, and the confidence levels to report.
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// Relative sd of the adhesion coefficient, the whole μ profile scaled (-). 0: exact.
    pub adhesion_relative_sd: f64,
    /// Relative sd of every vehicle's masses and inertias (-). 0: exact.
    pub mass_relative_sd: f64,
    /// Relative sd of the brake force: the dynamic brake's torque limits, the seed air brake's
    /// torque (and the pneumatic shoe force, see [`perturb`]) (-). 0: exact.
    pub brake_force_relative_sd: f64,
    /// Relative sd of the brake-pipe propagation speed (-). 0: exact. No brake of this engine
    /// has a propagation speed yet (see [`perturb`]): accepted, drawn, without effect.
    pub propagation_relative_sd: f64,
    /// Samples drawn (each simulated, or screened by a surrogate: [`Scheme`]).
    pub samples: usize,
    /// Seed of the draws: the same seed gives the same samples.
    pub seed: u64,
    /// Probabilities at which the quantiles are reported, each in (0, 1), increasing.
    pub confidence: Vec<f64>,
    /// Return every sample's stopping distance in sample order (`samples_m`); every sample is
    /// then simulated.
    pub return_samples: bool,
    /// Which draws are simulated ([`Scheme`]).
    pub scheme: Scheme,
}

impl Default for Uncertainty {
    fn default() -> Self {
        Self {
            adhesion_relative_sd: 0.0,
            mass_relative_sd: 0.0,
            brake_force_relative_sd: 0.0,
            propagation_relative_sd: 0.0,
            samples: 1000,
            seed: 1,
            confidence: vec![0.5, 0.9, 0.95, 0.99],
            return_samples: false,
            scheme: Scheme::default(),
        }
    }
}

/// One sample's multipliers, each 1 + sd·z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Factors {
    /// Multiplier of μ.
    pub adhesion: f64,
    /// Multiplier of every mass and inertia.
    pub mass: f64,
    /// Multiplier of the brake forces.
    pub brake_force: f64,
    /// Multiplier of the brake-pipe propagation speed.
    pub propagation: f64,
}

impl Factors {
    /// No change.
    pub const NOMINAL: Factors = Factors { adhesion: 1.0, mass: 1.0, brake_force: 1.0, propagation: 1.0 };
}

impl Uncertainty {
    /// The factors of sample `index`. All four normals are drawn whatever the sds, in a fixed
    /// order, so a factor's draw does not depend on which other factors are uncertain.
    pub fn factors(&self, index: usize) -> Factors {
        let mut g = SplitMix64::for_sample(self.seed, index as u64);
        let mut f = |sd: f64| 1.0 + sd * g.truncated_normal(TRUNCATION_SD);
        Factors {
            adhesion: f(self.adhesion_relative_sd),
            mass: f(self.mass_relative_sd),
            brake_force: f(self.brake_force_relative_sd),
            propagation: f(self.propagation_relative_sd),
        }
    }
}

fn scale_mu(t: &Table, k: f64) -> Table {
    let rows = t.rows.iter().map(|&(x, mu)| (x, (mu * k).clamp(MU_RANGE.0, MU_RANGE.1))).collect();
    Table { rows, interpolation: t.interpolation }
}

/// The scenario of one sample: `s` with its factors applied (and no uncertainty of its own).
pub fn perturb(s: &Scenario, f: &Factors) -> Scenario {
    let mut p = s.clone();
    p.uncertainty = None;
    p.adhesion = match &s.adhesion {
        Adhesion::Constant(mu) => Adhesion::Constant((mu * f.adhesion).clamp(MU_RANGE.0, MU_RANGE.1)),
        Adhesion::ByTime(t) => Adhesion::ByTime(scale_mu(t, f.adhesion)),
        Adhesion::ByDistance(t) => Adhesion::ByDistance(scale_mu(t, f.adhesion)),
        Adhesion::BySpeed(t) => Adhesion::BySpeed(scale_mu(t, f.adhesion)),
        // μ(v) scales with the factor; `Adhesion::at` caps it at 1.
        Adhesion::CurtiusKniffler { factor } => Adhesion::CurtiusKniffler { factor: factor * f.adhesion },
    };
    for v in &mut p.vehicles {
        v.carbody_mass_kg *= f.mass;
        v.carbody_pitch_inertia_kgm2 *= f.mass;
        v.bogie_mass_kg *= f.mass;
        v.bogie_pitch_inertia_kgm2 *= f.mass;
        v.wheelset_mass_kg *= f.mass;
        v.wheelset_inertia_kgm2 *= f.mass;
    }
    let b = &mut p.braking;
    // The dynamic brake's limits: the DC current limit (torque = k_t·gear·i_max), the AC torque
    // and power limits. The closed-loop controllers command a share of these.
    b.dc.peak_current_a *= f.brake_force;
    b.ac.max_axle_torque_nm *= f.brake_force;
    b.ac.max_power_w *= f.brake_force;
    if let Some(air) = b.air_brake.as_mut() {
        air.torque_nm *= f.brake_force;
    }
    perturb_pneumatic(&mut p, f);
    p
}

/// The pneumatic brake's share of a sample (airbrake.md): its shoe force times
/// `f.brake_force`, its brake-pipe propagation speed times `f.propagation`. The shoe force is
/// the rigging's, not the load's (F_n = NBR·m·g·p/345 kPa with the NBR referred to the nominal
/// mass), so the mass factor must not scale it: every vehicle's net braking ratio is divided
/// by `f.mass` as well.
fn perturb_pneumatic(s: &mut Scenario, f: &Factors) {
    if s.braking.pneumatic.is_none() {
        return;
    }
    for v in &mut s.vehicles {
        v.brake.net_braking_ratio *= f.brake_force / f.mass;
    }
    if let Some(pn) = s.braking.pneumatic.as_mut() {
        pn.propagation_mps *= f.propagation;
    }
}

/// Each sample's stopping distance (m; `None` when it did not stop), in sample order, by `u`'s
/// scheme with `u`'s confidence levels decided by simulated samples, run on the current rayon
/// pool (the service's worker pool when called from one of its jobs), all under one `budget`.
/// Any sample's error fails the whole: a distribution is never partial. `nominal_m`: see
/// [`sample`].
pub fn sample_distances(
    s: &Scenario,
    u: &Uncertainty,
    nominal_m: Option<f64>,
    budget: &Budget,
) -> Result<Sampled, EngineError> {
    sample(s, u, &u.confidence, nominal_m, budget)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::vehicle::VehicleParams;

    #[test]
    fn perturb_scales_the_shoe_force_by_brake_force_only_and_the_propagation() {
        use crate::engine::brakes::pneumatic::{ApplicationKind, Pneumatic};
        let mut s = Scenario::seed_notch(vec![VehicleParams::wagon_loaded()], 50.0, 0.3, 2);
        s.braking.pneumatic = Some(Pneumatic::new(ApplicationKind::FullService));
        let f = Factors { adhesion: 1.0, mass: 1.1, brake_force: 0.9, propagation: 1.2 };
        let p = perturb(&s, &f);
        let shoe = |s: &Scenario| s.vehicles[0].brake.shoe_force_n(s.vehicles[0].total_mass_kg(), 441.0);
        assert!((shoe(&p) / shoe(&s) - 0.9).abs() < 1e-12, "heavier, not harder braked");
        let c = |s: &Scenario| s.braking.pneumatic.map(|x| x.propagation_mps).unwrap_or(0.0);
        assert!((c(&p) / c(&s) - 1.2).abs() < 1e-12);
    }

    #[test]
    fn perturb_scales_what_it_says_and_clips_mu() {
        let s = Scenario::seed_notch(vec![VehicleParams::locomotive_sd90mac()], 50.0, 0.6, 2);
        let f = Factors { adhesion: 2.0, mass: 1.1, brake_force: 0.9, propagation: 1.0 };
        let p = perturb(&s, &f);
        assert_eq!(p.adhesion, Adhesion::Constant(1.0), "clipped at the top of the μ range");
        assert!((p.vehicles[0].carbody_mass_kg / s.vehicles[0].carbody_mass_kg - 1.1).abs() < 1e-12);
        assert!((p.braking.dc.peak_current_a / s.braking.dc.peak_current_a - 0.9).abs() < 1e-12);
        assert_eq!(perturb(&s, &Factors::NOMINAL), Scenario { uncertainty: None, ..s.clone() });
    }

    #[test]
    fn factors_are_truncated_and_independent_of_other_sds() {
        let u = Uncertainty { adhesion_relative_sd: 0.1, ..Default::default() };
        let w = Uncertainty { mass_relative_sd: 0.2, ..u.clone() };
        for i in 0..2000 {
            let (a, b) = (u.factors(i), w.factors(i));
            assert_eq!(a.adhesion, b.adhesion);
            assert!((a.adhesion - 1.0).abs() <= 0.3 + 1e-12);
            assert_eq!(a.mass, 1.0);
        }
    }
}
