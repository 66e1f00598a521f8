//! Coulomb friction between a grain and a wall (eq. 7 with the Coulomb
//! graph), on a block that cannot roll: 10 mm × 5 mm, h = 1 mm, 2×2 points
//! per cell, Neo-Hookean λ = 3 MPa, μ = 1.5 MPa, ρ = 990 kg/m³, resting on
//! a wall of friction coefficient μ_f under gravity g = 9.81 m/s²,
//! Δt = 0.1 ms (quasi-static for the block: its elastic time is 13 µs).
//!
//! References (rigid-body mechanics of a block on a plane):
//! - sliding on a horizontal wall from an initial speed, the block
//!   decelerates at μ_f g;
//! - on a wall inclined at θ, a block released at rest stays put when
//!   tan θ < μ_f, and slides with acceleration g (sin θ − μ_f cos θ)
//!   otherwise.
//!
//! The accelerations are slopes of least-squares lines through the block's
//! velocity against time over the sliding phase; the 5 % tolerance
//! covers the elastic oscillation of the normal force that the sudden onset
//! of gravity excites (its mean is the weight, and the slope averages it).
//! "Stays put" means the block travels less than 1 % of what it would
//! travel without friction.

mod common;

use common::*;
use softgrain_core::contact::{ContactNormal, Detection, Wall};
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::step::{Model, StepParams};

const H: f64 = 1e-3;
const G: f64 = 9.81;
const DT: f64 = 1e-4;

/// The block on a wall through the origin inclined at `theta` (the wall's
/// downhill direction is +s = (cos θ, −sin θ)), moving at `speed` downhill.
fn block_on_incline(theta: f64, friction: f64, speed: f64) -> Model {
    let mut grain = block([0, 0], 10, 5, H, 2, RHO, neo_hookean(3e6, 1.5e6));
    // The block's bottom face is y = 0; rotate it by −θ about the origin
    // onto the wall, and offset it off the grid's node lines.
    let (c, s) = (theta.cos(), theta.sin());
    let shift = Vec2::new(0.31 * H, 0.17 * H);
    let downhill = Vec2::new(c, -s);
    for (x, v) in grain.points.x.iter_mut().zip(grain.points.v.iter_mut()) {
        *x = Vec2::new(c * x.x + s * x.y, -s * x.x + c * x.y) + shift;
        *v = downhill * speed;
    }
    let wall =
        Wall { name: "incline".into(), point: shift, normal: Vec2::new(s, c), velocity: Vec2::zeros(), friction };
    Model::new(Grid::new(Vec2::zeros(), H), vec![grain], vec![wall])
}

/// Downhill velocity of the block's centre of mass at each step (time, v).
/// The gap rule's contact nodes, as on the bilinear grid these references
/// were measured with: held at its points instead, the bilinear block sticks
/// on the 20° incline but, sliding down the 35° one on 3 of its 20 points,
/// fails its contact update at step 222 (the friction residual does not
/// fall; at Δt = 50 µs it slides on), while quadratic B-splines with point
/// contacts stick (2.5e-8 m travelled) and slide at 1.6089 m/s² against 1.6088.
fn slide(mut model: Model, theta: f64, steps: usize) -> Vec<(f64, f64)> {
    let params = StepParams { gravity: Vec2::new(0.0, -G), detection: Detection::Gap, ..StepParams::with_dt(DT) };
    let downhill = Vec2::new(theta.cos(), -theta.sin());
    let mut cache = Vec::new();
    let mut out = Vec::new();
    for step in 1..=steps {
        model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let g: &Grain = &model.grains[0];
        out.push((model.time, (g.momentum() / g.mass()).dot(&downhill)));
    }
    out
}

/// Least-squares slope of v(t).
fn slope(samples: &[(f64, f64)]) -> f64 {
    let n = samples.len() as f64;
    let (mt, mv) = samples.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + t / n, b + v / n));
    let (num, den) = samples.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + (t - mt) * (v - mv), b + (t - mt).powi(2)));
    num / den
}

#[test]
fn sliding_block_decelerates_at_mu_g() {
    let (mu, v0) = (0.3, 0.1);
    let history = slide(block_on_incline(0.0, mu, v0), 0.0, 300);
    // The sliding phase: from 2 ms until the speed falls below v0/5.
    let sliding: Vec<(f64, f64)> = history.iter().copied().filter(|&(t, v)| t > 2e-3 && v > 0.2 * v0).collect();
    assert!(sliding.len() > 50, "too short a sliding phase: {} samples", sliding.len());
    let a = -slope(&sliding);
    println!("deceleration {a:.4} m/s² against μg = {:.4}", mu * G);
    assert!((a / (mu * G) - 1.0).abs() < 0.05, "deceleration {a:.4} against μg = {:.4}", mu * G);
}

#[test]
fn block_on_incline_sticks_below_the_friction_angle_and_slides_above() {
    let mu = 0.5;
    let steps = 500;
    let t_end = steps as f64 * DT;
    // tan 20° = 0.36 < μ: sticks.
    let theta = 20f64.to_radians();
    let history = slide(block_on_incline(theta, mu, 0.0), theta, steps);
    let travelled: f64 = history.iter().map(|(_, v)| v * DT).sum();
    let free = 0.5 * G * theta.sin() * t_end * t_end;
    println!("θ = 20°: travelled {travelled:.3e} m, frictionless {free:.3e} m");
    assert!(travelled.abs() < 0.01 * free, "the block travels {travelled:.3e} m of {free:.3e} m");
    // tan 35° = 0.70 > μ: slides at g (sin θ − μ cos θ).
    let theta = 35f64.to_radians();
    let history = slide(block_on_incline(theta, mu, 0.0), theta, steps);
    let expected = G * (theta.sin() - mu * theta.cos());
    let a = slope(&history[20..]);
    println!("θ = 35°: acceleration {a:.4} m/s² against g(sin θ − μ cos θ) = {expected:.4}");
    assert!((a / expected - 1.0).abs() < 0.05, "acceleration {a:.4} against {expected:.4}");
}

/// A 10 mm × 5 mm block (material 1) sliding at 0.1 m/s on a 30 mm × 5 mm
/// block (material 0) that rests on a frictionless wall, μ_f for the pair
/// (0, 1) and 0 otherwise: the deceleration of the top block and the
/// acceleration of the bottom one over the sliding phase, and m_top/m_bottom.
fn block_on_block(mu: f64, normal: ContactNormal) -> (f64, f64, f64) {
    let v0 = 0.1;
    let shift = Vec2::new(0.31 * H, 0.17 * H);
    let mut bottom = block([0, 0], 30, 5, H, 2, RHO, neo_hookean(3e6, 1.5e6));
    let mut top = block([10, 5], 10, 5, H, 2, RHO, neo_hookean(3e6, 1.5e6));
    top.material_id = 1;
    for x in bottom.points.x.iter_mut().chain(top.points.x.iter_mut()) {
        *x += shift;
    }
    top.points.v.iter_mut().for_each(|v| *v = Vec2::new(v0, 0.0));
    let floor = Wall {
        name: "floor".into(),
        point: shift,
        normal: Vec2::new(0.0, 1.0),
        velocity: Vec2::zeros(),
        friction: 0.0,
    };
    let mut model = Model::new(Grid::new(Vec2::zeros(), H), vec![bottom, top], vec![floor]);
    model.friction = vec![vec![0.0, mu], vec![mu, 0.0]];
    let params =
        StepParams { gravity: Vec2::new(0.0, -G), normal, detection: Detection::Gap, ..StepParams::with_dt(DT) };
    let mass_ratio = model.grains[1].mass() / model.grains[0].mass();
    let mut cache = Vec::new();
    let (mut top_v, mut bottom_v) = (Vec::new(), Vec::new());
    for step in 1..=200 {
        model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let v = |g: &Grain| g.momentum().x / g.mass();
        let (vt, vb) = (v(&model.grains[1]), v(&model.grains[0]));
        // Sliding while the relative speed exceeds a fifth of the initial one.
        if model.time > 2e-3 && vt - vb > 0.2 * v0 {
            top_v.push((model.time, vt));
            bottom_v.push((model.time, vb));
        }
    }
    assert!(top_v.len() > 50, "too short a sliding phase: {} samples", top_v.len());
    (-slope(&top_v), slope(&bottom_v), mass_ratio)
}

/// Grain–grain friction by material pair: the top block decelerates at μ_f g
/// and, by action–reaction, the bottom block accelerates at μ_f g m_t/m_b
/// (Newton's third law; 5 %). With per-node normals the rim of the contact
/// patch ploughs (`ContactNormal::Node`): checked above 1.1 μ_f g, as its
/// documentation says.
#[test]
fn block_slides_on_block_with_the_pair_friction() {
    let mu = 0.3;
    let (a_top, a_bottom, ratio) = block_on_block(mu, ContactNormal::Pair);
    println!(
        "pair normal: top decelerates at {a_top:.4} (μg = {:.4}); bottom accelerates at {a_bottom:.4} \
         (μg m_t/m_b = {:.4})",
        mu * G,
        mu * G * ratio
    );
    assert!((a_top / (mu * G) - 1.0).abs() < 0.05);
    assert!((a_bottom / (mu * G * ratio) - 1.0).abs() < 0.05);
    let (a_top, a_bottom, _) = block_on_block(mu, ContactNormal::Node);
    println!("node normals: top {:.3} μg, bottom {:.3} μg m_t/m_b", a_top / (mu * G), a_bottom / (mu * G * ratio));
    assert!(a_top > 1.1 * mu * G, "node normals: top block at {:.3} μg", a_top / (mu * G));
}
