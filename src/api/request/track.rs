//! The track: gradient against position, and curves.

use super::adhesion::rows;
use super::Limits;
use crate::api::bounds;
use crate::api::error::{err, num, RequestError};
use crate::engine::track::{Curve, Track};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A curved stretch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// Start (m).
    pub from_m: f64,
    /// End (m), beyond `from_m`.
    pub to_m: f64,
    /// Radius (m).
    pub radius_m: f64,
}

/// Track profile.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Rows [position (m), gradient (‰, positive uphill)], piecewise linear; |gradient| ≤ 60.
    pub gradient_permille: Option<Vec<[f64; 2]>>,
    /// Curves.
    pub curves: Option<Vec<CurveSpec>>,
}

impl TrackSpec {
    /// The engine's track.
    pub fn into_track(self, limits: &Limits) -> Result<Track, RequestError> {
        let gradient_permille = rows(
            "track.gradient_permille",
            &self.gradient_permille.unwrap_or_default(),
            limits,
            bounds::POSITION_M,
            bounds::GRADIENT_PERMILLE,
        )?;
        let specs = self.curves.unwrap_or_default();
        if specs.len() > limits.max_table_rows {
            return Err(err("track.curves", format!("at most {} curves, got {}", limits.max_table_rows, specs.len())));
        }
        let mut curves = Vec::with_capacity(specs.len());
        for (i, c) in specs.into_iter().enumerate() {
            let f = |name: &str| format!("track.curves[{i}].{name}");
            let from_m = bounds::POSITION_M.check(&f("from_m"), c.from_m)?;
            let to_m = bounds::POSITION_M.check(&f("to_m"), c.to_m)?;
            if to_m <= from_m {
                return Err(err(f("to_m"), format!("must exceed from_m ({}), got {}", num(from_m), num(to_m))));
            }
            let radius_m = bounds::CURVE_RADIUS_M.check(&f("radius_m"), c.radius_m)?;
            curves.push(Curve { from_m, to_m, radius_m });
        }
        Ok(Track { gradient_permille, curves })
    }
}
