//! Equations of motion: the multibody train of chapter 3 ([`full`]) and the one-degree-of-
//! freedom-per-vehicle reduction for long consists ([`reduced`]). Both implement
//! [`crate::engine::solver::System`] and report the same [`Observation`].

pub mod environment;
pub mod forces;
pub mod full;
pub mod lumped;
pub mod reduced;
pub mod rigid;
mod step_end;
pub mod tracking;

pub(crate) use step_end::{ObservedRates, StepEndObservation};

use super::solver::System;
use crate::engine::control::MeasurementKind;

/// One number per axle, vehicle by vehicle, front first, in one allocation: `rows[i]` is
/// vehicle i's axles. A consist's observation has seven of them and the recorder three; as a
/// vector per vehicle they were 1,000 allocations per run for 100 cars, a tenth of a
/// distance-only rigid stop's instructions (2.61 against 2.34 M).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PerAxle<T = f64> {
    values: Vec<T>,
    /// Where each vehicle's axles start in `values`, and one past the last.
    starts: Vec<usize>,
}

impl<T: Clone + Default> PerAxle<T> {
    /// Zeros (defaults) for a consist with these axle counts per vehicle.
    pub fn zeros(axles: &[usize]) -> Self {
        let mut starts = Vec::with_capacity(axles.len() + 1);
        let mut n = 0;
        starts.push(0);
        for &k in axles {
            n += k;
            starts.push(n);
        }
        PerAxle { values: vec![T::default(); n], starts }
    }
    /// Vehicles.
    pub fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }
    /// Whether there are no vehicles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Vehicle i's axles, if there is a vehicle i.
    pub fn get(&self, i: usize) -> Option<&[T]> {
        (i < self.len()).then(|| &self.values[self.starts[i]..self.starts[i + 1]])
    }
    /// The first vehicle's axles.
    pub fn first(&self) -> Option<&[T]> {
        self.get(0)
    }
    /// Every vehicle's axles, front first.
    pub fn iter(&self) -> impl Iterator<Item = &[T]> + '_ {
        self.starts.windows(2).map(|w| &self.values[w[0]..w[1]])
    }
    /// Every vehicle's axles as vectors (an answer's shape).
    pub fn to_rows(&self) -> Vec<Vec<T>> {
        self.iter().map(<[T]>::to_vec).collect()
    }
}

impl<T> std::ops::Index<usize> for PerAxle<T> {
    type Output = [T];
    fn index(&self, i: usize) -> &[T] {
        &self.values[self.starts[i]..self.starts[i + 1]]
    }
}

impl<T> std::ops::IndexMut<usize> for PerAxle<T> {
    fn index_mut(&mut self, i: usize) -> &mut [T] {
        let (a, b) = (self.starts[i], self.starts[i + 1]);
        &mut self.values[a..b]
    }
}

/// What the prediction layer reads off a state: per axle, per coupler, per vehicle.
#[derive(Clone, Debug, Default)]
pub struct Observation {
    /// Adhesion-normalized creep force `|F_cr|/(μN)` per axle, vehicle by vehicle, front first.
    pub normalized_creep: PerAxle,
    /// Longitudinal creepage ξ per axle (positive while braking).
    pub creepage: PerAxle,
    /// Normal load per axle, both wheels (N).
    pub axle_load_n: PerAxle,
    /// Forward speed of each axle (m/s).
    pub axle_speed_mps: PerAxle,
    /// μ under each axle.
    pub mu: PerAxle,
    /// Dynamic-brake torque per locomotive axle (N·m); zero on wagons.
    pub dynamic_torque_nm: PerAxle,
    /// Air-brake torque per axle (N·m).
    pub air_torque_nm: PerAxle,
    /// Per vehicle, whether its axles all roll at one speed with no creepage to report (a
    /// rigid group wagon's, [`crate::engine::model::lumped::Lumped::observe_rolling`]): the
    /// recorder then takes only their peaks. False wherever a model does not say.
    pub rolling_uniformly: Vec<bool>,
    /// Coupler forces, front to back (N; negative buff, positive draft).
    pub coupler_force_n: Vec<f64>,
    /// Brake-cylinder pressure of each vehicle (kPa); empty without the pneumatic brake.
    pub cylinder_kpa: Vec<f64>,
    /// Retarding force of every brake shoe of the train at the treads (N).
    pub shoe_force_n: f64,
    /// Motor current of the first locomotive's first axle (A), DC only.
    pub motor_current_a: Option<f64>,
    /// Excitation frequency of the first locomotive's first axle (Hz), AC only.
    pub excitation_frequency_hz: Option<f64>,
    /// Front carbody displacement since the brake request (m).
    pub front_position_m: f64,
    /// Mass-weighted mean speed of every body (m/s).
    pub mean_speed_mps: f64,
    /// Mass-weighted mean acceleration (m/s²).
    pub mean_accel_mps2: f64,
    /// Kinetic energy including wheel spin (J).
    pub kinetic_energy_j: f64,
    /// Elastic energy stored in suspensions and couplers (J).
    pub elastic_energy_j: f64,
    /// Accumulated work of brakes, resistances and grade, creep and dampers (J), when the
    /// energy audit is on.
    pub work_j: Option<WorkTerms>,
    /// Closed-loop controllers, locomotive by locomotive, axle by axle.
    pub controllers: Vec<ControllerObservation>,
}

impl Observation {
    /// Zeroed storage for a consist with these axle counts per vehicle, front first.
    pub fn for_consist(axles: &[usize]) -> Self {
        let per_axle = PerAxle::zeros(axles);
        Observation {
            normalized_creep: per_axle.clone(),
            creepage: per_axle.clone(),
            axle_load_n: per_axle.clone(),
            axle_speed_mps: per_axle.clone(),
            mu: per_axle.clone(),
            dynamic_torque_nm: per_axle.clone(),
            air_torque_nm: per_axle,
            rolling_uniformly: vec![false; axles.len()],
            coupler_force_n: vec![0.0; axles.len().saturating_sub(1)],
            ..Observation::default()
        }
    }
}

/// One MRAC controller's signals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ControllerObservation {
    /// y_p: the true normalized creep force F_cr/(μN) of the controlled axle.
    pub plant_output: f64,
    /// y_p as the controller reads it (equal to `plant_output` with ideal measurement).
    pub measured_output: f64,
    /// The controller's estimate of N/S_T (1/m), when it estimates.
    pub n_over_s_t_per_m: Option<f64>,
    /// y_m: reference-model output.
    pub reference_output: f64,
    /// r: desired output u_c(v) times the application envelope.
    pub reference_input: f64,
    /// Saturated command u ∈ [0, 1].
    pub command: f64,
    /// Whether the unsaturated command is outside [0, 1].
    pub saturated: bool,
    /// Feedforward gain φ₁.
    pub phi1: f64,
    /// Feedback gain φ₂.
    pub phi2: f64,
}

/// Work done on the train since the start, by kind (J, positive when it removes energy).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WorkTerms {
    /// Dynamic and air brakes.
    pub brakes_j: f64,
    /// Rolling resistance, aerodynamic drag, grade and curves.
    pub resistance_j: f64,
    /// Creep (micro-slip) at the wheel–rail contacts.
    pub creep_j: f64,
    /// Suspension and coupler dampers.
    pub dampers_j: f64,
}

impl WorkTerms {
    /// Sum of all terms (J).
    pub fn total(&self) -> f64 {
        self.brakes_j + self.resistance_j + self.creep_j + self.dampers_j
    }
}

/// A train model the predictor can run: a system plus what it knows about its own state.
pub trait TrainModel: System {
    /// Initial state: every body at speed, wheels rolling, springs at their static preload.
    fn initial_state(&self) -> Vec<f64>;
    /// Reads the observables of a state at time t into `o`, reusing its per-axle vectors (the
    /// predictor observes every step, and allocating them per step dominated long reduced
    /// runs); the rate scratch, and the full model's controller list, are still allocated per
    /// call.
    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation);

    /// Takes an accepted step's observation `o` (made at its end) as the state of what the
    /// model holds between steps: the lock of a lumped vehicle's axles. Whether that changed
    /// (the rates at the step's end with it). Nothing by default.
    fn accept_step(&self, _o: &Observation) -> bool {
        false
    }
    /// Reads the observables of a state at time t.
    fn observe(&self, t: f64, y: &[f64], dydt: &[f64]) -> Observation {
        let mut o = Observation::default();
        self.observe_into(t, y, dydt, &mut o);
        o
    }
    /// Mass-weighted mean speed of a state (m/s) and the weights to form it from y, so the
    /// predictor can interpolate it within a step.
    fn momentum_weights(&self) -> &[(usize, f64)];
    /// Index in y of the front carbody's displacement.
    fn front_position_index(&self) -> usize;
    /// Static holding capacity of the brakes and the grade's downhill pull (N) were the train
    /// at rest where state y has it at time t (see `Environment::holding_n`).
    fn holding_n(&self, t: f64, y: &[f64]) -> (f64, f64);
    /// Axles per vehicle, front first.
    fn axle_counts(&self) -> Vec<usize>;
    /// How this model's controllers read y_p (`None` under a fixed notch): a model decides
    /// whether it carries the online estimator, so it says what was read.
    fn measurement(&self) -> Option<MeasurementKind>;
}
