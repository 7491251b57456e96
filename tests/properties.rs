//! Properties over random scenarios: more speed or more mass never stops shorter; more
//! adhesion never stops longer, nor a higher notch unless it locks a wheel; falling friction
//! never stops shorter than the dissertation's saturating contact. 0.01 % slack for integration noise at the
//! default rtol of 1e-6 (the tolerance test shows distance moves below that). The same for the
//! default control, per-axle MRAC reading y_p through the calibration table, on DC and AC.

mod common;
use common::*;
use proptest::prelude::*;
use ptc_brake::api::PredictRequest;
use ptc_brake::engine::brakes::MotorKind;
use ptc_brake::engine::contact::{FallingFriction, FrictionLaw};
use ptc_brake::engine::control::MracParams;
use ptc_brake::engine::scenario::Control;
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::Scenario;

const NOISE: f64 = 1e-4;

/// More adhesion means less creepage at the same creep force, so a faster motor; above 60 km/h
/// the DC current limit falls as 1/v_motor, and a fixed notch then gives slightly less torque.
/// Creepage is below 0.3 % in service, so the effect on distance stays below 0.1 %.
const MOTOR_SPEED_EFFECT: f64 = 1e-3;

/// One SD90MAC and `wagons` loaded wagons of the given carbody mass (common.rs's `train` with
/// the wagon's mass a property's variable).
fn train_of_mass(wagons: usize, wagon_mass_kg: f64) -> Vec<VehicleParams> {
    let mut v = vec![VehicleParams::locomotive_sd90mac()];
    let w = VehicleParams { carbody_mass_kg: wagon_mass_kg, ..VehicleParams::wagon_loaded() };
    v.extend(std::iter::repeat_n(w, wagons));
    v
}

/// The default control (per-axle MRAC, calibrated measurement) on `wagons` loaded wagons of
/// the given mass; AC without the air brake, as in chapter 5.
fn mrac(wagons: usize, wagon_mass_kg: f64, v: f64, mu: f64, ac: bool) -> Scenario {
    let mut s = Scenario::seed_notch(train_of_mass(wagons, wagon_mass_kg), v, mu, 1);
    s.braking.control = Control::Mrac(MracParams::default());
    if ac {
        s.braking.motor = MotorKind::Ac;
        s.braking.air_brake = None;
    }
    s
}

/// An SD40-2 (DC, so the seed's DC setup: notch and the low-speed air brake) and `cars` cars of
/// a library preset at `gross_t`, through the request, as a client sends it.
fn by_tonnage(preset: &str, cars: u32, gross_t: f64, notch: u8) -> Scenario {
    let body = serde_json::json!({
        "consist": [{"preset": "locomotive_sd40_2"}, {"preset": preset, "count": cars, "gross_t": gross_t}],
        "initial_speed_kmh": 54, "adhesion": {"constant": 0.3}, "braking": {"control": {"notch": notch}}});
    let r: PredictRequest = serde_json::from_value(body).expect("request parses");
    r.into_scenario().expect("request validates")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn heavier_gross_t_never_stops_shorter(
        preset in prop::sample::select(vec!["covered_hopper_loaded", "tank_car_empty", "gondola_loaded", "well_car_loaded"]),
        cars in 1u32..4, share in 0.0f64..1.0, dshare in 0.02f64..0.5, notch in 1u8..=3,
    ) {
        // Both masses inside every 286k car's range, 31.8 t to 129.7 t.
        let g = |s: f64| 31.8 + (129.7 - 31.8) * s.min(1.0);
        let a = distance(&by_tonnage(preset, cars, g(share), notch));
        let b = distance(&by_tonnage(preset, cars, g(share + dshare), notch));
        prop_assert!(b >= a * (1.0 - NOISE), "{preset} at {} t: {a} m, at {} t: {b} m", g(share), g(share + dshare));
    }

    #[test]
    fn faster_never_stops_shorter(wagons in 1usize..4, v in 30.0f64..100.0, dv in 1.0f64..20.0, mu in 0.25f64..0.5, notch in 1u8..=3) {
        let a = distance(&Scenario::seed_notch(train_of_mass(wagons, 130_000.0), v, mu, notch));
        let b = distance(&Scenario::seed_notch(train_of_mass(wagons, 130_000.0), v + dv, mu, notch));
        prop_assert!(b >= a * (1.0 - NOISE), "{v} km/h: {a} m, {} km/h: {b} m", v + dv);
    }

    #[test]
    fn heavier_never_stops_shorter(wagons in 1usize..4, m in 30_000.0f64..120_000.0, dm in 1_000.0f64..40_000.0, notch in 1u8..=3) {
        let a = distance(&Scenario::seed_notch(train_of_mass(wagons, m), 54.0, 0.4, notch));
        let b = distance(&Scenario::seed_notch(train_of_mass(wagons, m + dm), 54.0, 0.4, notch));
        prop_assert!(b >= a * (1.0 - NOISE), "{m} kg: {a} m, {} kg: {b} m", m + dm);
    }

    #[test]
    fn more_adhesion_never_stops_longer(v in 30.0f64..90.0, mu in 0.12f64..0.4, dmu in 0.01f64..0.2, notch in 1u8..=3) {
        let a = distance(&Scenario::seed_notch(train_of_mass(2, 130_000.0), v, mu, notch));
        let b = distance(&Scenario::seed_notch(train_of_mass(2, 130_000.0), v, mu + dmu, notch));
        prop_assert!(b <= a * (1.0 + MOTOR_SPEED_EFFECT), "μ {mu}: {a} m, μ {}: {b} m", mu + dmu);
    }

    #[test]
    fn higher_notch_never_stops_longer_unless_it_slides(v in 30.0f64..90.0, mu in 0.15f64..0.5, notch in 1u8..3) {
        // A wheel the higher notch locks brakes with a locked wheel's friction, μ(V) < μ
        // (falling friction): that stop may be the longer one, and only that one.
        let a = distance(&Scenario::seed_notch(train_of_mass(2, 130_000.0), v, mu, notch));
        let p = run(&Scenario::seed_notch(train_of_mass(2, 130_000.0), v, mu, notch + 1));
        let b = p.stopping_distance_m.expect("stops");
        prop_assert!(b <= a * (1.0 + NOISE) || p.wheel_lockup, "notch {notch}: {a} m, notch {}: {b} m without a slide", notch + 1);
    }

    #[test]
    fn falling_friction_never_stops_shorter(v in 30.0f64..90.0, mu in 0.08f64..0.4, notch in 1u8..=3, kinetic in 0.1f64..1.0) {
        // Less friction left to a sliding wheel never shortens a stop; where no wheel slides
        // the two laws part by what μ(w) takes at the rolling wheels' mm/s of slip.
        let mut s = Scenario::seed_notch(train_of_mass(2, 130_000.0), v, mu, notch);
        s.model.friction = FrictionLaw::Constant;
        let a = distance(&s);
        s.model.friction = FrictionLaw::Falling(FallingFriction { kinetic_ratio: kinetic, ..FallingFriction::default() });
        let b = distance(&s);
        prop_assert!(b >= a * (1.0 - NOISE), "μ {mu}, notch {notch}, A {kinetic}: constant {a} m, falling {b} m");
    }

    #[test]
    fn mrac_faster_never_stops_shorter(wagons in 1usize..4, v in 30.0f64..100.0, dv in 1.0f64..20.0, mu in 0.1f64..0.4, ac in any::<bool>()) {
        let a = distance(&mrac(wagons, 130_000.0, v, mu, ac));
        let b = distance(&mrac(wagons, 130_000.0, v + dv, mu, ac));
        prop_assert!(b >= a * (1.0 - NOISE), "{v} km/h: {a} m, {} km/h: {b} m", v + dv);
    }

    #[test]
    fn mrac_heavier_never_stops_shorter(wagons in 1usize..4, m in 30_000.0f64..120_000.0, dm in 1_000.0f64..40_000.0, mu in 0.1f64..0.4, ac in any::<bool>()) {
        let a = distance(&mrac(wagons, m, 54.0, mu, ac));
        let b = distance(&mrac(wagons, m + dm, 54.0, mu, ac));
        prop_assert!(b >= a * (1.0 - NOISE), "{m} kg: {a} m, {} kg: {b} m", m + dm);
    }

    #[test]
    fn mrac_more_adhesion_never_stops_longer(v in 30.0f64..90.0, mu in 0.08f64..0.35, dmu in 0.01f64..0.15, ac in any::<bool>()) {
        let a = distance(&mrac(2, 130_000.0, v, mu, ac));
        let b = distance(&mrac(2, 130_000.0, v, mu + dmu, ac));
        prop_assert!(b <= a * (1.0 + NOISE), "μ {mu}: {a} m, μ {}: {b} m", mu + dmu);
    }
}
