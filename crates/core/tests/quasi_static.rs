//! Quasi-static steps (`Integrator::QuasiStatic`): every step starts from
//! rest, so a grain carries no momentum from one step to the next and comes
//! to static equilibrium with its contacts.
//!
//! References: (a) a quasi-static step of a free grain is the minimum of
//! Σ m_i |u_i|²/(2Δt²) + Σ_p V⁰_p W(F_p), which is u = 0 whatever the
//! grain's velocity; (b) statics: a grain at rest on a floor under gravity
//! presses it with its weight m g, the floor's force balancing it exactly
//! once the drag M u/Δt² of the step has died out.

mod common;

use common::*;
use softgrain_core::error::SolverError;
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::implicit::{Integrator, Kinematics};
use softgrain_core::step::{Model, StepParams, STABLE_FRACTION};

fn quasi_static(dt: f64) -> StepParams {
    StepParams { integrator: Integrator::QuasiStatic, newton: tight_newton(), ..params(dt) }
}

/// (a): a grain launched at 0.3 m/s does not move in a quasi-static step
/// (its points to Newton's tolerance, 1e-9 of the 0.3 mm a dynamic step
/// moves it), and it leaves the step at rest; a dynamic step moves it by
/// v Δt (the control: the set-up does carry a velocity).
#[test]
fn a_free_grain_carries_no_momentum_into_a_quasi_static_step() {
    let h = 1e-3;
    let v = Vec2::new(0.3, -0.1);
    let grain = Grain::disk(Vec2::new(0.0, 0.0), 0.01, h, 2, RHO, v, neo_hookean(3e6, 1.5e6));
    let dt = 1e-3;
    for (integrator, expected) in [(Integrator::Dynamic, v * dt), (Integrator::QuasiStatic, Vec2::zeros())] {
        let mut model = Model::new(Grid::new(Vec2::zeros(), h), vec![grain.clone()], Vec::new());
        let params = StepParams { integrator, ..quasi_static(dt) };
        model.step(&params, &mut Vec::new()).expect("a free grain steps");
        let pts = &model.grains[0].points;
        let worst = (0..pts.len()).map(|p| (pts.x[p] - grain.points.x[p] - expected).norm()).fold(0.0, f64::max);
        println!("{integrator:?}: largest deviation from x + {expected:?}: {worst:.3e} m");
        assert!(worst < 1e-9 * (v * dt).norm(), "{integrator:?}: points off by {worst:e} m");
        if integrator == Integrator::QuasiStatic {
            let fastest = pts.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(fastest < 1e-9 * v.norm(), "leaves the step at {fastest:e} m/s");
        }
    }
}

/// (b): a disk (D = 10 mm, h = 1 mm) touching a floor under gravity, in
/// quasi-static steps of 1 ms (about 8 elastic times D/c_p of the disk). Each
/// step relaxes the drag by about the ratio of M/Δt² to the contact
/// stiffness (the move falls some 70-fold a step here), so after 20 steps
/// the floor force is the weight to well within 1e-4, the contact
/// iteration's own tolerance being 1e-6.
#[test]
fn a_grain_at_rest_on_a_floor_presses_it_with_its_weight() {
    let (d, h, g) = (0.01, 1e-3, 9.81);
    let mut model = compression(d, h, 2, neo_hookean(3e6, 1.5e6), 0.0);
    model.walls.truncate(1);
    let weight = g * model.grains[0].points.mass.iter().sum::<f64>();
    let params = StepParams { gravity: Vec2::new(0.0, -g), ..quasi_static(1e-3) };
    let mut cache = Vec::new();
    let mut last = Vec2::zeros();
    for step in 0..20 {
        let report = model.step(&params, &mut cache).expect("a quasi-static step");
        last = report.wall_forces[0];
        println!("step {step}: floor force {:.6e} N/m, largest move {:.3e} cells", last.y, report.largest_move);
    }
    let error = (last + Vec2::new(0.0, weight)).norm() / weight;
    println!("weight {weight:.6e} N/m, relative imbalance {error:.2e}");
    assert!(error < 1e-4, "the floor carries {last:?} for a weight of {weight:e} N/m");
}

/// (c) at large strain: the §6.1 grain (D = 20 mm, h = D/10, λ = 100 MPa,
/// μ = 1.5 MPa) pressed by the top wall in 5 quasi-static steps of 0.1 mm
/// (Δt = 1 ms, some 16 elastic times of the disk). A quasi-static step
/// balances, with the drag of its proximal term, Σ_i (f_int + f_c)_i =
/// Σ_i m_i u_i/Δt² = M Δx_c/Δt² (Σ f_int = 0), so the walls' forces add up
/// to −M Δx_c/Δt² exactly, to the contact tolerance (1e-6 of the force,
/// asserted at 1e-5); by symmetry the centre moves at half the wall's rate,
/// so the drag is M (v/2)/Δt (asserted within 10 %: the grain's mass
/// centre is not its geometric centre to a cell). The slow limit: the force
/// at 0.5 mm of travel is that of a dynamic run at the same wall speed
/// (0.1 m/s, Δt = 10 µs, its mean over 0.475–0.525 mm to average its
/// elastic waves) within 3 %, a margin over the quasi-static drag (1 % of
/// the force) and the dynamic run's remaining waves.
#[test]
fn the_single_grain_compressed_quasi_statically_balances_its_walls_to_the_drag() {
    let (d, h, lambda, mu, speed) = (0.02, 2e-3, 100e6, 1.5e6, 0.1);
    let dynamic = {
        let mut model = compression(d, h, 2, neo_hookean(lambda, mu), speed);
        let (params, mut cache) = (params(1e-5), Vec::new());
        let forces: Vec<f64> = (0..525).map(|_| model.step(&params, &mut cache).unwrap().wall_forces[1].y).collect();
        forces[475..].iter().sum::<f64>() / 50.0
    };
    let dt = 1e-3;
    let mut model = compression(d, h, 2, neo_hookean(lambda, mu), speed);
    let mass: f64 = model.grains[0].points.mass.iter().sum();
    let params = StepParams { integrator: Integrator::QuasiStatic, ..params(dt) };
    let mut cache = Vec::new();
    let mut top = Vec2::zeros();
    for step in 1..=5 {
        let before = model.grains[0].center();
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let drag = (model.grains[0].center() - before) * (mass / (dt * dt));
        let bottom = report.wall_forces[0];
        top = report.wall_forces[1];
        println!("step {step}: F_top = {:.5e}, F_bottom = {:.5e}, drag {:.4e} N/m", top.y, bottom.y, drag.y);
        let imbalance = (top + bottom + drag).norm();
        assert!(imbalance <= 1e-5 * top.norm(), "step {step}: walls {top:?} + {bottom:?} against the drag {drag:?}");
        let expected = mass * 0.5 * speed / dt;
        assert!((drag.norm() - expected).abs() <= 0.1 * expected, "step {step}: drag {drag:?}, not {expected:e} N/m");
    }
    let difference = (top.y - dynamic).abs() / dynamic;
    println!("at 0.5 mm: quasi-static {:.5e}, dynamic {dynamic:.5e} N/m: {:.2} %", top.y, 100.0 * difference);
    assert!(difference < 0.03, "quasi-static {:e} against dynamic {dynamic:e} N/m", top.y);
}

/// (d) The rotation limit (`GrainSystem::rotation_limit`): with its contact
/// forces fixed, E of a compressed grain's step is concave along the step's
/// rotation once Δt exceeds √(I / −Σ_p V⁰_p tr τ_p), and Newton then has no
/// minimum to converge to. The λ = 3 MPa disk (D = 20 mm, h = D/10) pressed
/// quasi-statically by 20 µm per 1 ms step: the limit falls as the force
/// grows, and the first step that fails comes where it crosses Δt: the limit
/// after the last good step is within 5 % of Δt. The rotation is not exactly
/// K's softest mode, and the limit falls by 3–4 % a step here, so the failure
/// comes within about a step of the crossing (2.8 % past it in this set-up,
/// 1.3 % before it in `examples/single_grain/demo.toml` at the same h and
/// load); `STABLE_FRACTION` keeps the steps a run takes 10 % inside it.
#[test]
fn a_quasi_static_step_fails_where_the_rotation_limit_falls_below_its_dt() {
    let dt = 1e-3;
    let mut model = compression(0.02, 2e-3, 2, neo_hookean(3e6, 1.5e6), 0.02);
    let params = StepParams { integrator: Integrator::QuasiStatic, kinematics: Kinematics::FBar, ..params(dt) };
    let mut cache = Vec::new();
    let mut limits = Vec::new();
    let failure = loop {
        match model.step(&params, &mut cache) {
            Ok(report) => limits.push(report.stable_dt / STABLE_FRACTION),
            Err(e) => break e,
        }
        assert!(limits.len() < 60, "no step failed; rotation limits {limits:?}");
    };
    println!("step {} failed: {}", limits.len() + 1, failure.to_string().lines().next().unwrap_or(""));
    println!("rotation limits of the last good steps (ms): {:?}", &limits[limits.len().saturating_sub(5)..]);
    assert!(matches!(failure, SolverError::NewtonNotConverged { .. }), "{failure}");
    let last = limits[limits.len() - 1];
    assert!((last / dt - 1.0).abs() < 0.05, "the step after a limit of {last:e} s failed at Δt = {dt:e} s: {limits:?}");
}
