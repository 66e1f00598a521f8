//! Two identical elastic disks in head-on collision (Sulsky, Chen & Schreyer
//! 1994, §5, in their units: R = 0.2, E = 1000, ν = 0.3, ρ = 1000, each disk
//! at 0.1 towards the other), here Neo-Hookean with the same Lamé constants
//! (the same small-strain response), h = R/5, 2×2 points per cell, rings,
//! Δt = 0.01 (h/c ≈ 0.04), the scenario defaults otherwise (F-bar, gap
//! detection, compliance update), and again with point contacts. The disks start one cell apart, mirror
//! images of each other about x = 0, a node line of the grid. The centres
//! are offset from the grid (x by 0.0123 h, y by 0.29 h) so that no point
//! ever lands exactly on a node line: there the bilinear gradient is one-
//! sided (the cell is chosen by floor), which breaks the mirror by 1e-3 R.
//!
//! References and tolerances:
//! - total linear momentum is zero and stays zero: every contact force is
//!   action–reaction and Newton balances each grain's momentum, so only
//!   round-off (1e-12 of one disk's momentum) remains;
//! - the mirror image of the left disk is the right disk: the problem, the
//!   grid and the point layout are mirror-symmetric and the contact nodes
//!   lie on the mirror line, so the solution is, to round-off (1e-10 of R);
//! - the disks rebound and separate (no sticking: the Signorini graph lets a
//!   separating node go), and their points never overlap by more than one
//!   cell (grid contact can act up to one cell early or late);
//! - energy: elastic disks return what they received, less the numerical
//!   dissipation of the implicit step (backward Euler in velocity, eq. 10,
//!   damps a mode of frequency ω by O(ωΔt); the impact excites modes up to
//!   ω ≈ 2c/h) and of the impact itself. The test asserts that the energy
//!   after separation (kinetic + strain of the vibrating disks) is mostly
//!   kept, more than 70 % at Δt = 0.01, and that the loss shrinks by at
//!   least 15 % when Δt is halved, so it is the time step's and not a sink
//!   in the contact (measured: a loss of 25.4 % at Δt = 0.01 and 19.6 % at
//!   0.005; printed).

mod common;

use common::*;
use softgrain_core::contact::Detection;
use softgrain_core::grain::{Grain, Transfer};
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::step::{Model, StepParams};

const R: f64 = 0.2;
const H: f64 = R / 5.0;
const SPEED: f64 = 0.1;
const DENSITY: f64 = 1000.0;
const DT: f64 = 0.01;

fn lame() -> (f64, f64) {
    let (e, nu) = (1000.0, 0.3);
    (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
}

fn two_disks() -> Model {
    let (lambda, mu) = lame();
    let disk = |x: f64, v: f64| {
        Grain::disk_rings(Vec2::new(x, 0.29 * H), 2.0 * R, H, 2, DENSITY, Vec2::new(v, 0.0), neo_hookean(lambda, mu))
    };
    let x0 = R + 0.5123 * H;
    Model::new(Grid::new(Vec2::zeros(), H), vec![disk(-x0, SPEED), disk(x0, -SPEED)], Vec::new())
}

/// Largest x of the left disk's points minus smallest x of the right disk's.
fn overlap(m: &Model) -> f64 {
    let right_of_left = m.grains[0].points.x.iter().map(|x| x.x).fold(f64::MIN, f64::max);
    let left_of_right = m.grains[1].points.x.iter().map(|x| x.x).fold(f64::MAX, f64::min);
    right_of_left - left_of_right
}

struct Outcome {
    /// Kinetic and total energy after separation over the initial energy.
    kinetic: f64,
    total: f64,
    /// Velocity of the left disk after separation.
    rebound: f64,
}

/// Backward Euler's collision (`collide_theta`).
fn collide(dt: f64, transfer: Transfer, detection: Detection) -> Outcome {
    collide_theta(dt, transfer, detection, 1.0)
}

/// The collision at step `dt` and θ = `theta`, run until the disks part, with
/// its momentum, mirror and overlap checked as the module docs say.
fn collide_theta(dt: f64, transfer: Transfer, detection: Detection, theta: f64) -> Outcome {
    let mut model = two_disks();
    let params = StepParams { transfer, detection, theta, ..StepParams::with_dt(dt) };
    let mut cache = Vec::new();
    let e0: f64 = model.grains.iter().map(Grain::kinetic_energy).sum();
    let p_one = model.grains[0].momentum().norm();
    let (mut last_contact, mut worst_overlap, mut worst_momentum, mut worst_mirror) = (None, f64::MIN, 0.0f64, 0.0f64);
    let steps = (8.0 / dt) as usize;
    for step in 1..=steps {
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let momentum: Vec2 = model.grains.iter().map(Grain::momentum).sum();
        worst_momentum = worst_momentum.max(momentum.norm() / p_one);
        worst_overlap = worst_overlap.max(overlap(&model));
        worst_mirror = worst_mirror.max(mirror_error(&model));
        if report.active_contact_nodes > 0 {
            last_contact = Some(step);
        }
        // Separated: no contact for 0.2 time units (contact chatters while it lasts).
        if last_contact.is_some_and(|s| (step - s) as f64 * dt >= 0.2) {
            break;
        }
    }
    let last_contact = last_contact.expect("the disks touch");
    assert!((last_contact as f64) * dt < 7.5, "the disks still touch at the end");
    let kinetic: f64 = model.grains.iter().map(Grain::kinetic_energy).sum();
    let strain: f64 = model.grains.iter().map(Grain::strain_energy).sum();
    let out = Outcome {
        kinetic: kinetic / e0,
        total: (kinetic + strain) / e0,
        rebound: model.grains[0].momentum().x / model.grains[0].mass(),
    };
    println!(
        "{transfer:?}, {detection:?}, Δt = {dt}, θ = {theta}: last contact at t = {:.3}; rebound velocity {:.4} (impact {SPEED}); KE/E0 = {:.4}, \
         (KE+SE)/E0 = {:.4}; largest overlap of point centres {:.3} h; momentum {worst_momentum:.2e}; \
         mirror {worst_mirror:.2e} R",
        last_contact as f64 * dt,
        out.rebound,
        out.kinetic,
        out.total,
        worst_overlap / H
    );
    assert!(worst_momentum < 1e-12, "total momentum {worst_momentum:.3e} of one disk's");
    let mirror = match detection {
        Detection::Point => 1e-6,
        _ => 1e-10,
    };
    assert!(worst_mirror < mirror, "mirror symmetry broken by {worst_mirror:.3e} R");
    assert!(worst_overlap < H, "points overlap by {:.3} cells", worst_overlap / H);
    out
}

#[test]
fn disks_rebound_symmetrically_conserving_momentum() {
    rebound(Transfer::Flip { pic_fraction: 0.0 }, Detection::Gap);
}

/// The same figures with the pair held at material points
/// (`Detection::Point`), whose forces are action–reaction through the two
/// grains' weights at each point. Mirror symmetry holds to 1e-6 R instead
/// of 1e-10: each disk's points hold the other's surface, so the two disks'
/// mirror-image contacts hold nearly the same gaps, and how the force splits
/// between them is the Gauss–Seidel sweep's (α's points first), settled only
/// to the contact tolerance (1e-6 of the forces); measured 6e-8 R. The energy
/// loss is the node rule's within a point: 25.3 and 19.7 % at Δt and Δt/2
/// (printed), against 25.4 and 19.6 %.
#[test]
fn disks_held_at_points_rebound_conserving_momentum() {
    rebound(Transfer::Flip { pic_fraction: 0.0 }, Detection::Point);
}

/// The same figures with the affine transfer (`Transfer::Apic`), whose
/// momentum conservation and mirror symmetry are those of FLIP.
#[test]
fn disks_rebound_symmetrically_conserving_momentum_under_apic() {
    rebound(Transfer::Apic, Detection::Gap);
}

fn rebound(transfer: Transfer, detection: Detection) {
    let coarse = collide(DT, transfer, detection);
    let fine = collide(0.5 * DT, transfer, detection);
    assert!(coarse.rebound < 0.0 && fine.rebound < 0.0, "the left disk moves back to the left");
    assert!(coarse.total > 0.7, "energy kept {:.4}", coarse.total);
    assert!(
        1.0 - fine.total < 0.85 * (1.0 - coarse.total),
        "loss {:.4} at Δt/2 against {:.4} at Δt",
        1.0 - fine.total,
        1.0 - coarse.total
    );
    assert!(coarse.kinetic <= coarse.total && fine.kinetic <= fine.total);
}

/// Largest distance (in units of R) from the mirror image (x → −x) of a
/// point of the left disk to the nearest point of the right disk.
fn mirror_error(model: &Model) -> f64 {
    let (left, right) = (&model.grains[0].points, &model.grains[1].points);
    left.x
        .iter()
        .map(|x| {
            let image = Vec2::new(-x.x, x.y);
            right.x.iter().map(|y| (y - image).norm()).fold(f64::MAX, f64::min) / R
        })
        .fold(0.0, f64::max)
}

/// The trapezoidal rule (θ = ½, `StepParams::theta`) at the same Δt does
/// not damp the vibration that the impact sets off: the momentum and mirror
/// figures hold as above, and the energy lost falls to less than 0.6 of
/// backward Euler's (measured with points: 12.4 % against
/// 25.3 % at Δt = 0.01). What remains shrinks little with Δt (11.0 % at
/// Δt/2, printed): the Signorini condition on v_{n+1} is an inelastic
/// impact of the contact nodes, which no θ changes. APIC's affine velocities
/// at t_{n+1} (`GrainSystem::update_points`) keep momentum and mirror too.
#[test]
fn disks_rebound_keeping_more_energy_with_the_trapezoidal_rule() {
    let (flip, point) = (Transfer::Flip { pic_fraction: 0.0 }, Detection::Point);
    let euler = collide(DT, flip, point);
    let trapezoidal = collide_theta(DT, flip, point, 0.5);
    collide_theta(0.5 * DT, flip, point, 0.5);
    collide_theta(DT, Transfer::Apic, point, 0.5);
    assert!(trapezoidal.rebound < 0.0, "the left disk moves back to the left");
    assert!(
        1.0 - trapezoidal.total < 0.6 * (1.0 - euler.total),
        "loss {:.4} with θ = ½ against {:.4} with backward Euler",
        1.0 - trapezoidal.total,
        1.0 - euler.total
    );
}
