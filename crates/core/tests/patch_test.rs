//! Patch tests of the grid–point transfers and of the internal force.
//!
//! References: (1) bilinear shape functions reproduce linear fields exactly,
//! so a nodal displacement u_i = (A − I) x_i imposes the homogeneous
//! deformation F = A on every material point (and x ← A x), and each point's
//! stress is the material's analytic Π(A), written out here independently of
//! the library's laws; (2) equilibrium of a uniformly stressed patch: with a
//! homogeneous stress the internal force f_int,i = −∫ σ ∇N_i da vanishes at
//! every interior node and equals −σ ∮ N_i n ds (the consistent nodal
//! traction) at boundary nodes — exactly, because the 2×2 points per cell at
//! the sub-cell centres are a midpoint rule, exact for integrands linear in
//! each direction such as ∇N_i over whole cells.

mod common;

use common::*;
use nalgebra::Matrix2;
use softgrain_core::grid::{Grid, Vec2, MAX_STENCIL};
use softgrain_core::implicit::{GrainSystem, Kinematics, NewtonParams};
use softgrain_core::material::{Hyperelastic, Lame, Material, SaintVenantKirchhoff, Tensor2};

const H: f64 = 2e-3;
const LAME: Lame = Lame { lambda: 3e6, mu: 1.5e6 };
/// Block of NX × NY whole cells whose lower-left node is LOWER.
const LOWER: [i64; 2] = [-3, 2];
const NX: usize = 6;
const NY: usize = 4;

/// A finite, non-symmetric plane-strain deformation (stretch, shear and a
/// rotation of ~0.1 rad; J ≈ 1.06).
fn imposed() -> Matrix2<f64> {
    Matrix2::new(1.12, -0.08, 0.15, 0.95)
}

fn to3(a: &Matrix2<f64>) -> Tensor2 {
    Tensor2::new(a[(0, 0)], a[(0, 1)], 0.0, a[(1, 0)], a[(1, 1)], 0.0, 0.0, 0.0, 1.0)
}

/// Analytic in-plane Π(F) of each law for plane strain (F₃₃ = 1), from the
/// textbook formulas, not from the library:
/// Neo-Hookean Π = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ; SVK Π = F(λ tr γ I + 2μ γ) with
/// the 3D trace tr γ = ½(tr FᵀF − 2) (γ₃₃ = 0); Hooke σ = λ tr ε I + 2μ ε.
fn analytic_piola(law: &str, f: &Matrix2<f64>) -> Matrix2<f64> {
    let Lame { lambda, mu } = LAME;
    let i2 = Matrix2::identity();
    match law {
        "nh" => {
            let j = f.determinant();
            let f_inv_t = Matrix2::new(f[(1, 1)], -f[(1, 0)], -f[(0, 1)], f[(0, 0)]) / j;
            (f - f_inv_t) * mu + f_inv_t * (lambda * j.ln())
        }
        "svk" => {
            let g = (f.transpose() * f - i2) * 0.5;
            f * (i2 * (lambda * g.trace()) + g * (2.0 * mu))
        }
        "linear" => {
            let e = (f + f.transpose()) * 0.5 - i2;
            i2 * (lambda * e.trace()) + e * (2.0 * mu)
        }
        _ => unreachable!(),
    }
}

fn material(law: &str) -> Material {
    match law {
        "nh" => neo_hookean(LAME.lambda, LAME.mu),
        "svk" => Material::SaintVenantKirchhoff(SaintVenantKirchhoff(LAME)),
        "linear" => linear_elastic(LAME.lambda, LAME.mu),
        _ => unreachable!(),
    }
}

/// Imposes u_i = (A − I) x_i on the grid of an unstrained block at rest and
/// runs G2P. Round-off: F_inc sums 4 products u_i ∇N_i of size |A − I| |x|/h
/// ≈ 0.15 × 0.01 / 2e-3 ≈ 1, so its error is a few ε ≈ 1e-15; positions are
/// sums of size 1e-2 m (error ~1e-18 m); stresses inherit the F error times
/// the stiffness: ‖δΠ‖ ≲ (λ + 2μ) 1e-15. Tolerances: 1e-13 on F, 1e-15 m on
/// x, 1e-12 relative on Π and on the point velocities, 1e-12 on the volume.
/// F-bar must pass the same test: a homogeneous deformation has the same ΔJ
/// at every point, so the cell average changes nothing (β = 1 to round-off).
#[test]
fn imposed_affine_displacement_gives_homogeneous_f_and_analytic_stress() {
    let a = imposed();
    let grid = Grid::new(Vec2::zeros(), H);
    let dt = 1e-5;
    for (kinematics, law) in
        [Kinematics::Standard, Kinematics::FBar].into_iter().flat_map(|k| ["nh", "svk", "linear"].map(|l| (k, l)))
    {
        let mut grain = block(LOWER, NX, NY, H, 2, RHO, material(law));
        let before = grain.clone();
        let mut system =
            GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_kinematics(kinematics, &grain);
        assert_eq!(system.nodes.len(), (NX + 1) * (NY + 1), "every node of the block is active");
        for (u, node) in system.u.iter_mut().zip(&system.nodes) {
            let x = grid.node_position(*node);
            *u = (a - Matrix2::identity()) * x;
        }
        system.update_points(&mut grain, &grid, dt);
        let pi_exact = analytic_piola(law, &a);
        for p in 0..grain.points.len() {
            let f = grain.points.f[p];
            assert!((f - to3(&a)).norm() < 1e-13, "{law}: point {p}: F = {f} ≠ A");
            let x0 = before.points.x[p];
            assert!((grain.points.x[p] - a * x0).norm() < 1e-15, "{law}: point {p} not at A x");
            let v_exact = (a - Matrix2::identity()) * x0 / dt;
            assert!((grain.points.v[p] - v_exact).norm() < 1e-12 * v_exact.norm().max(1.0));
            let pi = grain.material.first_piola(&f);
            let pi2 = Matrix2::new(pi[(0, 0)], pi[(0, 1)], pi[(1, 0)], pi[(1, 1)]);
            assert!(
                (pi2 - pi_exact).norm() < 1e-12 * pi_exact.norm(),
                "{law}: point {p}: Π = {pi2} vs analytic {pi_exact}"
            );
        }
        let area = (NX * NY) as f64 * H * H;
        assert!((grain.volume() - a.determinant() * area).abs() < 1e-12 * area, "{law}: volume ≠ J × area");
    }
}

/// Consistent traction ∮ N_i n ds of the block's boundary at node (i, j) of
/// the block (0 ≤ i ≤ NX, 0 ≤ j ≤ NY): h n on an edge, (h/2)(n₁ + n₂) at a
/// corner, 0 inside.
fn boundary_integral(i: usize, j: usize) -> Vec2 {
    let w = |k: usize, n: usize| if k == 0 || k == n { 0.5 * H } else { H };
    let side = |k: usize, n: usize| (k == n) as i32 as f64 - (k == 0) as i32 as f64;
    Vec2::new(side(i, NX) * w(j, NY), side(j, NY) * w(i, NX))
}

/// ‖R(u = 0)‖ for a pre-stressed block at rest with contact forces `f_c`:
/// with v = 0 and u = 0 the inertia vanishes, so R = f_int(0) + f_c. It is
/// the first record of the Newton history; an empty history means R was at
/// the solver's round-off exit: ‖R‖ ≤ 1e3 ε times the size of R's terms
/// before they cancel, here ‖f_c‖ + ‖Σ_p |f_p|‖ ≈ 6 ‖f_c‖ (an interior node
/// sums 16 point forces of ~‖σ‖h/4), so ‖R‖ ≲ 1.4e-12 ‖f_c‖.
fn residual_at_rest(system: &mut GrainSystem, grain: &softgrain_core::grain::Grain, f_c: &[Vec2]) -> Option<f64> {
    let zero = vec![Vec2::zeros(); system.nodes.len()];
    let once = NewtonParams { max_iterations: 1, ..NewtonParams::default() };
    let history = match system.solve(grain, 1.0, &zero, f_c, &once) {
        Ok(h) => h,
        Err(softgrain_core::error::SolverError::NewtonNotConverged { history, .. }) => history,
        Err(e) => panic!("{e}"),
    };
    history.first().map(|r| r.residual_norm)
}

/// Equilibrium of a uniformly stressed patch: points at the sub-cell centres of
/// whole cells in the current configuration, all carrying F_n = A (so
/// V⁰ = (h/2)²/J), at rest. The internal force must be −σ ∮ N_i n ds with
/// σ = Π Aᵀ/J the Cauchy stress: zero at all interior nodes. Probe: contact
/// forces f_c = +σ ∮ N_i n ds must cancel f_int exactly (‖R‖ at round-off:
/// sums of 16 point forces of size ‖σ‖ h/4; tolerance 1e-11 of ‖f_c‖, above
/// the solver's round-off exit, ~1e-12 ‖f_c‖, and ten decades below the
/// error of any wrong term). As a control, with f_c = 0 the residual must
/// equal ‖σ ∮ N n‖ (relative 1e-12), which also shows the probe sees f_int.
#[test]
fn uniformly_stressed_patch_is_in_equilibrium_inside() {
    let a = imposed();
    let j = a.determinant();
    let grid = Grid::new(Vec2::zeros(), H);
    for law in ["nh", "svk", "linear"] {
        let mut grain = block(LOWER, NX, NY, H, 2, RHO, material(law));
        for p in 0..grain.points.len() {
            grain.points.f[p] = to3(&a);
            grain.points.vol0[p] /= j;
            grain.points.mass[p] /= j;
        }
        let sigma = analytic_piola(law, &a) * a.transpose() / j;
        let mut system = GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap();
        let traction: Vec<Vec2> = system
            .nodes
            .iter()
            .map(|n| {
                let (i, jj) = ((n[0] - LOWER[0]) as usize, (n[1] - LOWER[1]) as usize);
                sigma * boundary_integral(i, jj)
            })
            .collect();
        let norm = traction.iter().map(|t| t.norm_squared()).sum::<f64>().sqrt();
        let balanced = residual_at_rest(&mut system, &grain, &traction);
        match balanced {
            Some(r) => println!("{law}: ‖f_int + σ∮Nn‖ = {r:.2e}, ‖σ∮Nn‖ = {norm:.3e}"),
            None => println!(
                "{law}: ‖f_int + σ∮Nn‖ below the solver's round-off exit (~1e-12 ‖σ∮Nn‖ = {:.1e})",
                1e-12 * norm
            ),
        }
        // No history: R was below the round-off exit, within the bound.
        let balanced = balanced.unwrap_or(0.0);
        assert!(balanced < 1e-11 * norm, "{law}: patch not in equilibrium: ‖R‖ = {balanced:.3e} vs ‖f_c‖ = {norm:.3e}");
        let mut system = GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap();
        let zero = vec![Vec2::zeros(); system.nodes.len()];
        let bare = residual_at_rest(&mut system, &grain, &zero).expect("an unbalanced patch has a residual");
        assert!((bare - norm).abs() < 1e-12 * norm, "{law}: ‖f_int‖ = {bare:.6e}, analytic {norm:.6e}");
    }
}
