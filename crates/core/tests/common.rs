//! Shared builders for the core's verification tests.
#![allow(dead_code)]

use softgrain_core::contact::Wall;
use softgrain_core::grain::{Grain, MaterialPoints};
use softgrain_core::grid::{Grid, Vec2};
use softgrain_core::implicit::{Kinematics, NewtonParams};
use softgrain_core::material::{Hyperelastic, Lame, Material, NeoHookean, Tensor2};
use softgrain_core::step::{Model, StepParams};

pub const RHO: f64 = 990.0;

pub fn neo_hookean(lambda: f64, mu: f64) -> Material {
    Material::NeoHookean(NeoHookean(Lame { lambda, mu }))
}

/// The default step parameters with standard (not F-bar) kinematics, so that
/// the tests check the plain MPM kinematics unless they ask for F-bar.
pub fn params(dt: f64) -> StepParams {
    StepParams { kinematics: Kinematics::Standard, ..StepParams::with_dt(dt) }
}

/// The §6.1 set-up: a disk of diameter `d` resting on a fixed bottom wall at
/// y = 0 and touching a top wall at y = d that moves down at `speed`.
pub fn compression(d: f64, h: f64, ppc: usize, material: Material, speed: f64) -> Model {
    let grid = Grid { origin: Vec2::zeros(), h };
    let grain = Grain::disk(Vec2::new(0.0, 0.5 * d), d, h, ppc, RHO, Vec2::zeros(), material);
    let walls = vec![
        Wall {
            name: "bottom".into(),
            point: Vec2::zeros(),
            normal: Vec2::new(0.0, 1.0),
            velocity: Vec2::zeros(),
            friction: 0.0,
        },
        Wall {
            name: "top".into(),
            point: Vec2::new(0.0, d),
            normal: Vec2::new(0.0, -1.0),
            velocity: Vec2::new(0.0, -speed),
            friction: 0.0,
        },
    ];
    Model::new(grid, vec![grain], walls)
}

pub fn linear_elastic(lambda: f64, mu: f64) -> Material {
    Material::LinearElastic(softgrain_core::material::LinearElastic(Lame { lambda, mu }))
}

/// A rectangular block of `nx × ny` whole cells of the common grid (origin 0,
/// spacing `h`) whose lower-left node is `lower`: every cell holds `ppc × ppc`
/// material points at its sub-cell centres (for ppc = 2 at h/4 and 3h/4: a
/// midpoint rule, exact for integrands linear in each direction),
/// at rest, unstrained, of volume (h/ppc)² and mass ρ (h/ppc)².
pub fn block(lower: [i64; 2], nx: usize, ny: usize, h: f64, ppc: usize, density: f64, material: Material) -> Grain {
    let dx = h / ppc as f64;
    let mut x = Vec::new();
    for j in 0..ny * ppc {
        for i in 0..nx * ppc {
            x.push(Vec2::new(lower[0] as f64 * h + (i as f64 + 0.5) * dx, lower[1] as f64 * h + (j as f64 + 0.5) * dx));
        }
    }
    let n = x.len();
    let points = MaterialPoints {
        x,
        v: vec![Vec2::zeros(); n],
        f: vec![Tensor2::identity(); n],
        vol0: vec![dx * dx; n],
        mass: vec![density * dx * dx; n],
    };
    Grain { material, material_id: 0, points }
}

/// Newton tolerances far below the defaults, for tests that compare with
/// round-off-level references.
pub fn tight_newton() -> NewtonParams {
    NewtonParams { tol_displacement: 1e-9, tol_energy: 1e-18, tol_residual: 1e-9, max_iterations: 30 }
}

/// Largest Frobenius norm of the first Piola stress over a grain's points.
pub fn max_stress(grain: &Grain) -> f64 {
    grain.points.f.iter().map(|f| grain.material.first_piola(f).norm()).fold(0.0, f64::max)
}
