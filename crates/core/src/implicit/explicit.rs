//! A plain explicit MPM update (stress → P2G → nodal update → G2P) with the
//! same shape functions and force kernel as the implicit solver: the yardstick
//! the benchmark compares one implicit Newton iteration against.

use super::assembly::{point_internal_force, pulled_gradients};
use crate::grain::Grain;
use crate::grid::{Grid, ShapeFunctions, Vec2, Window};
use crate::material::{Hyperelastic, Tensor2};

/// One symplectic-Euler step of a free grain (no contact): the update-stress-
/// last scheme, FLIP velocities.
pub fn explicit_update(grain: &mut Grain, grid: &Grid, dt: f64) {
    match grid.shape {
        ShapeFunctions::Bilinear => update::<4>(grain, grid, dt),
        ShapeFunctions::QuadraticBSpline => update::<9>(grain, grid, dt),
    }
}

/// `explicit_update` for stencils of N nodes.
fn update<const N: usize>(grain: &mut Grain, grid: &Grid, dt: f64) {
    let pts = &mut grain.points;
    let stencils: Vec<_> = pts.x.iter().map(|x| grid.stencil(x)).collect();
    let window = Window::enclosing(&stencils);
    let (mut mass, mut momentum, mut force) =
        (vec![0.0; window.len()], vec![Vec2::zeros(); window.len()], vec![Vec2::zeros(); window.len()]);
    for (p, st) in stencils.iter().enumerate() {
        let pi = grain.material.first_piola(&pts.f[p]);
        // Pulled back to t_n with F_inc = I, the force kernel is f_i = −V⁰ Π Fᵀ∇N_i.
        let g = pulled_gradients::<N>(&pts.f[p], &st.grad);
        let fp = point_internal_force(&pi.fixed_view::<2, 2>(0, 0).into_owned(), &g, pts.vol0[p]);
        for k in 0..N {
            let l = window.local(st.node(k)).expect("stencil inside its window");
            mass[l] += pts.mass[p] * st.n[k];
            momentum[l] += pts.v[p] * (pts.mass[p] * st.n[k]);
            force[l] += fp[k];
        }
    }
    let dv: Vec<Vec2> =
        (0..window.len()).map(|l| if mass[l] > 0.0 { force[l] * (dt / mass[l]) } else { Vec2::zeros() }).collect();
    let v_new: Vec<Vec2> =
        (0..window.len()).map(|l| if mass[l] > 0.0 { momentum[l] / mass[l] + dv[l] } else { Vec2::zeros() }).collect();
    for (p, st) in stencils.iter().enumerate() {
        let mut grad_v = Tensor2::zeros();
        for k in 0..N {
            let l = window.local(st.node(k)).unwrap();
            pts.v[p] += dv[l] * st.n[k];
            pts.x[p] += v_new[l] * (st.n[k] * dt);
            for (a, b) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                grad_v[(a, b)] += v_new[l][a] * st.grad[k][b];
            }
        }
        pts.f[p] = (Tensor2::identity() + grad_v * dt) * pts.f[p];
    }
}
