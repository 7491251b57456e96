//! Train resistance (ch. 2.3.4–2.3.6, 4.2.1; physics.md §4).
//!
//! Both forms split the Davis formula into a per-wheelset rolling part `a·W_ws + b + c·W_ws·v`
//! and a per-carbody aerodynamic part `D·v²`.

/// Which Davis formula to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ResistanceForm {
    /// Correct SI form of the AREMA (Canadian National) formula:
    /// `R [N/t] = 7.354 + 80.06·n/W + 0.329·v + 0.02396·C·A·v²/W` (W t, v m/s, A m²).
    Arema,
    /// The dissertation's form (eq 4.3, 4.5), about 9.81 times too small (its coefficients
    /// are kgf/tonne); kept so the seed's cases can be reproduced.
    Seed,
}

/// Rolling resistance of one wheelset, `a·W_ws + b + c·W_ws·v` (N), W_ws in tonnes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollingResistance {
    /// Constant part per tonne on the wheelset, a (N/t).
    pub per_tonne_n: f64,
    /// Constant part per axle, b (N).
    pub per_axle_n: f64,
    /// Speed-proportional part per tonne, c (N·s/(m·t)).
    pub per_tonne_speed_ns_per_m: f64,
}

impl ResistanceForm {
    /// The rolling coefficients of this form.
    pub fn rolling(self) -> RollingResistance {
        match self {
            ResistanceForm::Arema => {
                RollingResistance { per_tonne_n: 7.354, per_axle_n: 80.06, per_tonne_speed_ns_per_m: 0.329 }
            }
            ResistanceForm::Seed => {
                RollingResistance { per_tonne_n: 0.75, per_axle_n: 9.02, per_tonne_speed_ns_per_m: 0.0305 }
            }
        }
    }

    /// Aerodynamic coefficient D of `F_drag = D·v²` for a vehicle with Davis C and area A (m²)
    /// (N·s²/m²). AREMA: 0.02396·C·A. Seed (eq 4.5, A in m²): 2.22·C·A/1000.
    pub fn drag_coefficient_ns2_per_m2(self, c: f64, area_m2: f64) -> f64 {
        match self {
            ResistanceForm::Arema => 0.02396 * c * area_m2,
            ResistanceForm::Seed => 2.22e-3 * c * area_m2,
        }
    }
}

impl RollingResistance {
    /// Force opposing motion on a wheelset carrying `tonnes` at speed `v` (N), and dF/dv.
    /// The constant part acts as Coulomb friction, smoothed over `eps_mps` so it is
    /// differentiable through standstill.
    pub fn force(&self, tonnes: f64, v: f64, eps_mps: f64) -> (f64, f64) {
        self.force_at_tanh(tonnes, v, eps_mps, (v / eps_mps).tanh())
    }

    /// [`Self::force`] given `th` = tanh(v/eps_mps), for a caller that smooths other forces
    /// through standstill at the same speed.
    pub fn force_at_tanh(&self, tonnes: f64, v: f64, eps_mps: f64, th: f64) -> (f64, f64) {
        let coulomb = self.per_tonne_n * tonnes + self.per_axle_n;
        let c = self.per_tonne_speed_ns_per_m * tonnes;
        (coulomb * th + c * v, coulomb * (1.0 - th * th) / eps_mps + c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arema_form_is_the_lb_per_ton_formula_in_si() {
        // AREMA lb/ton: 1.5 + 18 n/W + 0.03 V + C A V²/(10000 W), W short tons, V mph, A ft².
        let (w_t, n, v, c, a_m2) = (100.0_f64, 4.0, 20.0_f64, 4.9, 13.0);
        let w_ton = w_t / 0.907_184_74;
        let v_mph = v / 0.44704;
        let a_ft2 = a_m2 / 0.092_903_04;
        let lb = w_ton * (1.5 + 18.0 * n / w_ton + 0.03 * v_mph + c * a_ft2 * v_mph * v_mph / (10000.0 * w_ton));
        let si_n = lb * 4.448_221_6;
        let r = ResistanceForm::Arema.rolling();
        let per_axle_t = w_t / n;
        let (roll, _) = r.force(per_axle_t, v, 1e-9);
        let total = n * roll + ResistanceForm::Arema.drag_coefficient_ns2_per_m2(c, a_m2) * v * v;
        assert!((total - si_n).abs() / si_n < 2e-3, "{total} vs {si_n}");
    }

    #[test]
    fn seed_is_about_a_tenth() {
        let a = ResistanceForm::Arema.rolling().force(30.0, 10.0, 1e-6).0;
        let s = ResistanceForm::Seed.rolling().force(30.0, 10.0, 1e-6).0;
        assert!((a / s - 9.81).abs() < 0.5, "{}", a / s);
    }
}
