//! The automatic air brake of every vehicle (airbrake.md): the brake-pipe application, its
//! propagation along the train, each vehicle's brake-cylinder build-up, the shoe normal force
//! from the net braking ratio, and the shoe's friction against the wheel tread.
//!
//! The force-side defaults (net braking ratio, rigging efficiency, cylinder pressures) are sourced
//! in `docs/airbrake.md` ("Sources of the defaults"), conservative (the weaker brake) where the
//! sources disagree; the numbers still marked *stand-in* are airbrake.md's from secondary
//! sources. Every one is a request parameter, and the stand-ins the force side had before model
//! version m6 are kept here as `STAND_IN_*` so a request can state them.

use crate::engine::scenario::GRAVITY_MPS2;
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};
use crate::engine::vehicle::{VehicleKind, VehicleParams};

/// Brake-cylinder pressure the AAR refers the net braking ratio to (kPa): 50 psi.
pub const NBR_REFERENCE_KPA: f64 = 345.0;
/// Brake-pipe charge (kPa): 90 psi. Only documents what the reductions are taken from.
pub const BRAKE_PIPE_KPA: f64 = 620.0;
/// Smallest service reduction (kPa): 7 psi, `minimum_service`.
pub const MINIMUM_REDUCTION_KPA: f64 = 48.0;
/// Full-service reduction (kPa): 26 psi from a 90 psi pipe, where the auxiliary reservoir and
/// the cylinder equalize.
pub const FULL_SERVICE_REDUCTION_KPA: f64 = 179.0;
/// Cylinder pressure per kPa of brake-pipe reduction in service (-): the AAR reservoir and
/// cylinder volumes give 2.5.
pub const CYLINDER_PER_REDUCTION: f64 = 2.5;
/// Full-service (equalization) cylinder pressure (kPa): 64 psi.
pub const FULL_SERVICE_CYLINDER_KPA: f64 = 441.0;
/// Emergency cylinder pressure (kPa): 77 psi, both reservoir compartments.
pub const EMERGENCY_CYLINDER_KPA: f64 = 531.0;
/// Minimum-service cylinder pressure (kPa): 48 kPa × 2.5 ≈ 121 kPa.
pub const MINIMUM_SERVICE_CYLINDER_KPA: f64 = 121.0;
/// Service propagation speed along the brake pipe (m/s). *Stand-in*: 500 ft/s = 152 m/s.
pub const SERVICE_PROPAGATION_MPS: f64 = 152.0;
/// Emergency propagation speed (m/s), every control valve venting locally. *Stand-in*:
/// 900 ft/s = 274 m/s.
pub const EMERGENCY_PROPAGATION_MPS: f64 = 274.0;
/// Net braking ratio of a loaded car (-), at 345 kPa: the lowest AAR S-401 lets a loaded car with
/// composition shoes be built to (6.5 %), taken as the conservative end of the S-401 range
/// (docs/airbrake.md). Stand-in before m6: [`STAND_IN_LOADED_NBR`].
pub const LOADED_NBR: f64 = 0.065;
/// Share of the loaded car's shoe force an empty/load device leaves the empty car (-): the low
/// end of "35 to 60 percent" (ARRC Air Brakes and Train Handling manual, 67.12.1), the weaker
/// empty brake.
pub const EMPTY_LOAD_EMPTY_SHARE: f64 = 0.35;
/// Rigging efficiency (-): the share of the design shoe force that the levers, rods and beams
/// deliver to the treads. 0.83, the tread-brake value of a published UIC 544-1 style
/// calculation; the AAR ratio may already be net of these losses (then 1), and the weaker brake
/// is taken (docs/airbrake.md). Stand-in before m6: [`STAND_IN_RIGGING_EFFICIENCY`].
pub const RIGGING_EFFICIENCY: f64 = 0.83;
/// Net braking ratio of a locomotive (-). *Stand-in*: 0.25 (no source found; the locomotives'
/// air brake bails off by default).
pub const LOCOMOTIVE_NBR: f64 = 0.25;
/// The loaded car's net braking ratio before m6 (-).
pub const STAND_IN_LOADED_NBR: f64 = 0.08;
/// The empty car's net braking ratio before m6 (-).
pub const STAND_IN_EMPTY_NBR: f64 = 0.25;
/// The rigging efficiency before m6 (-): none, the ratio taken as delivered.
pub const STAND_IN_RIGGING_EFFICIENCY: f64 = 1.0;

/// Net braking ratio of an empty car with an empty/load device (-): [`EMPTY_LOAD_EMPTY_SHARE`] of
/// the shoe force the loaded car of mass `loaded_kg` gets at [`LOADED_NBR`], over the empty
/// car's own mass `empty_kg`.
pub fn empty_load_empty_nbr(loaded_kg: f64, empty_kg: f64) -> f64 {
    EMPTY_LOAD_EMPTY_SHARE * LOADED_NBR * loaded_kg / empty_kg
}

/// Cylinder time constant in service (s). *Stand-in*: 7.
pub const SERVICE_TIME_CONSTANT_S: f64 = 7.0;
/// Cylinder time constant in emergency (s). *Stand-in*: 3.
pub const EMERGENCY_TIME_CONSTANT_S: f64 = 3.0;
/// After this many time constants the cylinder counts as at its target: exp(−20) ≈ 2e-9, far
/// below any tolerance, so the model stops telling the integrator it depends on time.
pub const SETTLED_TIME_CONSTANTS: f64 = 20.0;

/// The brake application and the cylinder pressure it asks of every vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ApplicationKind {
    /// 48 kPa reduction: p_t = 121 kPa.
    MinimumService,
    /// A service reduction r (kPa, 48–179): p_t = min(2.5 r, 441 kPa).
    Service {
        /// Brake-pipe reduction (kPa).
        reduction_kpa: f64,
    },
    /// 179 kPa reduction, the PTC penalty: p_t = 441 kPa.
    FullService,
    /// Emergency: p_t = 531 kPa, faster propagation and build-up.
    Emergency,
}

impl ApplicationKind {
    /// Target brake-cylinder pressure p_t (kPa).
    pub fn target_cylinder_kpa(&self) -> f64 {
        match self {
            ApplicationKind::MinimumService => MINIMUM_SERVICE_CYLINDER_KPA,
            ApplicationKind::Service { reduction_kpa } => {
                (CYLINDER_PER_REDUCTION * reduction_kpa).min(FULL_SERVICE_CYLINDER_KPA)
            }
            ApplicationKind::FullService => FULL_SERVICE_CYLINDER_KPA,
            ApplicationKind::Emergency => EMERGENCY_CYLINDER_KPA,
        }
    }

    /// Whether this is an emergency application (its own propagation speed and time constant).
    pub fn is_emergency(&self) -> bool {
        matches!(self, ApplicationKind::Emergency)
    }

    /// The request's name of the application.
    pub fn name(&self) -> &'static str {
        match self {
            ApplicationKind::MinimumService => "minimum_service",
            ApplicationKind::Service { .. } => "service",
            ApplicationKind::FullService => "full_service",
            ApplicationKind::Emergency => "emergency",
        }
    }
}

/// What the locomotives' own air brakes do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LocomotiveAir {
    /// Released ("bailed off"), as engineers do while the dynamic brake works (default).
    BailOff,
    /// Applied like the cars'.
    Apply,
}

/// Brake-shoe material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shoe {
    /// High-friction composition shoe (default): the TPS simulator's curve.
    Composition,
    /// Cast-iron shoe: Karwatzki's formula, falling with speed and block force.
    CastIron,
}

/// Composition-shoe friction against tread speed (km/h, μ_s): the TPS simulator's curve, given
/// there per mph (0, 1, 10, 20, 40, 50, 80 mph), linear between rows and constant beyond.
pub const COMPOSITION_FRICTION: [(f64, f64); 7] =
    [(0.0, 0.557), (1.609, 0.557), (16.09, 0.425), (32.19, 0.382), (64.37, 0.343), (80.47, 0.331), (128.7, 0.307)];

impl Shoe {
    /// Shoe friction μ_s at tread speed `v_kmh` (≥ 0) with a normal force per block of
    /// `block_force_kn` (one block per wheel), and dμ_s/dV (per km/h).
    pub fn friction(&self, v_kmh: f64, block_force_kn: f64) -> (f64, f64) {
        let v = v_kmh.abs();
        match self {
            Shoe::Composition => {
                let t = &COMPOSITION_FRICTION;
                if v >= t[t.len() - 1].0 {
                    return (t[t.len() - 1].1, 0.0);
                }
                let j = t.iter().rposition(|r| r.0 <= v).unwrap_or(0);
                let (a, b) = (t[j], t[j + 1]);
                let s = (b.1 - a.1) / (b.0 - a.0);
                (a.1 + s * (v - a.0), s * v_kmh.signum())
            }
            Shoe::CastIron => {
                // Karwatzki: μ = 0.6 (1.6F + 100)/(8F + 100) · (V + 100)/(5V + 100).
                let f = block_force_kn.max(0.0);
                let kf = 0.6 * (1.6 * f + 100.0) / (8.0 * f + 100.0);
                let kv = (v + 100.0) / (5.0 * v + 100.0);
                let dkv = ((5.0 * v + 100.0) - 5.0 * (v + 100.0)) / (5.0 * v + 100.0).powi(2);
                (kf * kv, kf * dkv * v_kmh.signum())
            }
        }
    }
}

/// One vehicle's air-brake equipment (airbrake.md "Equipment").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleBrake {
    /// Net braking ratio (-): the design shoe force at 345 kPa (50 psi) cylinder pressure over
    /// the vehicle's weight, as the AAR states it. Defaults: loaded wagon [`LOADED_NBR`] 0.065,
    /// empty wagon by its empty/load device ([`empty_load_empty_nbr`]: 0.096 for `wagon_empty`),
    /// locomotive [`LOCOMOTIVE_NBR`] 0.25.
    pub net_braking_ratio: f64,
    /// Rigging efficiency η (-): the share of the design shoe force that reaches the treads.
    /// Default [`RIGGING_EFFICIENCY`] 0.83.
    pub rigging_efficiency: f64,
    /// Shoe material. Default composition.
    pub shoe: Shoe,
    /// Factor on the shoe's friction law μ_s(V, F) (-): a worn, glazed, wet or hot shoe below
    /// its law, a per-car draw of the confidence level. Default 1 (the law as tabulated).
    pub friction_factor: f64,
}

impl VehicleBrake {
    /// A composition-shoe brake with this net braking ratio and the default rigging efficiency.
    pub const fn composition(net_braking_ratio: f64) -> Self {
        Self {
            net_braking_ratio,
            rigging_efficiency: RIGGING_EFFICIENCY,
            shoe: Shoe::Composition,
            friction_factor: 1.0,
        }
    }

    /// Total shoe normal force of a vehicle of mass `mass_kg` at cylinder pressure `p_kpa` (N):
    /// F_n = NBR · η · m · g · p / 345 kPa.
    pub fn shoe_force_n(&self, mass_kg: f64, p_kpa: f64) -> f64 {
        self.net_braking_ratio * self.rigging_efficiency * mass_kg * GRAVITY_MPS2 * p_kpa / NBR_REFERENCE_KPA
    }
}

/// The automatic air brake of the whole train (airbrake.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pneumatic {
    /// The application. The request has no default: it is what is asked.
    pub application: ApplicationKind,
    /// Electronically controlled pneumatic brakes: every vehicle starts at t_0 (-). Default false.
    pub ecp: bool,
    /// With distributed power, the lead unit of every remote locomotive group vents the pipe on
    /// a radio command; without, only the lead locomotive does. Default true.
    pub dp_radio: bool,
    /// From the brake request to the application at the venting vehicles, t_0 (s). Default 0.
    pub delay_s: f64,
    /// Speed of the application along the pipe, c (m/s). Default 152 service, 274 emergency
    /// (*stand-in*).
    pub propagation_mps: f64,
    /// Brake-cylinder time constant τ (s). Default 7 service, 3 emergency (*stand-in*).
    pub cylinder_time_constant_s: f64,
    /// Brake-cylinder pressure p_t every vehicle goes to (kPa). Default the application's
    /// ([`ApplicationKind::target_cylinder_kpa`]: 441 full service, 531 emergency).
    pub cylinder_kpa: f64,
    /// Locomotives' own air brake. Default bail-off.
    pub locomotive: LocomotiveAir,
}

impl Pneumatic {
    /// An application with every other parameter at its default.
    pub fn new(application: ApplicationKind) -> Self {
        let e = application.is_emergency();
        Self {
            application,
            ecp: false,
            dp_radio: true,
            delay_s: 0.0,
            propagation_mps: if e { EMERGENCY_PROPAGATION_MPS } else { SERVICE_PROPAGATION_MPS },
            cylinder_time_constant_s: if e { EMERGENCY_TIME_CONSTANT_S } else { SERVICE_TIME_CONSTANT_S },
            cylinder_kpa: application.target_cylinder_kpa(),
            locomotive: LocomotiveAir::BailOff,
        }
    }

    /// Target cylinder pressure p_t (kPa).
    pub fn target_kpa(&self) -> f64 {
        self.cylinder_kpa
    }

    /// Whether vehicle `v`'s air brake applies at all.
    pub fn applies_on(&self, v: &VehicleParams) -> bool {
        v.kind == VehicleKind::Wagon || self.locomotive == LocomotiveAir::Apply
    }

    /// Onset time t_i of every vehicle (s), front first: t_0 + d_i / c, d_i the distance along
    /// the train (over couplers) from the nearest venting vehicle's centre to vehicle i's
    /// centre. ECP: t_0 for all. Computed once per run.
    pub fn onset_times_s(&self, vehicles: &[VehicleParams]) -> Vec<f64> {
        let t0 = self.delay_s;
        if self.ecp {
            return vec![t0; vehicles.len()];
        }
        let mut centres = Vec::with_capacity(vehicles.len());
        let mut front = 0.0;
        for v in vehicles {
            centres.push(front + 0.5 * v.length_m);
            front += v.length_m;
        }
        let is_loco = |i: usize| vehicles[i].kind == VehicleKind::Locomotive;
        // The lead unit of each locomotive group vents: its automatic brake valve is the one cut
        // in, and the trailing units of a group only relay the pipe. The head-end group always;
        // with radio DP every remote group too. A consist without a locomotive (the request
        // refuses it) would vent from the front vehicle.
        let leads: Vec<usize> = (0..vehicles.len()).filter(|&i| is_loco(i) && (i == 0 || !is_loco(i - 1))).collect();
        let venting: Vec<f64> = match (self.dp_radio, leads.first()) {
            (true, Some(_)) => leads.iter().map(|&i| centres[i]).collect(),
            (false, Some(&i)) => vec![centres[i]],
            (_, None) => vec![centres.first().copied().unwrap_or(0.0)],
        };
        centres
            .iter()
            .map(|&c| {
                let d = venting.iter().map(|&x| (x - c).abs()).fold(f64::INFINITY, f64::min);
                t0 + d / self.propagation_mps
            })
            .collect()
    }

    /// Cylinder pressure at time t of a vehicle whose application starts at `onset_s` (kPa),
    /// p_t (1 − exp(−(t − t_i)/τ)), and its time derivative (kPa/s).
    pub fn cylinder_kpa(&self, t: f64, onset_s: f64) -> (f64, f64) {
        if t <= onset_s {
            return (0.0, 0.0);
        }
        let pt = self.target_kpa();
        let tau = self.cylinder_time_constant_s;
        if tau <= 0.0 {
            return (pt, 0.0);
        }
        let e = (-(t - onset_s) / tau).exp();
        (pt * (1.0 - e), pt * e / tau)
    }

    /// When the last cylinder counts as settled at its target (s).
    pub fn settled_by_s(&self, onsets: &[f64]) -> f64 {
        onsets.iter().copied().fold(self.delay_s, f64::max) + SETTLED_TIME_CONSTANTS * self.cylinder_time_constant_s
    }
}

/// One vehicle's pneumatic brake as a model needs it each evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleAir {
    /// Onset t_i (s); infinite for a vehicle whose air brake stays released.
    pub onset_s: f64,
    /// Shoe normal force per wheelset at 1 kPa (N/kPa).
    pub force_per_kpa_n: f64,
    /// Shoe material.
    pub shoe: Shoe,
    /// Factor on the shoe's friction law ([`VehicleBrake::friction_factor`]).
    pub friction_factor: f64,
}

impl VehicleAir {
    /// Every vehicle's brake under `p`, front first.
    pub fn of_train(p: &Pneumatic, vehicles: &[VehicleParams]) -> Vec<VehicleAir> {
        let onsets = p.onset_times_s(vehicles);
        vehicles
            .iter()
            .zip(onsets)
            .map(|(v, t)| VehicleAir {
                onset_s: if p.applies_on(v) { t } else { f64::INFINITY },
                force_per_kpa_n: v.brake.shoe_force_n(v.total_mass_kg(), 1.0) / v.axles() as f64,
                shoe: v.brake.shoe,
                friction_factor: v.brake.friction_factor,
            })
            .collect()
    }

    /// Shoe normal force on one wheelset (N) at time t.
    pub fn wheelset_force_n(&self, p: &Pneumatic, t: f64) -> f64 {
        self.force_per_kpa_n * p.cylinder_kpa(t, self.onset_s).0
    }

    /// Shoe retarding force at the tread of one wheelset (N, ≥ 0) at tread speed `v_mps` ≥ 0
    /// with normal force `fn_n`, and its derivative in the tread speed (N·s/m).
    pub fn retarding_n(&self, fn_n: f64, v_mps: f64) -> (f64, f64) {
        if fn_n <= 0.0 {
            return (0.0, 0.0);
        }
        // One block per wheel: half the wheelset's normal force, in kN.
        let (mu, dmu) = self.shoe.friction(mps_to_kmh(v_mps), 0.5 * fn_n / 1000.0);
        let k = self.friction_factor;
        (k * mu * fn_n, k * dmu * KMH_PER_MPS * fn_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_follow_the_application() {
        assert_eq!(ApplicationKind::FullService.target_cylinder_kpa(), 441.0);
        assert_eq!(ApplicationKind::Service { reduction_kpa: 100.0 }.target_cylinder_kpa(), 250.0);
        assert_eq!(ApplicationKind::Service { reduction_kpa: 179.0 }.target_cylinder_kpa(), 441.0);
        assert_eq!(ApplicationKind::Emergency.target_cylinder_kpa(), 531.0);
    }

    #[test]
    fn composition_curve_is_the_table_and_cast_iron_falls_with_speed() {
        let s = Shoe::Composition;
        assert_eq!(s.friction(0.0, 10.0).0, 0.557);
        assert!((s.friction(16.09, 10.0).0 - 0.425).abs() < 1e-12);
        assert_eq!(s.friction(300.0, 10.0), (0.307, 0.0));
        let (a, da) = s.friction(40.0, 10.0);
        let (b, _) = s.friction(40.001, 10.0);
        assert!(((b - a) / 0.001 - da).abs() < 1e-6);
        let c = Shoe::CastIron;
        assert!(c.friction(100.0, 20.0).0 < c.friction(10.0, 20.0).0);
        assert!(c.friction(10.0, 40.0).0 < c.friction(10.0, 5.0).0);
        assert!((c.friction(0.0, 0.0).0 - 0.6).abs() < 1e-12);
    }

    #[test]
    fn onsets_from_the_nearest_venting_locomotive() {
        let mut train = vec![VehicleParams::locomotive_sd90mac()];
        train.extend(std::iter::repeat_n(VehicleParams::wagon_loaded(), 10));
        train.push(VehicleParams::locomotive_sd90mac());
        let p = Pneumatic::new(ApplicationKind::FullService);
        let t = p.onset_times_s(&train);
        // Wagon 5 is 12.2 + 4·20 + 10 m from the lead's centre and 12.2 + 5·20 + 10 from the rear's.
        assert!((t[5] - 102.2 / 152.0).abs() < 1e-12);
        assert!((t[6] - 102.2 / 152.0).abs() < 1e-12);
        assert_eq!(t[11], 0.0);
        let head = Pneumatic { dp_radio: false, ..p }.onset_times_s(&train);
        assert!((head[11] - (12.2 + 200.0 + 12.2) / 152.0).abs() < 1e-12);
        assert!(Pneumatic { ecp: true, ..p }.onset_times_s(&train).iter().all(|&x| x == 0.0));
    }
}
