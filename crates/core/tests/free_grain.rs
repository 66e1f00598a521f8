//! A free Neo-Hookean grain (no walls, no gravity) in rigid motion.
//!
//! References: the exact solution of a free body in rigid motion (no stress;
//! centre moving at constant velocity), and the conservation laws of FLIP
//! with lumped nodal masses (fixed point masses; total linear momentum, since
//! Σ_i f_int,i = 0 for every point and Newton solves the linear invariant
//! Σ_i R_i = 0 exactly at every iterate).

mod common;

use common::*;
use softgrain_core::error::SolverError;
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::step::Model;

const D: f64 = 0.02;
const LAMBDA: f64 = 3e6;
const MU: f64 = 1.5e6;

/// What a free run measured, step by step.
struct Run {
    model: Model,
    /// max_p ‖Π_p‖ (Frobenius) after each step.
    stress: Vec<f64>,
    /// Total linear momentum after each step.
    momentum: Vec<Vec2>,
    /// Σ_p m_p |v_p| at the start: the scale of momentum round-off.
    momentum_scale: f64,
    initial: Grain,
}

/// A disk of diameter D centred at `center` (deliberately off the grid's
/// symmetry lines) with point velocities `velocity(x)`, run for `steps`.
fn run(center: Vec2, h: f64, dt: f64, steps: usize, velocity: impl Fn(Vec2) -> Vec2) -> Run {
    let mut grain = Grain::disk(center, D, h, 2, RHO, Vec2::zeros(), neo_hookean(LAMBDA, MU));
    for (x, v) in grain.points.x.iter().zip(grain.points.v.iter_mut()) {
        *v = velocity(*x);
    }
    let initial = grain.clone();
    let momentum_scale = grain.points.v.iter().zip(&grain.points.mass).map(|(v, m)| m * v.norm()).sum();
    let mut model = Model::new(Grid::new(Vec2::zeros(), h), vec![grain], vec![]);
    let mut p = params(dt);
    p.newton = tight_newton();
    let mut cache = Vec::new();
    let (mut stress, mut momentum) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        model.step(&p, &mut cache).expect("free grain step");
        stress.push(max_stress(&model.grains[0]));
        momentum.push(model.grains[0].momentum());
    }
    Run { model, stress, momentum, momentum_scale, initial }
}

/// Checks shared by both motions: (b) masses bitwise unchanged, (c) linear
/// momentum conserved to round-off. Round-off: each step sums O(100) terms of
/// size m|v| and the Newton solves leave Σ R at ε‖K‖‖Δu‖; 1e-12 of Σ m|v|
/// is ~1e4 ε, ample for 200 steps yet far below any O(Δt) force imbalance
/// (a missing point or node would give an error of order 1e-3 relative).
fn check_conservation(r: &Run) {
    let g = &r.model.grains[0];
    assert_eq!(g.points.mass, r.initial.points.mass, "point masses changed");
    assert_eq!(g.mass().to_bits(), r.initial.mass().to_bits(), "total mass changed");
    let p0 = r.initial.momentum();
    for (n, p) in r.momentum.iter().enumerate() {
        let err = (p - p0).norm() / r.momentum_scale;
        assert!(err < 1e-12, "step {}: momentum {p:?} vs initial {p0:?} (relative {err:.2e})", n + 1);
    }
}

/// Rigid translation, v = (0.7, −0.4) m/s over 200 steps of 2e-5 s (2.8 mm,
/// more than a cell: points change cells and the grain's window moves).
/// (a) Bilinear shape functions sum to one, so P2G gives every node exactly v
/// and F_inc = I + Δt v ⊗ Σ∇N_i = I up to round-off: ‖Π‖/μ ≲ (λ/μ) N ε ≈ 1e-13;
/// the bound 1e-9 leaves four decades of margin and is still ~1e-4 of any real
/// O(Δt |v|/h) strain error. (d) Each point moves by Σ N_i u_i = v Δt exactly
/// in exact arithmetic, so the centre moves by v t; the round-off of 200
/// additions of v Δt to coordinates of size 1e-2 m is ~200 ε 1e-2 ≈ 5e-16 m,
/// asserted at 1e-13 m (a relative 5e-10 of the 2.8 mm travelled).
///
/// Regression: Newton used to fail on the first step of this motion
/// (NewtonNotConverged): every term of R is round-off, so the residual guard
/// compared noise with noise and C1 = ‖Δu^k‖/max‖Δu‖ stayed ≈ 1.
#[test]
fn rigid_translation_stays_stress_free_and_moves_at_constant_velocity() {
    let (h, dt, steps) = (2e-3, 2e-5, 200);
    let v = Vec2::new(0.7, -0.4);
    let t0 = std::time::Instant::now();
    let r = run(Vec2::new(0.0013, -0.0007), h, dt, steps, |_| v);
    let worst = r.stress.iter().cloned().fold(0.0, f64::max);
    println!("translation: max ‖Π‖/μ = {:.2e} over {steps} steps ({:?})", worst / MU, t0.elapsed());
    assert!(worst / MU < 1e-9, "translation produced stress ‖Π‖/μ = {:.2e}", worst / MU);
    check_conservation(&r);
    let g = &r.model.grains[0];
    let moved = g.center() - r.initial.center();
    let t = r.model.time;
    assert!((t - steps as f64 * dt).abs() < 1e-15);
    assert!((moved - v * t).norm() < 1e-13, "centre moved {moved:?}, expected {:?}", v * t);
    for v_p in &g.points.v {
        assert!((v_p - v).norm() < 1e-12 * v.norm(), "point velocity {v_p:?} ≠ {v:?}");
    }
}

/// Rigid rotation v = ω × (x − c) about the centre of mass. The continuum
/// solution is not stress-free (the centripetal acceleration needs a stress
/// of order ρω²R²), and the discrete scheme adds two errors; the bound is the
/// sum of the three, each derived here:
///
/// 1. centrifugal stress of the rotating disk, ≤ ρω²R² in the static state
///    (plane strain: σ_rr(0) = (3 − 2ν)/(8(1 − ν)) ρω²R² < ρω²R²), at most
///    doubled by the transient of a suddenly applied load: 2ρω²R²;
/// 2. the backward-Euler linearised rotation: F_inc = I + Δt W with W the
///    spin has FᵀF = (1 + (ωΔt)²) I, an isotropic spurious strain (ωΔt)²/2
///    per step, i.e. a stress (λ + μ)(ωΔt)² per step (2D bulk modulus λ + μ
///    times the areal strain (ωΔt)²). It is relaxed by the next Newton solve
///    and must not accumulate: accumulated over N steps it would be
///    N (λ + μ)(ωΔt)², which the second case puts far above the bound;
/// 3. the P2G projection at the grain's boundary: a node's velocity is the
///    mass-weighted mean of its points' velocities, i.e. the rigid field at
///    the points' weighted centroid x̄_i, not at x_i. Interior nodes have
///    x̄_i = x_i; boundary nodes are off by |x̄_i − x_i| < h, a velocity
///    mismatch δv < ωh that the grain answers like a suddenly imposed
///    velocity jump, with a stress of the order of the impedance ρ c_p δv
///    (c_p = sqrt((λ + 2μ)/ρ)): ρ c_p ω h. This term is first order in h and
///    in ω, dominates at small ωΔt, and is checked to converge with h.
fn rotation_bound(omega: f64, h: f64, dt: f64) -> f64 {
    let r = 0.5 * D;
    let c_p = ((LAMBDA + 2.0 * MU) / RHO).sqrt();
    2.0 * RHO * omega * omega * r * r + (LAMBDA + MU) * (omega * dt).powi(2) + RHO * c_p * omega * h
}

fn rotation(omega: f64, h: f64, dt: f64, steps: usize) -> Run {
    let probe = Grain::disk(Vec2::new(0.0013, -0.0007), D, h, 2, RHO, Vec2::zeros(), neo_hookean(LAMBDA, MU));
    let c = probe.center();
    run(Vec2::new(0.0013, -0.0007), h, dt, steps, move |x| {
        let d = x - c;
        Vec2::new(-omega * d.y, omega * d.x)
    })
}

/// Angular momentum about the centre of mass, Σ m (x − c) × v.
fn angular_momentum(g: &Grain) -> f64 {
    let c = g.center();
    g.points
        .x
        .iter()
        .zip(&g.points.v)
        .zip(&g.points.mass)
        .map(|((x, v), m)| m * ((x - c).x * v.y - (x - c).y * v.x))
        .sum()
}

fn peak(r: &Run) -> f64 {
    r.stress.iter().cloned().fold(0.0, f64::max)
}

/// Small rotation per step (ωΔt = 1e-4, 200 steps): the stress stays within
/// the derived bound, does not grow (the peak is the start-up transient of
/// term 3: the last tenth of the run is below the first tenth), and the
/// dominant term converges at first order in h (halving h must at least
/// divide the peak by 1/0.65, first order giving 2).
#[test]
fn rigid_rotation_spurious_stress_is_bounded_and_converges_with_h() {
    let (omega, dt, steps) = (10.0, 1e-5, 200);
    let t0 = std::time::Instant::now();
    let coarse = rotation(omega, 2e-3, dt, steps);
    let fine = rotation(omega, 1e-3, dt, steps);
    for (r, h) in [(&coarse, 2e-3), (&fine, 1e-3)] {
        let bound = rotation_bound(omega, h, dt);
        let s = peak(r);
        let tenth = steps / 10;
        let early = r.stress[..tenth].iter().cloned().fold(0.0, f64::max);
        let late = r.stress[steps - tenth..].iter().cloned().fold(0.0, f64::max);
        println!(
            "rotation ω = {omega}, Δt = {dt:e}, h = {h:e}: peak ‖Π‖ = {s:.3e} Pa = {:.3} × bound {bound:.3e}; \
             first/last tenth {early:.3e}/{late:.3e}; ρω²R² = {:.3e}",
            s / bound,
            RHO * omega * omega * 1e-4
        );
        // Not asserted: FLIP does not conserve angular momentum (APIC
        // does: tests/rotation.rs); the loss is printed for the record.
        let (l0, l1) = (angular_momentum(&r.initial), angular_momentum(&r.model.grains[0]));
        println!("  angular momentum after {steps} steps: {:+.3e} relative", l1 / l0 - 1.0);
        assert!(s <= bound, "h = {h}: peak stress {s:.3e} above the bound {bound:.3e}");
        assert!(late <= early, "h = {h}: stress grows: {early:.3e} → {late:.3e}");
        check_conservation(r);
    }
    let ratio = peak(&fine) / peak(&coarse);
    println!("rotation: peak(h/2)/peak(h) = {ratio:.3} ({:?})", t0.elapsed());
    assert!(ratio < 0.65, "spurious stress does not converge with h: ratio {ratio:.3}");
}

/// Large rotation per step (ωΔt = 1e-2, 200 steps, 2 rad in all): the
/// linearisation error of term 2 is 100² times that of the case above. Were it
/// to accumulate, the stress would reach N(λ + μ)(ωΔt)² = 9e4 Pa, five times
/// the bound; it must stay within the bound.
#[test]
fn large_rotation_steps_do_not_accumulate_linearisation_stress() {
    let (omega, h, dt, steps) = (100.0, 2e-3, 1e-4, 200);
    let r = rotation(omega, h, dt, steps);
    let bound = rotation_bound(omega, h, dt);
    let accumulated = steps as f64 * (LAMBDA + MU) * (omega * dt).powi(2);
    assert!(accumulated > 4.0 * bound, "the case no longer separates accumulation from the bound");
    let s = peak(&r);
    println!("rotation ω = {omega}, Δt = {dt:e}: peak ‖Π‖ = {s:.3e} Pa, bound {bound:.3e}, accumulated would be {accumulated:.3e}");
    assert!(s <= bound, "peak stress {s:.3e} above the bound {bound:.3e}");
    check_conservation(&r);
}

/// The MPM CFL rule (`StepParams::max_cell_fraction`). Reference: in rigid
/// translation every point moves by exactly v Δt (see the first test), so the
/// reported largest move is |v| Δt / h to round-off (1e-12 relative: the sums
/// of four weights that are one to a few ε). A step that would move a point
/// further than the limit fails before it commits: time, step count and every
/// point are bitwise as before, and the same step passes under a larger limit.
#[test]
fn a_step_that_moves_a_point_more_than_the_cell_fraction_fails_without_committing() {
    let (h, v) = (2e-3, Vec2::new(0.6, -0.8)); // |v| = 1 m/s
    let mut grain = Grain::disk(Vec2::new(0.0013, -0.0007), D, h, 2, RHO, Vec2::zeros(), neo_hookean(LAMBDA, MU));
    grain.points.v.iter_mut().for_each(|p| *p = v);
    let mut model = Model::new(Grid::new(Vec2::zeros(), h), vec![grain], vec![]);
    let mut cache = Vec::new();
    let mut p = params(0.25 * h); // a quarter cell at 1 m/s
    p.newton = tight_newton();
    let report = model.step(&p, &mut cache).expect("a quarter-cell step");
    assert!((report.largest_move - 0.25).abs() < 1e-12, "largest move {} cells, expected 0.25", report.largest_move);
    let before = model.clone();
    p.dt = 0.75 * h; // three quarters of a cell, above the default limit of one half
    match model.step(&p, &mut cache) {
        Err(SolverError::StepTooLarge { largest_move, limit }) => {
            assert!((largest_move - 0.75).abs() < 1e-12 && limit == 0.5, "{largest_move} cells, limit {limit}")
        }
        other => panic!("expected StepTooLarge, got {other:?}"),
    }
    assert_eq!((model.time.to_bits(), model.step), (before.time.to_bits(), before.step));
    assert_eq!(model.grains[0].points.x, before.grains[0].points.x);
    assert_eq!(model.grains[0].points.v, before.grains[0].points.v);
    p.max_cell_fraction = 1.0;
    let report = model.step(&p, &mut cache).expect("allowed under a limit of one cell");
    assert!((report.largest_move - 0.75).abs() < 1e-12);
}
