//! The N/S_T calibration of chapter 5.3.2: curves for μ = 0.1, 0.2 and 0.4 agree.

use ptc_brake::study::calibrate::{ramp_test, spread, MUS};

#[test]
fn calibration_curves_agree_across_adhesion() {
    let curves: Vec<_> = MUS.iter().map(|&mu| ramp_test(mu, 190_500.0).expect("ramp runs")).collect();
    for (mu, c) in MUS.iter().zip(&curves) {
        assert!(c.len() > 100, "μ {mu}: {} points", c.len());
        let last = c.last().unwrap();
        assert!(last.normalized_creep > 0.95, "μ {mu}: the ramp reaches the slip, last f {}", last.normalized_creep);
    }
    let refs: Vec<&[_]> = curves.iter().map(|c| c.as_slice()).collect();
    let s = spread(&refs);
    println!("spread of F_cr/(μN) at equal N/S_T over μ = 0.1, 0.2, 0.4: {s:.4}");
    // Quasi-statically the curve is exactly μ-independent (f and f' are functions of τ alone);
    // what remains comes from the ramp's dynamics: the wheel's inertia torque I·ω̇ in τ and
    // the weight transfer that changes N during the ramp. Measured 0.043 at the steepest part.
    assert!(s < 0.06, "spread {s}");
}

#[test]
fn the_engines_table_is_what_the_procedure_writes() {
    // The controller's estimated measurement reads y_p through
    // src/engine/control/calibration_table.csv; regenerate it with
    // `ptc-brake study calibrate --out DIR` and copy DIR/calibration_table.csv there.
    use ptc_brake::engine::control::calibration::{CalibrationCurve, TABLE_CSV};
    let fresh = CalibrationCurve::parse(&ptc_brake::study::calibrate::engine_table().expect("ramps run")).unwrap();
    let shipped = CalibrationCurve::parse(TABLE_CSV).unwrap();
    let (a, b): (Vec<_>, Vec<_>) = (fresh.rows().collect(), shipped.rows().collect());
    assert_eq!(a.len(), b.len(), "row count");
    for (f, s) in a.iter().zip(&b) {
        // The CSV keeps 7 significant digits of N/S_T.
        assert!((f.0 - s.0).abs() <= 1e-6 * s.0 && f.1 == s.1, "fresh {f:?}, shipped {s:?}");
    }
}
