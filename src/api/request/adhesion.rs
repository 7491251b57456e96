//! The adhesion estimate: a constant, a table against time, position or speed, or the
//! Curtius–Kniffler curve.

use super::Limits;
use crate::api::bounds::{self, Bound};
use crate::api::error::{err, num, RequestError};
use crate::engine::adhesion::{Adhesion, Interpolation, Table};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

super::mirror_enum! {
    /// Table interpolation.
    InterpolationSpec => Interpolation {
        /// Linear between rows.
        Linear,
        /// Each row holds until the next.
        Step,
    }
}

/// Curtius–Kniffler parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CurtiusKnifflerSpec {
    /// Rail-condition factor (-).
    pub factor: f64,
}

/// Adhesion μ: exactly one of the forms; tables take `interpolation` (default linear).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AdhesionSpec {
    /// Constant μ (below 0.01 no rail is braked on).
    pub constant: Option<f64>,
    /// Rows [t (s), μ].
    pub by_time_s: Option<Vec<[f64; 2]>>,
    /// Rows [position (m), μ].
    pub by_distance_m: Option<Vec<[f64; 2]>>,
    /// Rows [speed (km/h), μ].
    pub by_speed_kmh: Option<Vec<[f64; 2]>>,
    /// The Curtius–Kniffler curve.
    pub curtius_kniffler: Option<CurtiusKnifflerSpec>,
    /// Table interpolation.
    pub interpolation: Option<InterpolationSpec>,
}

/// Rows `[x, y]` with x strictly increasing, each column within its bound.
pub fn rows(
    field: &str,
    rows: &[[f64; 2]],
    limits: &Limits,
    x: Bound,
    y: Bound,
) -> Result<Vec<(f64, f64)>, RequestError> {
    if rows.len() > limits.max_table_rows {
        return Err(err(field, format!("at most {} rows, got {}", limits.max_table_rows, rows.len())));
    }
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let xi = x.check(&format!("{field}[{i}][0]"), r[0])?;
        let yi = y.check(&format!("{field}[{i}][1]"), r[1])?;
        if let Some(&(px, _)) = out.last() {
            if xi <= px {
                return Err(err(
                    format!("{field}[{i}][0]"),
                    format!("must be strictly increasing, {} follows {}", num(xi), num(px)),
                ));
            }
        }
        out.push((xi, yi));
    }
    Ok(out)
}

fn table(
    field: &str,
    r: &[[f64; 2]],
    interpolation: Interpolation,
    limits: &Limits,
    x: Bound,
) -> Result<Table, RequestError> {
    if r.is_empty() {
        return Err(err(field, "needs at least one row"));
    }
    Ok(Table { rows: rows(field, r, limits, x, bounds::MU)?, interpolation })
}

impl AdhesionSpec {
    /// The engine's adhesion model.
    pub fn into_adhesion(self, limits: &Limits) -> Result<Adhesion, RequestError> {
        let forms = [
            self.constant.is_some(),
            self.by_time_s.is_some(),
            self.by_distance_m.is_some(),
            self.by_speed_kmh.is_some(),
            self.curtius_kniffler.is_some(),
        ];
        if forms.iter().filter(|&&f| f).count() != 1 {
            return Err(err(
                "adhesion",
                "give exactly one of constant, by_time_s, by_distance_m, by_speed_kmh, curtius_kniffler",
            ));
        }
        if self.interpolation.is_some() && (self.constant.is_some() || self.curtius_kniffler.is_some()) {
            return Err(err("adhesion.interpolation", "applies to tables only"));
        }
        let interp = self.interpolation.map(Interpolation::from).unwrap_or(Interpolation::Linear);
        Ok(if let Some(mu) = self.constant {
            Adhesion::Constant(bounds::MU.check("adhesion.constant", mu)?)
        } else if let Some(r) = &self.by_time_s {
            Adhesion::ByTime(table("adhesion.by_time_s", r, interp, limits, bounds::TABLE_TIME_S)?)
        } else if let Some(r) = &self.by_distance_m {
            Adhesion::ByDistance(table("adhesion.by_distance_m", r, interp, limits, bounds::POSITION_M)?)
        } else if let Some(r) = &self.by_speed_kmh {
            Adhesion::BySpeed(table("adhesion.by_speed_kmh", r, interp, limits, bounds::TABLE_SPEED_KMH)?)
        } else {
            let f = self.curtius_kniffler.map(|c| c.factor).unwrap_or(1.0);
            Adhesion::CurtiusKniffler {
                factor: bounds::CURTIUS_KNIFFLER_FACTOR.check("adhesion.curtius_kniffler.factor", f)?,
            }
        })
    }
}
