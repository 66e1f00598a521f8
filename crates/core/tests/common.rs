//! Shared builders for the core's verification tests.
#![allow(dead_code)]

use softgrain_core::contact::{Detection, Wall};
use softgrain_core::grain::{Grain, MaterialPoints};
use softgrain_core::grid::{Grid, Mat2, Vec2};
use softgrain_core::implicit::{Kinematics, NewtonParams};
use softgrain_core::material::{Hyperelastic, Lame, Material, NeoHookean, Tensor2};
use softgrain_core::step::{Model, StepParams};

pub const RHO: f64 = 990.0;

pub fn neo_hookean(lambda: f64, mu: f64) -> Material {
    Material::NeoHookean(NeoHookean(Lame { lambda, mu }))
}

/// The default step parameters with standard (not F-bar) kinematics and the
/// gap rule's contact nodes, so that the tests check the plain bilinear MPM
/// (`Grid::new`) unless they ask for F-bar or point contacts.
pub fn params(dt: f64) -> StepParams {
    StepParams { kinematics: Kinematics::Standard, detection: Detection::Gap, ..StepParams::with_dt(dt) }
}

/// The §6.1 set-up: a disk of diameter `d` resting on a fixed bottom wall at
/// y = 0 and touching a top wall at y = d that moves down at `speed`.
pub fn compression(d: f64, h: f64, ppc: usize, material: Material, speed: f64) -> Model {
    let grid = Grid::new(Vec2::zeros(), h);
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
        b: vec![Mat2::zeros(); n],
        f: vec![Tensor2::identity(); n],
        vol0: vec![dx * dx; n],
        mass: vec![density * dx * dx; n],
    };
    Grain { material, material_id: 0, points, surface: Vec::new() }
}

/// Newton tolerances far below the defaults, for tests that compare with
/// round-off-level references.
pub fn tight_newton() -> NewtonParams {
    NewtonParams {
        tol_displacement: 1e-9,
        tol_energy: 1e-18,
        tol_residual: 1e-9,
        max_iterations: 30,
        ..NewtonParams::default()
    }
}

/// Largest Frobenius norm of the first Piola stress over a grain's points.
pub fn max_stress(grain: &Grain) -> f64 {
    grain.points.f.iter().map(|f| grain.material.first_piola(f).norm()).fold(0.0, f64::max)
}

/// `rows` rows of `per_row` disks of diameter `d` (3 MPa, 1.5 MPa Neo-Hookean,
/// rings layout, h = d / `cells_per_d`) in hexagonal order, 1 µm apart, in a
/// box of four walls with Coulomb coefficient `friction` (also between the
/// grains), the top wall `headroom` above the top row, coming down at 2 m/s.
pub fn hex_stack(rows: usize, per_row: usize, d: f64, cells_per_d: f64, friction: f64, headroom: f64) -> Model {
    let gap = 1e-6;
    let pitch = d + gap;
    let rise = pitch * 3f64.sqrt() / 2.0;
    let h = d / cells_per_d;
    let mut grains = Vec::new();
    for row in 0..rows {
        for k in 0..per_row {
            let x = 0.5 * d + 0.5 * pitch * (row % 2) as f64 + k as f64 * pitch;
            let c = Vec2::new(x, 0.5 * d + row as f64 * rise);
            grains.push(Grain::disk_rings(c, d, h, 2, RHO, Vec2::zeros(), neo_hookean(3e6, 1.5e6)));
        }
    }
    let width = (per_row - 1) as f64 * pitch + 0.5 * pitch + d + gap;
    let height = (rows - 1) as f64 * rise + d + headroom;
    let wall = |name: &str, point: Vec2, normal: Vec2, velocity: Vec2| Wall {
        name: name.into(),
        point,
        normal,
        velocity,
        friction,
    };
    let walls = vec![
        wall("bottom", Vec2::zeros(), Vec2::new(0.0, 1.0), Vec2::zeros()),
        wall("left", Vec2::zeros(), Vec2::new(1.0, 0.0), Vec2::zeros()),
        wall("right", Vec2::new(width, 0.0), Vec2::new(-1.0, 0.0), Vec2::zeros()),
        wall("top", Vec2::new(0.0, height), Vec2::new(0.0, -1.0), Vec2::new(0.0, -2.0)),
    ];
    let mut model = Model::new(Grid::new(Vec2::zeros(), h), grains, walls);
    model.friction = vec![vec![friction]];
    model
}
