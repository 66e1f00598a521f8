//! Grain–grain contact in a column under gravity and in a slow approach.
//!
//! References and tolerances are stated per test.

mod common;

use common::*;
use softgrain_core::contact::{Body, Detection, Wall};
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::step::{Model, StepParams};

const D: f64 = 0.01;
const H: f64 = 1e-3;
const G: f64 = 9.81;

fn wall(name: &str, point: Vec2, normal: Vec2) -> Wall {
    Wall { name: name.into(), point, normal, velocity: Vec2::zeros(), friction: 0.0 }
}

/// Three disks stacked on a bottom wall at y = 0 between two side walls,
/// each 0.1 mm above the one below, off the grid's node lines.
fn column() -> Model {
    let x = 0.37 * H;
    let grains = (0..3)
        .map(|k| {
            let y = 0.5 * D + 1e-4 + k as f64 * (D + 1e-4);
            Grain::disk_rings(Vec2::new(x, y), D, H, 2, RHO, Vec2::zeros(), neo_hookean(3e6, 1.5e6))
        })
        .collect();
    let walls = vec![
        wall("bottom", Vec2::zeros(), Vec2::new(0.0, 1.0)),
        wall("left", Vec2::new(x - 0.5 * D - 2e-4, 0.0), Vec2::new(1.0, 0.0)),
        wall("right", Vec2::new(x + 0.5 * D + 2e-4, 0.0), Vec2::new(-1.0, 0.0)),
    ];
    Model::new(Grid::new(Vec2::zeros(), H), grains, walls)
}

/// A column at rest under gravity carries its weight on the bottom wall.
///
/// Reference: statics, F_bottom = Σ m g; Δt = 1 ms is 8× the disks' elastic
/// time D/c, so the implicit step damps the fall and the column comes to
/// rest; the time mean over the last 50 ms differs from the weight by the
/// momentum change over the window, which is small once at rest: 1 %.
///
/// Reference (every step): action–reaction. Σ_grains Δp = Δt (Σ m g −
/// Σ_walls F_wall) holds to round-off only if every grain–grain force acts
/// on both grains with opposite signs: 1e-9 of the weight impulse, the
/// Newton residual guard.
#[test]
fn column_under_gravity_rests_on_the_bottom_wall() {
    let mut model = column();
    let dt = 1e-3;
    let params = StepParams { gravity: Vec2::new(0.0, -G), detection: Detection::Gap, ..StepParams::with_dt(dt) };
    let weight: f64 = model.grains.iter().map(|g| g.mass() * G).sum();
    let mut cache = Vec::new();
    let (mut mean_bottom, mut samples, mut worst_balance, mut grain_pairs) = (0.0, 0, 0.0f64, 0);
    let momentum = |m: &Model| -> Vec2 { m.grains.iter().map(Grain::momentum).sum() };
    for step in 1..=300 {
        let p0 = momentum(&model);
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let walls: Vec2 = report.wall_forces.iter().sum();
        let impulse = (Vec2::new(0.0, -weight) - walls) * dt;
        worst_balance = worst_balance.max((momentum(&model) - p0 - impulse).norm() / (weight * dt));
        if step > 250 {
            mean_bottom += report.wall_forces[0].y / 50.0;
            samples += 1;
            grain_pairs = grain_pairs.max(report.grain_contacts);
        }
    }
    let side = model.contacts.iter().filter(|c| matches!(c.beta, Body::Wall(1 | 2))).count();
    println!(
        "bottom wall {:.6} N/m against weight {weight:.6} N/m ({samples} steps); momentum balance {worst_balance:.2e}; \
         {grain_pairs} grain pairs in contact; {side} side-wall contact nodes",
        -mean_bottom
    );
    assert!(((-mean_bottom) / weight - 1.0).abs() < 0.01, "bottom wall {:.6} against {weight:.6}", -mean_bottom);
    assert!(worst_balance < 1e-9, "momentum balance off by {worst_balance:.3e} of the weight impulse");
    assert_eq!(grain_pairs, 2, "the three disks touch pairwise");
}

/// The gap between the two disks' material (point centres ± half-sizes
/// along the x-axis) when their contact first carries a force, for two
/// disks approaching at 2 × 0.1 m/s with Δt = 10 µs (2 µm per step).
fn activation_gap(detection: Detection) -> f64 {
    let (v, y) = (0.1, 0.29 * H);
    let disk =
        |x: f64, v: f64| Grain::disk_rings(Vec2::new(x, y), D, H, 2, RHO, Vec2::new(v, 0.0), neo_hookean(3e6, 1.5e6));
    let x0 = 0.5 * D + 1.25 * H + 0.013 * H;
    let mut model = Model::new(Grid::new(Vec2::zeros(), H), vec![disk(-x0, v), disk(x0, -v)], Vec::new());
    let params = StepParams { detection, ..StepParams::with_dt(1e-5) };
    let mut cache = Vec::new();
    let surface_gap = |m: &Model| {
        let extent = |g: &Grain, side: f64| {
            let p = &g.points;
            (0..p.len())
                .map(|i| side * p.x[i].x + 0.5 * (p.vol0[i] * p.f[i].determinant()).sqrt())
                .fold(f64::MIN, f64::max)
        };
        -extent(&m.grains[1], -1.0) - extent(&m.grains[0], 1.0)
    };
    for step in 1..=2000 {
        let before = surface_gap(&model);
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        if report.active_contact_nodes > 0 {
            return before;
        }
    }
    panic!("no contact in 2000 steps");
}

/// Contact activation distance against what `Detection` documents: the
/// paper's node rule acts as soon as both grains have mass at a node, up to
/// two cells before the material touches (each grain's mass reaches one
/// cell beyond its points); the gap rule acts when the material touches,
/// within the approach of one step (2 µm here) of a zero gap.
#[test]
fn contact_activation_distance() {
    let node = activation_gap(Detection::Node);
    let gap = activation_gap(Detection::Gap);
    println!("activation gap: node rule {:.3} h, gap rule {:.4} h", node / H, gap / H);
    assert!(node > 0.5 * H && node <= 2.0 * H, "node rule at {:.3} h", node / H);
    assert!(gap.abs() <= 2e-6 + 1e-12, "gap rule at {gap:.3e} m");
}

/// A model continued from a copy of its state with no solver cache (what a
/// restart from a checkpoint has) follows the uninterrupted run bit for bit:
/// the cache only saves symbolic analyses, and no step reuses the previous
/// step's factorisation. Reference: equality of every float.
#[test]
fn continuing_without_the_cache_is_bitwise_identical() {
    let mut model = column();
    let params = StepParams { gravity: Vec2::new(0.0, -G), detection: Detection::Gap, ..StepParams::with_dt(1e-3) };
    let mut cache = Vec::new();
    for _ in 0..40 {
        model.step(&params, &mut cache).unwrap();
    }
    let mut restarted = model.clone();
    let mut fresh = Vec::new();
    for step in 0..40 {
        let a = model.step(&params, &mut cache).unwrap();
        let b = restarted.step(&params, &mut fresh).unwrap();
        assert_eq!(a.wall_forces, b.wall_forces, "wall forces differ {step} steps after the restart");
    }
    assert_eq!(model.grains, restarted.grains);
    assert_eq!(model.contacts, restarted.contacts);
}

/// Newton's line search: the hexagonal 30-disk stack of benchmarks/contact.py
/// (D = 3 mm, h = D/10, λ = 3 MPa) hit by a top wall at the paper's 2 m/s
/// with Δt = 1 µs. Without halving the increments whose residual grows, a
/// top-row grain's Newton cycles (‖R‖ 8e2 → 1.5e3 …) and fails at step 19.
/// Reference: the step must converge (the solver's own criteria).
#[test]
fn stack_hit_at_two_metres_per_second_converges() {
    let mut model = hex_stack(6, 5, 3e-3, 10.0, 0.0, 1e-6);
    let params = StepParams { detection: Detection::Gap, ..StepParams::with_dt(1e-6) };
    let mut cache = Vec::new();
    for step in 1..=25 {
        model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
    }
}
