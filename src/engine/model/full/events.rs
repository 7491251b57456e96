//! μ steps along the track as state events: the axle's predicted crossing of a row of a
//! `by_distance_m` table, for the integrator to land on, and the snap onto it.

use super::{xw, FullModel, XC};
use crate::engine::adhesion::{Adhesion, Table};
use crate::engine::units::kmh_to_mps;
use crate::engine::vehicle::VehicleKind;

/// How close to a μ step (m) an axle must land to be moved onto it.
const SNAP_M: f64 = 1e-6;

impl FullModel {
    /// Axles whose crossing of a μ step along the track is an event: those carrying brake
    /// force (the locomotives', and every axle once the air brake acts). An unbraked axle's
    /// creep force hardly depends on μ, so its crossings are left to the error control.
    /// Each as (its track position less its displacement (m), the column of its displacement,
    /// the column of its speed): a lumped vehicle's μ is read at its centre, one "axle".
    fn event_axles<'a>(&'a self, y: &'a [f64]) -> impl Iterator<Item = (f64, usize, usize)> + 'a {
        let air_below = self.scenario.braking.air_brake.map(|a| kmh_to_mps(a.on_below_kmh)).unwrap_or(0.0);
        let np = self.n_pos;
        self.cars.iter().flat_map(move |c| {
            let (n, lumped) = if c.lumped.is_some() { (1, true) } else { (c.nws, false) };
            (0..n).filter_map(move |q| {
                let (base, j) = if lumped { (c.x0_m, XC) } else { (c.x0_m + c.p.wheelset_offset_m(q), xw(q)) };
                let v = y[np + c.u_off + j];
                (c.p.kind == VehicleKind::Locomotive || v < air_below).then_some((base, c.p_off + j, np + c.u_off + j))
            })
        })
    }

    fn distance_table(&self) -> Option<&Table> {
        match self.env.adhesion.model() {
            Adhesion::ByDistance(t) => Some(t),
            _ => None,
        }
    }

    /// The earliest predicted crossing in (t, t + h] (see
    /// [`crate::engine::solver::System::next_state_event`]).
    pub(super) fn next_mu_step(&self, t: f64, y: &[f64], dydt: &[f64], h: f64) -> Option<f64> {
        let table = self.distance_table()?;
        let mut first: Option<f64> = None;
        for (base, xi, vi) in self.event_axles(y) {
            let (s, v) = (base + y[xi], y[vi]);
            let i = table.rows.partition_point(|r| r.0 <= s + 1e-9);
            let Some(&(b, _)) = table.rows.get(i) else { continue };
            // s + v·τ + a·τ²/2 = b − SNAP_M/2, the smaller positive root, in the stable form.
            // Aimed short of the step: the quadratic is not exact, and a step that ends past
            // b evaluates its last stage on the far side, whose jump the error estimate reads
            // as an error of hundreds of tolerances. Short of it, the snap moves the axle over.
            let a = dydt[vi];
            let gap = b - s - 0.5 * SNAP_M;
            let disc = v * v + 2.0 * a * gap;
            if disc < 0.0 || v <= 0.0 {
                continue;
            }
            let tau = 2.0 * gap / (v + disc.sqrt());
            if tau > 0.0 && tau <= h && first.is_none_or(|f| tau < f) {
                first = Some(tau);
            }
        }
        first.map(|tau| t + tau)
    }

    /// Moves axles that landed just short of a μ step onto it.
    pub(super) fn snap_to_mu_step(&self, y: &mut [f64]) {
        let Some(table) = self.distance_table() else { return };
        let mut moves = Vec::new();
        for (base, xi, _) in self.event_axles(y) {
            let s = base + y[xi];
            let i = table.rows.partition_point(|r| r.0 <= s);
            if let Some(&(b, _)) = table.rows.get(i) {
                if b - s < SNAP_M {
                    moves.push((xi, b - s + 1e-9));
                }
            }
        }
        for (idx, d) in moves {
            y[idx] += d;
        }
    }
}
