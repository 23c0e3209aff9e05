//! The generated planar pendulum against the exact period, the small-angle period and the rod
//! tension; the generated knife edge against its closed-form solution.

use crate::common::{evaluate_reaction, model, set_param, simulate};
use mechgen_models::knife_edge;
use mechgen_runtime::nalgebra::Vector2;
use mechgen_runtime::{Control, SimOptions};

/// Complete elliptic integral of the first kind `K(k)` by the arithmetic–geometric mean.
fn ellip_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    // Converges quadratically; a fixed count avoids waiting on a last-ulp oscillation.
    for _ in 0..40 {
        (a, b) = ((a + b) / 2.0, (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

/// The period from successive upward zero crossings of `x`, located on 1e-4-spaced dense samples
/// by linear interpolation refined with the neighbouring samples' cubic through four points.
fn period(theta0: f64) -> f64 {
    let mut model = model("pendulum");
    set_param(&mut *model, "theta0", theta0);
    let (l, g) = (1.0f64, 9.81f64);
    let t_exact = 4.0 * (l / g).sqrt() * ellip_k((theta0 / 2.0).sin());
    let opts = SimOptions {
        t_end: 2.2 * t_exact,
        rtol: 1e-12,
        atol: 1e-12,
        sample: Some(1e-4),
        ..Default::default()
    };
    let mut xs: Vec<(f64, f64)> = Vec::new();
    simulate(&*model, &opts, |t, _, q, _| {
        xs.push((t, q[0]));
        Control::Continue
    })
    .unwrap();
    // Crossings of x = 0 from above (released at x > 0).
    let mut crossings = Vec::new();
    for w in xs.windows(4) {
        let (p0, p1, p2, p3) = (w[0], w[1], w[2], w[3]);
        if p1.1 > 0.0 && p2.1 <= 0.0 {
            // Cubic Lagrange interpolation through four samples, root by Newton from the secant.
            let pts = [p0, p1, p2, p3];
            let f = |t: f64| {
                pts.iter()
                    .enumerate()
                    .map(|(i, &(ti, xi))| {
                        xi * pts
                            .iter()
                            .enumerate()
                            .filter(|&(j, _)| j != i)
                            .map(|(_, &(tj, _))| (t - tj) / (ti - tj))
                            .product::<f64>()
                    })
                    .sum::<f64>()
            };
            let mut t = p1.0 + p1.1 / (p1.1 - p2.1) * (p2.0 - p1.0);
            for _ in 0..20 {
                let h = 1e-7;
                t -= f(t) / ((f(t + h) - f(t - h)) / (2.0 * h));
            }
            crossings.push(t);
        }
    }
    assert!(crossings.len() >= 2, "{crossings:?}");
    let measured = crossings[1] - crossings[0];
    let err = (measured - t_exact).abs() / t_exact;
    println!(
        "θ0 = {theta0}: period {measured:.12} s, exact {t_exact:.12} s, relative error {err:e}"
    );
    assert!(err < 1e-8, "θ0 = {theta0}: period {measured} vs exact {t_exact}");
    measured
}

#[test]
fn period_matches_elliptic_integral_and_small_angle_limit() {
    period(std::f64::consts::FRAC_PI_2);
    period(2.5);
    // Small angle: T → 2π sqrt(l/g) (1 + θ0²/16 + …).
    let theta0 = 0.01;
    let t = period(theta0);
    let t0 = 2.0 * std::f64::consts::PI * (1.0f64 / 9.81).sqrt();
    assert!((t / t0 - 1.0 - theta0 * theta0 / 16.0).abs() < 1e-8, "{t} vs small-angle {t0}");
}

/// The rod force `A'λ` equals `−(m v²/l + m g cos θ) r̂` (toward the pivot) along the motion.
#[test]
fn rod_tension_matches_analytic_value() {
    let mut model = model("pendulum");
    set_param(&mut *model, "m", 1.7);
    set_param(&mut *model, "l", 0.8);
    let opts = SimOptions {
        t_end: 3.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.05),
        ..Default::default()
    };
    let mut states = Vec::new();
    simulate(&*model, &opts, |t, _, q, u| {
        // As vectors, for the norms below.
        states.push((t, Vector2::from_column_slice(q), Vector2::from_column_slice(u)));
        Control::Continue
    })
    .unwrap();
    let (m, l, g) = (1.7, 0.8, 9.81);
    for (t, q, u) in &states {
        let rep = evaluate_reaction(&*model, 0, *t, q.as_slice(), u.as_slice()).unwrap();
        let r = q.norm();
        let cos_theta = -q[1] / r;
        let tension = m * u.norm_squared() / l + m * g * cos_theta;
        for i in 0..2 {
            let expected = -tension * q[i] / r;
            assert!(
                (rep.reaction[i] - expected).abs() < 1e-9 * m * g,
                "t = {t}: A'λ[{i}] = {} vs {expected}",
                rep.reaction[i]
            );
        }
    }
    // Released from the horizontal at rest: tension 3 m g at the bottom.
    let bottom = states.iter().min_by(|a, b| a.1[1].partial_cmp(&b.1[1]).unwrap()).unwrap();
    let rep =
        evaluate_reaction(&*model, 0, bottom.0, bottom.1.as_slice(), bottom.2.as_slice()).unwrap();
    assert!(
        (rep.reaction.norm() / (3.0 * m * g) - 1.0).abs() < 1e-3,
        "{}",
        rep.reaction.norm() / (m * g)
    );
}

/// Knife edge on an inclined plane (nonholonomic): x, y follow the closed form, the turning rate
/// stays constant, the blade never slips sideways, and energy is conserved.
#[test]
fn knife_edge_follows_closed_form() {
    let model = model("knife_edge");
    let out_index = |n: &str| knife_edge::INFO.outputs.iter().position(|&o| o == n).unwrap();
    let opts = SimOptions {
        t_end: 20.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.1),
        ..Default::default()
    };
    let mut out = vec![0.0; knife_edge::INFO.outputs.len()];
    let mut worst = 0.0f64;
    let mut e0 = None;
    let s = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        worst = worst
            .max((q[0] - out[out_index("x_exact")]).abs())
            .max((q[1] - out[out_index("y_exact")]).abs());
        assert!((u[2] - 2.0).abs() < 1e-9, "turning rate constant");
        assert!((q[2] - 2.0 * t).abs() < 1e-8, "θ = ωt");
        let e = out[out_index("energy")];
        let e0 = *e0.get_or_insert(e);
        assert!((e - e0).abs() < 1e-8, "energy {e} vs {e0}");
        Control::Continue
    })
    .unwrap();
    println!(
        "knife edge: worst |q − closed form| = {worst:e}, max |sideways velocity| = {:e}",
        s.max_constraint_residual.velocity
    );
    assert!(worst < 1e-8);
    assert!(s.max_constraint_residual.velocity < 1e-9);
}
