//! CartPole in rapier against the analytic cart-pole equations of motion.

use crate::support::{cartpole, instances, pipeline};
use coachnet::app::build_app;
use coachnet::env::Action;
use coachnet::envs::cartpole::{
    CART_MASS, CONTROL_DT, FORCE_MAG, GRAVITY, POLE_HALF_LENGTH, POLE_MASS, force_state, state_of,
};
use coachnet::episode::ScenarioSource;

/// Time derivative of `[x, x_dot, theta, theta_dot]` for a cart of mass M and a uniform pole of
/// mass m and half-length l on a frictionless pivot (the equations Gymnasium's CartPole uses):
/// `theta_acc = (g sin - cos * temp) / (l (4/3 - m cos^2 / (M + m)))`,
/// `temp = (F + m l theta_dot^2 sin) / (M + m)`, `x_acc = temp - m l theta_acc cos / (M + m)`.
fn derivative(s: [f64; 4], force: f64) -> [f64; 4] {
    let (m_cart, m_pole, l, g) = (
        CART_MASS as f64,
        POLE_MASS as f64,
        POLE_HALF_LENGTH as f64,
        GRAVITY as f64,
    );
    let total = m_cart + m_pole;
    let (sin, cos) = s[2].sin_cos();
    let temp = (force + m_pole * l * s[3] * s[3] * sin) / total;
    let theta_acc = (g * sin - cos * temp) / (l * (4.0 / 3.0 - m_pole * cos * cos / total));
    let x_acc = temp - m_pole * l * theta_acc * cos / total;
    [s[1], x_acc, s[3], theta_acc]
}

/// Classic RK4 at step `h` for `duration` seconds with a constant force.
fn integrate(mut s: [f64; 4], force: f64, duration: f64, h: f64) -> [f64; 4] {
    let n = (duration / h).round() as usize;
    let add = |a: [f64; 4], b: [f64; 4], k: f64| std::array::from_fn(|i| a[i] + k * b[i]);
    for _ in 0..n {
        let k1 = derivative(s, force);
        let k2 = derivative(add(s, k1, h / 2.0), force);
        let k3 = derivative(add(s, k2, h / 2.0), force);
        let k4 = derivative(add(s, k3, h), force);
        s = std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    s
}

const INITIAL: [f32; 4] = [0.1, -0.2, 0.05, 0.3];

/// The action of control step k: a varying push, held for the whole 20 ms step.
fn action(k: usize) -> f32 {
    (0.7 * (k as f32 * 0.45).sin()).clamp(-1.0, 1.0)
}

/// The simulated `(x, theta)` after each of 25 control steps (0.5 s), and the analytic
/// solution (RK4 at 10 us) from the same initial state under the same forces.
fn trajectories(substeps: usize) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut app = build_app(
        &cartpole(substeps),
        pipeline(1, ScenarioSource::Seeds(vec![1].into())),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let e = instances(&mut app)[0];
    assert!(force_state(app.world_mut(), e, INITIAL));
    let start = state_of(app.world_mut(), e).unwrap();
    for (a, b) in start.iter().zip(INITIAL) {
        assert!((a - b).abs() < 1e-6, "{start:?} vs {INITIAL:?}");
    }
    let mut reference = start.map(f64::from);
    let (mut sim, mut exact) = (Vec::new(), Vec::new());
    for k in 0..25 {
        let a = action(k);
        app.world_mut().get_mut::<Action>(e).unwrap().0[0] = a;
        app.update();
        let s = state_of(app.world_mut(), e).unwrap();
        reference = integrate(reference, (FORCE_MAG * a) as f64, CONTROL_DT as f64, 1e-5);
        sim.push([s[0] as f64, s[2] as f64]);
        exact.push([reference[0], reference[2]]);
    }
    // The pole must actually move for the comparison to mean something.
    assert!(reference[0].abs() > 0.1 && (reference[2] - 0.05).abs() > 0.01);
    (sim, exact)
}

fn max_error(a: &[[f64; 2]], b: &[[f64; 2]], k: usize) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[k] - q[k]).abs())
        .fold(0.0, f64::max)
}

/// Tolerances. Rapier integrates the reduced coordinates with a first-order scheme at
/// h = 20 ms / substeps, so even a perfect model misses the exact solution by a discretisation
/// error proportional to h. We check this in two steps:
/// 1. First order: 4x the substeps cuts the error about 4x (we require more than 2x).
/// 2. Model: Richardson extrapolation of the 4- and 16-substep trajectories,
///    `y16 + (y16 - y4) / 3`, cancels the O(h) error term; what remains is O(h^2) plus f32
///    round-off (measured: about 2e-7), while a 10% error in the pole mass already shifts the
///    exact trajectory by 9e-4 m and 1.9e-3 rad (a point-mass pole: 0.11 rad; the force on one
///    substep out of four: 0.29 rad). So the extrapolated trajectory must match within 1e-5.
/// 3. Plainly, at the default 4 substeps the error stays under 1e-3 m and 2e-3 rad.
#[test]
fn cartpole_matches_the_analytic_equations_of_motion() {
    let (sim4, exact) = trajectories(4);
    let (sim16, exact16) = trajectories(16);
    assert_eq!(exact, exact16);
    let (x4, theta4) = (max_error(&sim4, &exact, 0), max_error(&sim4, &exact, 1));
    let (x16, theta16) = (max_error(&sim16, &exact, 0), max_error(&sim16, &exact, 1));
    let extrapolated: Vec<[f64; 2]> = sim4
        .iter()
        .zip(&sim16)
        .map(|(a, b)| [b[0] + (b[0] - a[0]) / 3.0, b[1] + (b[1] - a[1]) / 3.0])
        .collect();
    let (xe, thetae) = (
        max_error(&extrapolated, &exact, 0),
        max_error(&extrapolated, &exact, 1),
    );
    eprintln!(
        "max |error| over 0.5 s: 4 substeps x {x4:.2e} m, theta {theta4:.2e} rad; \
         16 substeps x {x16:.2e}, theta {theta16:.2e}; extrapolated x {xe:.2e}, theta {thetae:.2e}"
    );
    assert!(x16 < x4 / 2.0 && theta16 < theta4 / 2.0, "not first order");
    assert!(
        xe < 1e-5 && thetae < 1e-5,
        "model error: x {xe}, theta {thetae}"
    );
    assert!(
        x4 < 1e-3 && theta4 < 2e-3,
        "x {x4}, theta {theta4} at 4 substeps"
    );
}
