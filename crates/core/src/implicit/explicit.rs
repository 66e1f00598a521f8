//! A plain explicit MPM update (stress → P2G → nodal update → G2P) with the
//! same shape functions and force kernel as the implicit solver: the yardstick
//! the benchmark compares one implicit Newton iteration against.

use super::assembly::{point_internal_force, pulled_gradients};
use crate::grain::Grain;
use crate::grid::{Grid, ShapeFunctions, Vector, Window, MAX_STENCIL, MAX_STENCIL_3D};
use crate::material::{Hyperelastic, Tensor2};

/// One symplectic-Euler step of a free grain (no contact) in D = 2 or 3
/// dimensions: the update-stress-last scheme, FLIP velocities.
pub fn explicit_update<const D: usize>(grain: &mut Grain<D>, grid: &Grid<D>, dt: f64) {
    match (D, grid.shape) {
        (2, ShapeFunctions::Bilinear) => update::<D, 4, MAX_STENCIL>(grain, grid, dt),
        (2, ShapeFunctions::QuadraticBSpline) => update::<D, 9, MAX_STENCIL>(grain, grid, dt),
        (3, ShapeFunctions::Bilinear) => update::<D, 8, MAX_STENCIL_3D>(grain, grid, dt),
        (3, ShapeFunctions::QuadraticBSpline) => update::<D, 27, MAX_STENCIL_3D>(grain, grid, dt),
        _ => unreachable!("grids of 2 or 3 dimensions"),
    }
}

/// `explicit_update` for stencils of N nodes, held in arrays of S.
fn update<const D: usize, const N: usize, const S: usize>(grain: &mut Grain<D>, grid: &Grid<D>, dt: f64) {
    let pts = &mut grain.points;
    let stencils: Vec<_> = pts.x.iter().map(|x| grid.stencil_sized::<S>(x)).collect();
    let window = Window::enclosing(&stencils);
    let zero = Vector::<D>::zeros();
    let (mut mass, mut momentum, mut force) =
        (vec![0.0; window.len()], vec![zero; window.len()], vec![zero; window.len()]);
    for (p, st) in stencils.iter().enumerate() {
        let pi = grain.material.first_piola(&pts.f[p]);
        // Pulled back to t_n with F_inc = I, the force kernel is f_i = −V⁰ Π Fᵀ∇N_i.
        let g = pulled_gradients::<D, N, S>(&pts.f[p], &st.grad);
        let fp = point_internal_force(&pi.fixed_view::<D, D>(0, 0).into_owned(), &g, pts.vol0[p]);
        for k in 0..N {
            let l = window.local(st.node(k)).expect("stencil inside its window");
            mass[l] += pts.mass[p] * st.n[k];
            momentum[l] += pts.v[p] * (pts.mass[p] * st.n[k]);
            force[l] += fp[k];
        }
    }
    let dv: Vec<Vector<D>> =
        (0..window.len()).map(|l| if mass[l] > 0.0 { force[l] * (dt / mass[l]) } else { zero }).collect();
    let v_new: Vec<Vector<D>> =
        (0..window.len()).map(|l| if mass[l] > 0.0 { momentum[l] / mass[l] + dv[l] } else { zero }).collect();
    for (p, st) in stencils.iter().enumerate() {
        let mut grad_v = Tensor2::zeros();
        for k in 0..N {
            let l = window.local(st.node(k)).unwrap();
            pts.v[p] += dv[l] * st.n[k];
            pts.x[p] += v_new[l] * (st.n[k] * dt);
            for a in 0..D {
                for b in 0..D {
                    grad_v[(a, b)] += v_new[l][a] * st.grad[k][b];
                }
            }
        }
        pts.f[p] = (Tensor2::identity() + grad_v * dt) * pts.f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Vec3;
    use crate::material::{Lame, Material, NeoHookean};

    fn sphere(velocity: Vec3) -> Grain<3> {
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        Grain::sphere(Vec3::new(0.0013, -0.0007, 0.0021), 0.012, 2e-3, 2, 990.0, velocity, m)
    }

    /// A sphere in uniform motion (3D, both shape functions) stays unstrained
    /// and moves rigidly: after 20 steps F = I and every point has moved by
    /// v t, to the round-off of P2G's mass-weighted averages (1e-12).
    #[test]
    fn a_translating_sphere_stays_unstrained() {
        let v = Vec3::new(0.3, -0.2, 0.5);
        for shape in [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline] {
            let grid = Grid::new(Vec3::zeros(), 2e-3).with_shape(shape);
            let mut g = sphere(v);
            let start = g.points.x.clone();
            let (dt, steps) = (1e-6, 20);
            for _ in 0..steps {
                explicit_update(&mut g, &grid, dt);
            }
            let strain = g.points.f.iter().map(|f| (f - Tensor2::identity()).norm()).fold(0.0, f64::max);
            assert!(strain < 1e-12, "{shape:?}: |F − I| up to {strain:e}");
            let moved = g.points.x.iter().zip(&start).map(|(x, x0)| (x - x0 - v * (dt * steps as f64)).norm());
            let worst = moved.fold(0.0, f64::max);
            assert!(worst < 1e-12 * 0.012, "{shape:?}: off the rigid motion by {worst:e} m");
        }
    }

    /// A sphere released from a uniform compression (F = 0.98 I) springs out
    /// while keeping its momentum and centre of mass: each point's forces on
    /// its nodes sum to zero (Σ ∇N_i = 0), so P2G and the nodal update
    /// conserve momentum, and G2P moves the centre of mass by the grid's
    /// momentum, zero. Round-off against the momentum scale Σ m_p |v_p|.
    #[test]
    fn a_released_sphere_keeps_its_momentum_and_centre() {
        for shape in [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline] {
            let grid = Grid::new(Vec3::zeros(), 2e-3).with_shape(shape);
            let mut g = sphere(Vec3::zeros());
            g.points.f.iter_mut().for_each(|f| *f = Tensor2::identity() * 0.98);
            let c0 = g.center();
            for _ in 0..50 {
                explicit_update(&mut g, &grid, 2e-6);
            }
            let scale: f64 = g.points.v.iter().zip(&g.points.mass).map(|(v, m)| v.norm() * m).sum();
            assert!(scale > 0.0, "{shape:?}: the sphere did not move");
            assert!(g.momentum().norm() < 1e-12 * scale, "{shape:?}: momentum {:e} of {scale:e}", g.momentum().norm());
            let expansion = g.points.f.iter().map(|f| f.determinant()).sum::<f64>() / g.points.len() as f64;
            assert!(expansion > 0.98f64.powi(3), "{shape:?}: the sphere did not spring out");
            assert!((g.center() - c0).norm() < 1e-12 * 0.012, "{shape:?}: centre moved {:e}", (g.center() - c0).norm());
        }
    }
}
