//! Quadratic convergence of the grain's Newton iteration, and its chord
//! steps where the incremental potential cannot see their progress.
//!
//! Reference: Newton's method with the exact (consistent) tangent converges
//! quadratically near the solution, r_{k+1} ≈ C r_k², so the order estimate
//! p_k = ln(r_{k+1}/r_k) / ln(r_k/r_{k−1}) tends to 2 before round-off. A
//! tangent that misses any term (geometric stiffness, the F_n push-forward,
//! the mass term) converges linearly, p ≈ 1. Tolerance: p ≥ 1.8 for the last
//! triple above the round-off floor, the one nearest the solution (the
//! asymptotic value 2 is reached up to the pre-asymptotic drift of C; a
//! linear rate gives ≈ 1). The first estimates are not asymptotic: with a
//! tangent scaled by 0.8 the first is 2.6, the later ones 1.0.

mod common;

use common::*;
use softgrain_core::error::SolverError;
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2, MAX_STENCIL};
use softgrain_core::implicit::{GrainSystem, Kinematics, NewtonParams};
use softgrain_core::material::Material;

/// Order estimates p_k over consecutive residual triples whose newest
/// residual is still above the round-off floor, ~1e4 ε relative to r_1.
fn orders(r: &[f64]) -> Vec<f64> {
    let floor = 1e4 * f64::EPSILON * r[0];
    r.windows(3).filter(|w| w[2] > floor).map(|w| (w[2] / w[1]).ln() / (w[1] / w[0]).ln()).collect()
}

/// Newton on a disk (D = 20 mm, h = 2 mm) with a strongly non-uniform
/// initial velocity, a radial expansion plus a spin,
/// v = a (x − c) + 0.3 a_spin e_z × (x − c), and Δt = 1e-4 s, from the
/// constant-velocity predictor with tolerances it cannot meet, so that the
/// history shows every iterate down to round-off. Returns ‖R^k‖ and whether
/// it converged (at the round-off exit).
fn residual_history(material: Material, a: f64, a_spin: f64, kinematics: Kinematics) -> (Vec<f64>, bool) {
    let (grain, mut system) = expanding_disk(material, a, a_spin, kinematics);
    let zero = vec![Vec2::zeros(); system.nodes.len()];
    let params = NewtonParams {
        tol_displacement: 1e-14,
        tol_energy: 1e-28,
        tol_residual: 1e-14,
        max_iterations: 30,
        reuse_contraction: 0.0,
    };
    let (history, converged) = match system.solve(&grain, DT, &zero, &zero, &params) {
        Ok(h) => (h, true),
        Err(SolverError::NewtonNotConverged { history, .. }) => (history, false),
        Err(e) => panic!("{e}"),
    };
    let r: Vec<f64> = history.iter().map(|h| h.residual_norm).collect();
    println!("‖R^k‖: {:?}", r.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>());
    println!("orders p_k: {:?}", orders(&r).iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>());
    (r, converged)
}

const DT: f64 = 1e-4;

/// The disk of `residual_history` and its system, at the predictor of a step of `DT`.
fn expanding_disk(material: Material, a: f64, a_spin: f64, kinematics: Kinematics) -> (Grain, GrainSystem) {
    let h = 2e-3;
    let c = Vec2::new(0.0013, -0.0007);
    let mut grain = Grain::disk(c, 0.02, h, 2, RHO, Vec2::zeros(), material);
    for (x, v) in grain.points.x.iter().zip(grain.points.v.iter_mut()) {
        let d = x - c;
        *v = d * a + Vec2::new(-d.y, d.x) * (0.3 * a_spin);
    }
    let grid = Grid::new(Vec2::zeros(), h);
    let mut system =
        GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_kinematics(kinematics, &grain);
    system.predict(DT);
    (grain, system)
}

/// Asserts a nonlinear first step, order ≥ 1.8 near the solution, and
/// convergence in a handful of iterations: quadratic convergence reaches
/// round-off in ≤ 8; a linear rate of ~0.1 would need ~16 for 15 decades.
fn assert_quadratic(r: &[f64], converged: bool) {
    assert!(r[0] / r[1] < 100.0, "the step is not nonlinear enough to test convergence (r1/r0 = {:.1e})", r[1] / r[0]);
    let p = orders(r);
    let last = *p.last().expect("at least three iterates above round-off");
    assert!(last >= 1.8, "not quadratic near the solution: orders {p:?}");
    assert!(converged && r.len() <= 8, "{} iterations, converged = {converged}", r.len());
}

/// Neo-Hookean, λ = 3 MPa, μ = 1.5 MPa, a = 2000 /s: the step's strain
/// a Δt = 0.2 makes it strongly nonlinear.
#[test]
fn newton_converges_quadratically() {
    let (r, converged) = residual_history(neo_hookean(3e6, 1.5e6), 2000.0, 2000.0, Kinematics::Standard);
    assert_quadratic(&r, converged);
}

/// The same with F-bar kinematics and λ = 100 MPa (ν = 0.49; expansion
/// a = 200 /s to keep the step's volume change moderate at this stiffness):
/// the F-bar tangent includes the curvature of the F-bar map, so it is
/// consistent and the order must again reach 2 (without that term Newton
/// does not converge at all here).
#[test]
fn newton_converges_quadratically_with_fbar() {
    let (r, converged) = residual_history(neo_hookean(100e6, 1.5e6), 200.0, 2000.0, Kinematics::FBar);
    assert_quadratic(&r, converged);
}

/// Most solves of a coupled step re-solve a grain under contact forces that
/// changed by a relative 1e-6 or less. There the chord step's decrease of E
/// is below E's round-off, so the line search cannot check it; it must still
/// be taken (a new tangent and factorisation for a correction that small
/// cost about a third of the λ = 100 MPa compaction's grain solves), and the
/// solution must be the one plain Newton finds.
///
/// The nonlinear step of `newton_converges_quadratically` is solved, then
/// re-solved with a force of 1e-7 of the step's force scale added at one
/// node; the re-solve's residual guard is 1e-12 of that scale, so it must
/// remove all but 1e-5 of the perturbation's imbalance. Reference: the same
/// re-solve by plain Newton (a fresh tangent at every iteration). Tolerance:
/// the two displacements may differ by 1e-3 of the perturbation's own
/// displacement: each solution's error is its residual, at most 1e-5 of the
/// perturbing force, times K⁻¹, which the mass term M/Δt² bounds within a
/// factor of a few of the perturbation's response.
#[test]
fn a_re_solve_under_a_slightly_changed_force_converges_with_the_last_factorisation() {
    let solved = || {
        let (grain, mut system) = expanding_disk(neo_hookean(3e6, 1.5e6), 2000.0, 2000.0, Kinematics::Standard);
        let zero = vec![Vec2::zeros(); system.nodes.len()];
        system.solve(&grain, DT, &zero, &zero, &NewtonParams::default()).expect("the step converges");
        (grain, system)
    };
    let (grain, mut chord) = solved();
    let (_, mut plain) = solved();
    let before = chord.u.clone();
    let zero = vec![Vec2::zeros(); chord.nodes.len()];
    let mut f_c = zero.clone();
    f_c[0] = Vec2::new(-1.0, 0.5) * (1e-7 * chord.force_scale());
    let params = NewtonParams { tol_residual: 1e-12, ..NewtonParams::default() };
    let factorised = chord.factorisations();
    let history = chord.solve(&grain, DT, &zero, &f_c, &params).expect("the re-solve converges");
    println!(
        "chord re-solve: {} iterations, ‖R^k‖ {:?}",
        history.len(),
        history.iter().map(|h| h.residual_norm).collect::<Vec<_>>()
    );
    assert_eq!(chord.factorisations(), factorised, "the re-solve factorised K again");
    plain
        .solve(&grain, DT, &zero, &f_c, &NewtonParams { reuse_contraction: 0.0, ..params })
        .expect("plain Newton converges");
    let distance = |a: &[Vec2], b: &[Vec2]| a.iter().zip(b).map(|(x, y)| (x - y).norm_squared()).sum::<f64>().sqrt();
    let (error, response) = (distance(&chord.u, &plain.u), distance(&plain.u, &before));
    println!("|u_chord − u_plain| = {error:.3e}, |u_plain − u_before| = {response:.3e}");
    assert!(response > 0.0, "the perturbation moved nothing");
    assert!(
        error <= 1e-3 * response,
        "chord and plain Newton differ by {:.2e} of the perturbation's response",
        error / response
    );
}
