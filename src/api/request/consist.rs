//! Consist entries: presets (Table 4.1) and explicit vehicles with any value overridden.

use super::braking::{MotorSpec, VehicleBrakeSpec};
use super::Limits;
use crate::api::bounds;
use crate::api::error::{err, num, RequestError};
use crate::engine::text::rounded;
use crate::engine::vehicle::{VehicleKind, VehicleParams};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Vehicle presets: Table 4.1's three, and the North-American library of `docs/vehicles.md`
/// (every value and its source there). Loaded cars weigh the AAR 286,000 lb (129.73 t) gross
/// rail load; `gross_t` on a consist entry sets another.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Six-axle SD90MAC locomotive, 190.5 t carbody (196.5 t in all); AC or DC per `braking.motor`.
    LocomotiveSd90mac,
    /// Four-axle loaded freight car, 130 t carbody (135 t in all).
    WagonLoaded,
    /// Four-axle empty freight car, 27 t carbody (32 t in all).
    WagonEmpty,
    /// GE ES44AC, six-axle AC road locomotive: 188.69 t (416,000 lb), 22.30 m over couplers.
    LocomotiveEs44ac,
    /// GE ET44AC, six-axle AC road locomotive: 193.91 t (427,500 lb), 22.71 m over couplers.
    LocomotiveEt44ac,
    /// EMD SD40-2, six-axle DC road locomotive: 166.92 t (368,000 lb), 20.98 m over couplers.
    #[serde(rename = "locomotive_sd40_2")]
    LocomotiveSd40Dash2,
    /// Covered hopper at 129.73 t (286,000 lb gross rail load), 18.29 m over couplers.
    CoveredHopperLoaded,
    /// Covered hopper, empty: 28.98 t (63,900 lb light weight, a stand-in).
    CoveredHopperEmpty,
    /// Tank car at 129.73 t (286,000 lb gross rail load), 18.29 m over couplers.
    TankCarLoaded,
    /// Tank car, empty: 31.75 t (70,000 lb light weight, a stand-in).
    TankCarEmpty,
    /// Gondola at 129.73 t (286,000 lb gross rail load), 12.80 m over couplers.
    GondolaLoaded,
    /// Gondola, empty: 24.27 t (53,500 lb light weight).
    GondolaEmpty,
    /// 53 ft single-well intermodal car at 129.73 t (286,000 lb gross rail load), 21.34 m.
    WellCarLoaded,
    /// 53 ft single-well intermodal car, empty: 31.75 t (70,000 lb light weight, a stand-in).
    WellCarEmpty,
}

impl Preset {
    /// Every preset, Table 4.1's first.
    pub const ALL: [Preset; 14] = [
        Preset::LocomotiveSd90mac,
        Preset::WagonLoaded,
        Preset::WagonEmpty,
        Preset::LocomotiveEs44ac,
        Preset::LocomotiveEt44ac,
        Preset::LocomotiveSd40Dash2,
        Preset::CoveredHopperLoaded,
        Preset::CoveredHopperEmpty,
        Preset::TankCarLoaded,
        Preset::TankCarEmpty,
        Preset::GondolaLoaded,
        Preset::GondolaEmpty,
        Preset::WellCarLoaded,
        Preset::WellCarEmpty,
    ];

    /// The preset's parameters.
    pub fn params(self) -> VehicleParams {
        match self {
            Preset::LocomotiveSd90mac => VehicleParams::locomotive_sd90mac(),
            Preset::WagonLoaded => VehicleParams::wagon_loaded(),
            Preset::WagonEmpty => VehicleParams::wagon_empty(),
            Preset::LocomotiveEs44ac => VehicleParams::locomotive_es44ac(),
            Preset::LocomotiveEt44ac => VehicleParams::locomotive_et44ac(),
            Preset::LocomotiveSd40Dash2 => VehicleParams::locomotive_sd40_2(),
            Preset::CoveredHopperLoaded => VehicleParams::covered_hopper_loaded(),
            Preset::CoveredHopperEmpty => VehicleParams::covered_hopper_empty(),
            Preset::TankCarLoaded => VehicleParams::tank_car_loaded(),
            Preset::TankCarEmpty => VehicleParams::tank_car_empty(),
            Preset::GondolaLoaded => VehicleParams::gondola_loaded(),
            Preset::GondolaEmpty => VehicleParams::gondola_empty(),
            Preset::WellCarLoaded => VehicleParams::well_car_loaded(),
            Preset::WellCarEmpty => VehicleParams::well_car_empty(),
        }
    }

    /// The name on the wire.
    pub fn name(self) -> String {
        serde_json::to_value(self).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
    }

    /// A car preset's empty and loaded forms: the light weight and the gross rail load rating
    /// that bound `gross_t`. None for a locomotive.
    pub fn car_pair(self) -> Option<(Preset, Preset)> {
        use Preset::*;
        match self {
            WagonLoaded | WagonEmpty => Some((WagonEmpty, WagonLoaded)),
            CoveredHopperLoaded | CoveredHopperEmpty => Some((CoveredHopperEmpty, CoveredHopperLoaded)),
            TankCarLoaded | TankCarEmpty => Some((TankCarEmpty, TankCarLoaded)),
            GondolaLoaded | GondolaEmpty => Some((GondolaEmpty, GondolaLoaded)),
            WellCarLoaded | WellCarEmpty => Some((WellCarEmpty, WellCarLoaded)),
            LocomotiveSd90mac | LocomotiveEs44ac | LocomotiveEt44ac | LocomotiveSd40Dash2 => None,
        }
    }

    /// The traction motors of a locomotive preset, where the preset fixes them: the SD90MAC
    /// (the dissertation runs it both ways) and cars have none of their own.
    pub fn motor(self) -> Option<MotorSpec> {
        match self {
            Preset::LocomotiveEs44ac | Preset::LocomotiveEt44ac => Some(MotorSpec::Ac),
            Preset::LocomotiveSd40Dash2 => Some(MotorSpec::Dc),
            _ => None,
        }
    }

    /// The preset at `gross_t` tonnes in all, checked against its car's light weight and
    /// gross rail load rating.
    fn at_gross(self, path: &str, gross_t: f64) -> Result<VehicleParams, RequestError> {
        let field = format!("{path}.gross_t");
        let Some((empty, loaded)) = self.car_pair() else {
            return Err(err(
                field,
                format!(
                    "applies to car presets only; {} weighs its working weight (an explicit vehicle may set carbody_mass_kg)",
                    self.name()
                ),
            ));
        };
        let gross_t = bounds::GROSS_T.check(&field, gross_t)?;
        let tonnes = |kg: f64| rounded(kg / 1000.0, 2);
        let (tare_t, rating_t) = (tonnes(empty.params().total_mass_kg()), tonnes(loaded.params().total_mass_kg()));
        if !(tare_t..=rating_t).contains(&gross_t) {
            return Err(err(
                field,
                format!(
                    "must be between {} and {} t for {} (its light weight to its gross rail load rating), got {}",
                    num(tare_t),
                    num(rating_t),
                    self.name(),
                    num(gross_t)
                ),
            ));
        }
        // The brake rigging's shoe force is the car's, not the load's: keep the preset's force
        // and let the net braking ratio follow the weight it now brakes.
        let base = self.params();
        let mut v = base.clone().with_total_mass_kg(gross_t * 1000.0);
        v.brake.net_braking_ratio *= base.total_mass_kg() / v.total_mass_kg();
        Ok(v)
    }
}

super::mirror_enum! {
    /// Vehicle kind of an explicit vehicle.
    Kind => VehicleKind {
        /// Brakes dynamically on every axle.
        Locomotive,
        /// Air brake only.
        Wagon,
    }
}

/// An explicit vehicle: a kind (and optionally a preset to start from) with any Table 4.1
/// value overridden. Unset fields take the preset's value (default: `locomotive_sd90mac` for
/// locomotives, `wagon_loaded` for wagons). The bounds of every number are in the schema.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Locomotive or wagon.
    pub kind: Option<Kind>,
    /// Preset to start from.
    pub base: Option<Preset>,
    /// Carbody mass (kg).
    pub carbody_mass_kg: Option<f64>,
    /// Carbody pitch inertia (kg·m²).
    pub carbody_pitch_inertia_kgm2: Option<f64>,
    /// Axles: 2, 4, 6 or 8 (two bogies).
    pub axles: Option<u32>,
    /// Bogie mass (kg).
    pub bogie_mass_kg: Option<f64>,
    /// Bogie pitch inertia (kg·m²).
    pub bogie_pitch_inertia_kgm2: Option<f64>,
    /// Wheelset mass (kg).
    pub wheelset_mass_kg: Option<f64>,
    /// Wheelset spin inertia (kg·m²).
    pub wheelset_inertia_kgm2: Option<f64>,
    /// Wheel radius (m).
    pub wheel_radius_m: Option<f64>,
    /// Primary stiffness x per side (N/m).
    pub primary_stiffness_x_n_per_m: Option<f64>,
    /// Primary damping x per side (N·s/m).
    pub primary_damping_x_ns_per_m: Option<f64>,
    /// Primary stiffness z per side (N/m).
    pub primary_stiffness_z_n_per_m: Option<f64>,
    /// Primary damping z per side (N·s/m).
    pub primary_damping_z_ns_per_m: Option<f64>,
    /// Secondary stiffness x per side (N/m).
    pub secondary_stiffness_x_n_per_m: Option<f64>,
    /// Secondary damping x per side (N·s/m).
    pub secondary_damping_x_ns_per_m: Option<f64>,
    /// Secondary stiffness z per side (N/m).
    pub secondary_stiffness_z_n_per_m: Option<f64>,
    /// Secondary damping z per side (N·s/m).
    pub secondary_damping_z_ns_per_m: Option<f64>,
    /// l_1, carbody centre to bogie centre (m).
    pub bogie_half_spacing_m: Option<f64>,
    /// l_2, bogie centre to outer axle (m).
    pub axle_spacing_m: Option<f64>,
    /// h_1 (m).
    pub secondary_height_m: Option<f64>,
    /// h_2 (m).
    pub bogie_secondary_height_m: Option<f64>,
    /// h_3 (m).
    pub primary_height_m: Option<f64>,
    /// h_4 (m).
    pub coupler_height_m: Option<f64>,
    /// Davis C (-).
    pub drag_coefficient: Option<f64>,
    /// Frontal area (m²).
    pub frontal_area_m2: Option<f64>,
    /// Length over couplers (m); at least the span of the outer axles, 2 (l_1 + l_2).
    pub length_m: Option<f64>,
    /// Air-brake equipment: net braking ratio and shoe.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub brake: Option<VehicleBrakeSpec>,
}

/// One consist entry: `{"preset": NAME, "count": N}` (optionally `"gross_t": T`) or
/// `{"vehicle": {...}}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConsistEntry {
    /// A preset vehicle.
    pub preset: Option<Preset>,
    /// How many of the preset (default 1), at most `limits.max_vehicles` in the whole consist.
    pub count: Option<u32>,
    /// Gross mass of each vehicle of the entry (t): its whole mass, carbody, bogies and
    /// wheelsets, set through the carbody. Car presets only, from the car's light weight (its
    /// `_empty` preset) to its gross rail load rating (its `_loaded` preset: 129.73 t for the
    /// 286,000 lb cars, 135 t for `wagon_*`); the loaded or empty preset keeps its own inertia
    /// and its brake rigging, so its shoe force: the net braking ratio becomes the preset's
    /// times its mass over `gross_t` (a loaded hopper at 100 t brakes at 0.065 × 129.73 / 100 =
    /// 0.084). A `brake.net_braking_ratio` on the entry is taken as given, at `gross_t`.
    /// Default: the preset's own mass.
    pub gross_t: Option<f64>,
    /// An explicit vehicle.
    pub vehicle: Option<VehicleSpec>,
    /// Air-brake equipment of the preset's vehicles: net braking ratio and shoe.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub brake: Option<VehicleBrakeSpec>,
}

macro_rules! override_fields {
    ($v:ident, $spec:ident, $path:expr, $( $name:ident ),* $(,)?) => {
        $( if let Some(x) = $spec.$name {
            let name = stringify!($name);
            $v.$name = bounds::vehicle(name).check(&format!("{}.{}", $path, name), x)?;
        } )*
    };
}

impl VehicleSpec {
    /// The vehicle's parameters, each override checked against [`bounds::VEHICLE`].
    pub fn into_params(self, path: &str) -> Result<VehicleParams, RequestError> {
        let kind = self.kind.or(self.base.map(|b| match b.params().kind {
            VehicleKind::Locomotive => Kind::Locomotive,
            VehicleKind::Wagon => Kind::Wagon,
        }));
        let kind = kind.ok_or_else(|| err(format!("{path}.kind"), "required: \"locomotive\" or \"wagon\""))?;
        let base = self.base.unwrap_or(match kind {
            Kind::Locomotive => Preset::LocomotiveSd90mac,
            Kind::Wagon => Preset::WagonLoaded,
        });
        let mut v = base.params();
        v.kind = kind.into();
        if let Some(a) = self.axles {
            if !matches!(a, 2 | 4 | 6 | 8) {
                return Err(err(format!("{path}.axles"), format!("must be 2, 4, 6 or 8 (two bogies), got {a}")));
            }
            v.axles_per_bogie = a as usize / 2;
        }
        let s = &self;
        override_fields!(
            v,
            s,
            path,
            carbody_mass_kg,
            carbody_pitch_inertia_kgm2,
            bogie_mass_kg,
            bogie_pitch_inertia_kgm2,
            wheelset_mass_kg,
            wheelset_inertia_kgm2,
            wheel_radius_m,
            primary_stiffness_x_n_per_m,
            primary_damping_x_ns_per_m,
            primary_stiffness_z_n_per_m,
            primary_damping_z_ns_per_m,
            secondary_stiffness_x_n_per_m,
            secondary_damping_x_ns_per_m,
            secondary_stiffness_z_n_per_m,
            secondary_damping_z_ns_per_m,
            bogie_half_spacing_m,
            axle_spacing_m,
            secondary_height_m,
            bogie_secondary_height_m,
            primary_height_m,
            coupler_height_m,
            drag_coefficient,
            frontal_area_m2,
            length_m,
        );
        if let Some(b) = &self.brake {
            v.brake = b.apply(v.brake, &format!("{path}.brake"))?;
        }
        let span = 2.0 * (v.bogie_half_spacing_m + v.axle_spacing_m);
        if v.length_m < span {
            return Err(err(
                format!("{path}.length_m"),
                format!("must cover the outer axles, at least {} m, got {}", num(span), num(v.length_m)),
            ));
        }
        Ok(v)
    }
}

/// The consist, front first, within the configured limits.
pub fn vehicles(consist: Vec<ConsistEntry>, limits: &Limits) -> Result<Vec<VehicleParams>, RequestError> {
    if consist.is_empty() {
        return Err(err("consist", "must list at least one vehicle"));
    }
    let mut vehicles = Vec::new();
    for (i, e) in consist.into_iter().enumerate() {
        let path = format!("consist[{i}]");
        match (e.preset, e.vehicle) {
            (Some(p), None) => {
                let count = e.count.unwrap_or(1);
                if count == 0 || count as usize > limits.max_vehicles {
                    return Err(err(
                        format!("{path}.count"),
                        format!("must be between 1 and {}, got {count}", limits.max_vehicles),
                    ));
                }
                if vehicles.len() + count as usize > limits.max_vehicles {
                    return Err(err(
                        format!("{path}.count"),
                        format!(
                            "the consist may hold at most {} vehicles; {} before this entry leave room for {}",
                            limits.max_vehicles,
                            vehicles.len(),
                            limits.max_vehicles - vehicles.len()
                        ),
                    ));
                }
                let mut params = match e.gross_t {
                    Some(t) => p.at_gross(&path, t)?,
                    None => p.params(),
                };
                if let Some(b) = &e.brake {
                    params.brake = b.apply(params.brake, &format!("{path}.brake"))?;
                }
                vehicles.extend(std::iter::repeat_n(params, count as usize));
            }
            (None, Some(v)) => {
                if e.brake.is_some() {
                    return Err(err(
                        format!("{path}.brake"),
                        "applies to presets; give an explicit vehicle's inside it",
                    ));
                }
                if e.count.is_some() {
                    return Err(err(format!("{path}.count"), "applies to presets only"));
                }
                if e.gross_t.is_some() {
                    return Err(err(format!("{path}.gross_t"), "applies to presets only (set carbody_mass_kg)"));
                }
                if vehicles.len() + 1 > limits.max_vehicles {
                    return Err(err(path, format!("the consist may hold at most {} vehicles", limits.max_vehicles)));
                }
                vehicles.push(v.into_params(&format!("{path}.vehicle"))?);
            }
            (Some(_), Some(_)) => return Err(err(path, "give either \"preset\" or \"vehicle\", not both")),
            (None, None) => return Err(err(path, "needs \"preset\" or \"vehicle\"")),
        }
    }
    let locomotives = vehicles.iter().filter(|v| v.kind == VehicleKind::Locomotive).count();
    if locomotives == 0 {
        return Err(err("consist", "needs at least one locomotive: only locomotives brake dynamically"));
    }
    if locomotives > limits.max_locomotives {
        return Err(err("consist", format!("at most {} locomotives, got {locomotives}", limits.max_locomotives)));
    }
    Ok(vehicles)
}

/// The traction motors the consist's locomotive presets fix (an explicit vehicle counts as its
/// `base`), for `braking.motor` when the request leaves it out: None if no preset fixes them,
/// an error if AC and DC presets are mixed, since the motor model is train-wide.
pub fn preset_motor(consist: &[ConsistEntry]) -> Result<Option<MotorSpec>, RequestError> {
    let label = |m: MotorSpec| if m == MotorSpec::Ac { "AC" } else { "DC" };
    let mut found: Option<(MotorSpec, Preset)> = None;
    let presets = consist.iter().filter_map(|e| e.preset.or(e.vehicle.as_ref().and_then(|v| v.base)));
    for p in presets {
        let Some(m) = p.motor() else { continue };
        match found {
            Some((m0, p0)) if m0 != m => {
                return Err(err(
                    "braking.motor",
                    format!(
                    "required: the consist mixes {} ({}) and {} ({}) locomotives, and one motor model brakes them all",
                    p0.name(),
                    label(m0),
                    p.name(),
                    label(m)
                ),
                ))
            }
            Some(_) => {}
            None => found = Some((m, p)),
        }
    }
    Ok(found.map(|(m, _)| m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_override_has_a_bound() {
        // The schema lists each VehicleSpec number; each must have its bound in the table.
        let spec = serde_json::to_value(VehicleSpec::default()).unwrap();
        for (name, _) in spec.as_object().unwrap() {
            if name == "kind" || name == "base" || name == "axles" || name == "brake" {
                continue;
            }
            assert!(bounds::VEHICLE.iter().any(|(n, _)| n == name), "{name} has no bound");
        }
    }

    #[test]
    fn presets_cover_their_outer_axles() {
        for p in Preset::ALL {
            let spec = VehicleSpec { base: Some(p), ..Default::default() };
            assert!(spec.into_params("v").is_ok(), "{p:?} as an explicit vehicle");
        }
    }

    #[test]
    fn every_preset_is_listed_once_and_named_in_snake_case() {
        let names: Vec<String> = Preset::ALL.iter().map(|p| p.name()).collect();
        for (i, n) in names.iter().enumerate() {
            assert!(
                !n.is_empty() && n.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'),
                "{n}"
            );
            assert!(!names[..i].contains(n), "{n} twice");
        }
        assert!(names.contains(&"locomotive_sd40_2".to_string()));
    }

    #[test]
    fn every_car_range_lies_inside_the_schema_bound() {
        for p in Preset::ALL {
            if let Some((e, l)) = p.car_pair() {
                let (tare, rating) = (e.params().total_mass_kg() / 1000.0, l.params().total_mass_kg() / 1000.0);
                assert!(bounds::GROSS_T.min <= tare && rating <= bounds::GROSS_T.max, "{p:?}: {tare}..{rating}");
                assert!(tare < rating);
                // The rounded ends are themselves accepted, so an example may quote them.
                assert!(p.at_gross("c", (tare * 100.0).round() / 100.0).is_ok(), "{p:?}");
                assert!(p.at_gross("c", (rating * 100.0).round() / 100.0).is_ok(), "{p:?}");
            }
        }
    }

    #[test]
    fn gross_t_sets_the_total_and_keeps_the_shoe_force() {
        let v = Preset::CoveredHopperLoaded.at_gross("consist[1]", 100.0).unwrap();
        assert!((v.total_mass_kg() - 100_000.0).abs() < 1e-6);
        let base = Preset::CoveredHopperLoaded.params();
        let shoe_n = |v: &VehicleParams| v.brake.shoe_force_n(v.total_mass_kg(), 345.0);
        assert!((shoe_n(&v) / shoe_n(&base) - 1.0).abs() < 1e-12, "the rigging's force stays");
        assert_eq!(VehicleParams { carbody_mass_kg: base.carbody_mass_kg, brake: base.brake, ..v }, base);
        let e = Preset::CoveredHopperLoaded.at_gross("consist[1]", 130.0).unwrap_err();
        assert_eq!(e.field, "consist[1].gross_t");
        assert!(e.message.contains("28.98 and 129.73"), "{e}");
        let e = Preset::LocomotiveEs44ac.at_gross("consist[0]", 190.0).unwrap_err();
        assert!(e.message.contains("car presets only"), "{e}");
    }

    #[test]
    fn motor_follows_the_locomotive_presets() {
        let entry = |p| ConsistEntry { preset: Some(p), ..Default::default() };
        let m = |c: &[ConsistEntry]| preset_motor(c);
        assert_eq!(m(&[entry(Preset::LocomotiveSd90mac), entry(Preset::WagonLoaded)]), Ok(None));
        assert_eq!(m(&[entry(Preset::LocomotiveSd40Dash2), entry(Preset::GondolaLoaded)]), Ok(Some(MotorSpec::Dc)));
        assert_eq!(m(&[entry(Preset::LocomotiveEs44ac), entry(Preset::LocomotiveEt44ac)]), Ok(Some(MotorSpec::Ac)));
        let e = m(&[entry(Preset::LocomotiveEs44ac), entry(Preset::LocomotiveSd40Dash2)]).unwrap_err();
        assert_eq!(e.field, "braking.motor");
    }
}
