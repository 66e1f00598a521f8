//! Newton iteration on a grain's nodal displacement (eqs. 14–16, A.2–A.4).
//!
//! Backward Euler for one grain with its external and contact forces fixed is
//! the minimisation of the incremental potential
//! E(u) = Σ_i m_i |u_i − Δt v_i|² / (2Δt²) + Σ_p V⁰_p W(F_p(u)) − (f_ext + f_c)·u,
//! whose gradient is −R (Gast et al. 2015; Wang et al. 2020); a quasi-static
//! step takes v_i = 0 there (`Integrator`). The θ-method's step
//! (`GrainSystem::theta`) is the same with θΔt for Δt in the inertia's
//! denominator, the forces (f_ext + f_c + (1 − θ) f_n)/θ, and the constant
//! Δt (1 − θ)/θ f_c·v_n, which makes ∂E/∂f_c at the minimum −Δt v_{n+1}, as
//! backward Euler's is, for the contact update's dual function. Each Newton
//! increment is therefore a descent direction of E whenever K is positive
//! definite, and the line search accepts a step only when E decreases
//! (Armijo), which makes every iteration progress however large Δt is. Where
//! K is not positive definite (its Cholesky factorisation fails), the
//! direction comes from K with each point's block projected to positive
//! semi-definite (Teran et al. 2005): with M/Δt² added that is positive
//! definite, so its direction descends too. An iteration that follows a fast
//! one may reuse the last factorisation instead (a chord step,
//! `NewtonParams::reuse_contraction`): that K was positive definite, so its
//! direction descends E as well, and the line search guards E as for a
//! Newton step. Where E cannot resolve the decrease (a grain re-solved under
//! contact forces that changed by a relative 1e-6 starts there), the line
//! search takes either step whole; what then checks a chord step is what
//! checks a Newton step: the residual guard of eq. (16), and the next
//! iteration, which refreshes K unless ‖R‖ fell below `reuse_contraction`
//! of its last value.

use super::assembly::{
    add_point_stiffness, add_scaled_upper, gradient_rows, mirror_upper, point_internal_force, project_positive,
};
use super::fbar;
use super::{since, Deformed, GrainSystem, Integrator};
use crate::dimension::{Dimension, Space};
use crate::error::{NewtonRecord, SolverError};
use crate::grain::Grain;
use crate::grid::{Grid, Restrict, Vec2, Vector};
use crate::material::{Hyperelastic, PlaneResponse, PointResponse, Tensor2};
use std::time::Instant;

/// Tolerances of eq. (16) and the residual guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonParams {
    /// ε₁: C1 = ‖Δu^k‖ / max_k ‖Δu^k‖ < ε₁.
    pub tol_displacement: f64,
    /// ε₂: C2 = |Δu^k·R^k| / |Δu¹·R¹| < ε₂.
    pub tol_energy: f64,
    /// Guard: ‖R^k‖ < ε_R × (the size of the terms of R at the first iterate),
    /// so that C1 and C2 cannot accept a step whose forces do not balance.
    pub tol_residual: f64,
    pub max_iterations: usize,
    /// A Newton iteration reuses the last factorisation of the step (a chord
    /// step: no tangent assembled or factorised) while the previous
    /// iteration cut ‖R‖ below this fraction, in the first half of
    /// `max_iterations`; 0 refreshes K at every iteration (plain Newton,
    /// quadratic near the solution). The old K still contracts fast there,
    /// and a Newton iteration costs mostly its tangent and factorisation:
    /// most solves of a coupled step are re-solves under slightly changed
    /// contact forces, which the last K settles in one or two chord steps.
    pub reuse_contraction: f64,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            tol_displacement: 1e-6,
            tol_energy: 1e-10,
            tol_residual: 1e-8,
            max_iterations: 25,
            reuse_contraction: 0.25,
        }
    }
}

/// Σ_p V⁰_p (WF̄_p):𝔸_p:(WF̄_p), W the unit rotation of the plane: the
/// curvature of the stored energy along the step's rotation
/// (`GrainSystem::rotation_limit`), with each point's response.
fn rotation_curvature(vol0: &[f64], deformed: &Deformed, response: &Response) -> f64 {
    (0..vol0.len()).map(|p| vol0[p] * rotation_quadratic(&deformed.f_new[p], &response.stress_and_tangent[p])).sum()
}

/// (WF):𝔸:(WF) at one point, over the in-plane rows r = 2a + D of `PlaneResponse`.
fn rotation_quadratic(f: &Tensor2, plane: &PlaneResponse) -> f64 {
    // (WF)_aD = Σ_b W_ab F_bD with W = [[0, −1], [1, 0]].
    let wf = [-f[(1, 0)], -f[(1, 1)], f[(0, 0)], f[(0, 1)]];
    (0..4).map(|r| (0..4).map(|s| wf[r] * plane.a[r][s] * wf[s]).sum::<f64>()).sum()
}

/// Halvings of the line search (an inverted point counts as E = ∞).
const MAX_HALVINGS: usize = 30;

/// Armijo's sufficient-decrease constant: E(u + αΔu) ≤ E(u) − c α Δu·R.
const ARMIJO: f64 = 1e-4;

/// Shifts K + τ M/Δt² of the projected K tried, τ = 10^k, should it fail to
/// factorise or descend (round-off); past them the direction is the
/// mass-scaled residual.
const MAX_SHIFTS: i32 = 8;

/// Rounding of Π relative to |𝔸| |F| (a few ε; see `residual`).
const STRESS_ROUND_OFF: f64 = 10.0 * f64::EPSILON;

/// Which stiffness `stiffness` assembles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tangent {
    /// K = −∂R/∂u.
    Consistent,
    /// Each point's block projected to positive semi-definite.
    Projected,
}

/// Derivatives of the volume changes for F-bar (see `jacobian_derivatives`).
#[derive(Default)]
struct JacobianDerivatives {
    /// h_p per point and H̄_c per cell, 2n values each.
    h: Vec<f64>,
    h_bar: Vec<f64>,
}

/// The material's response at each point of an iterate: Π and 𝔸 = ∂Π/∂F,
/// and with F-bar the volume changes' derivatives. The residual computes it
/// and the tangent at the same iterate reuses it.
struct Response<const D: usize = 2>
where
    Space<D>: Dimension<D>,
{
    stress_and_tangent: Vec<<Space<D> as Dimension<D>>::Response>,
    jacobian: JacobianDerivatives,
}

/// An iterate of Newton: the deformation of its u, E there and E's
/// round-off scale.
struct Iterate {
    deformed: Deformed,
    /// Σ_p V⁰_p W(F_p) and its round-off scale: E less its nodal terms,
    /// which the forces enter (`GrainSystem::energy`).
    stored: (f64, f64),
    energy: f64,
    energy_scale: f64,
}

/// What the residual computes from an iterate's deformation alone: the
/// material's response and each active node's internal force f_int, with the
/// sums of |point contributions| and of their stiffness-weighted rounding
/// that make R's round-off scale (`Scales`).
struct Internal<const D: usize = 2>
where
    Space<D>: Dimension<D>,
{
    response: Response<D>,
    f_int: Vec<Vector<D>>,
    f_abs: Vec<Vector<D>>,
    f_stiff: Vec<f64>,
}

/// The last solve's solution u and what Newton had computed there that does
/// not depend on the forces: the next solve of the coupled iteration mostly
/// starts from that u under changed contact forces, and then needs only the
/// nodal terms of E and R anew.
pub(crate) struct Settled<const D: usize = 2>
where
    Space<D>: Dimension<D>,
{
    u: Vec<Vector<D>>,
    at: Iterate,
    internal: Internal<D>,
}

/// Whether two displacements are the same to the bit.
fn same_bits<const D: usize>(a: &[Vector<D>], b: &[Vector<D>]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits()))
}

/// The references of eq. (16) and of the residual guard within one step.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Reference {
    /// max_k ‖Δu^k‖ so far.
    increment: f64,
    /// |Δu¹·R¹|.
    energy: f64,
    /// Size of the terms of R at the step's first iterate (the guard uses
    /// the larger of this and the current size: contact forces found later
    /// in the step are part of the balance too).
    scale: f64,
}

/// A residual below this fraction of the round-off scale (see `Scales`) is
/// zero to machine precision: each component of R sums some twenty terms
/// (4 ppc² point forces and the inertia, itself a difference of M u/Δt² and
/// M v/Δt), so its floating-point error is tens of ε times the size of the
/// terms before they cancel; 1e3 ε leaves margin and is still five decades
/// below any physical tolerance.
const ROUND_OFF: f64 = 1e3 * f64::EPSILON;

/// Force scales of one evaluation of R.
struct Scales {
    /// Σ of the norms of the terms of R (f_ext, f_c, f_int, M a): the scale of
    /// the residual guard.
    terms: f64,
    /// The same with every term taken before it cancels — M a split into
    /// M u/Δt² and M v/Δt, f_int as the sum of |point contributions| plus
    /// their stiffness-weighted rounding — the scale of R's round-off. In uniform motion, or for a stiff grain near
    /// equilibrium, M a, f_int and R are all round-off, and only this says so.
    round_off: f64,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl<const D: usize, const S: usize> GrainSystem<D, S>
where
    Grid<D>: Restrict<D, S>,
    Space<D>: Dimension<D>,
{
    /// Constant-velocity predictor u = Δt v_n, the start of Newton in a step
    /// (in a quasi-static step v_n is the last step's rate: a guess only).
    /// Also resets the references of eq. (16): within a step, C1 and C2 are
    /// relative to the step's largest and first increments, across all the
    /// solves of the coupled iteration.
    pub fn predict(&mut self, dt: f64) {
        for (u, v) in self.u.iter_mut().zip(&self.velocity) {
            *u = v * dt;
        }
        self.reference = None;
    }

    /// E of the module docs at the last solve's solution and its round-off
    /// scale (J per unit thickness; zeros before a solve).
    pub fn potential(&self) -> (f64, f64) {
        self.potential
    }

    /// Size of the terms of R at the step's first iterate (N per unit thickness).
    pub fn force_scale(&self) -> f64 {
        self.reference.map_or(0.0, |r| r.scale)
    }

    /// Numeric factorisations of K so far (a Cholesky, with the LU that
    /// replaces one that fails): what a chord step saves.
    pub fn factorisations(&self) -> u64 {
        self.solver.generation()
    }

    /// The error of a deformation with a non-positive Jacobian at `point`.
    fn inverted(&self, (point, jacobian): (usize, f64)) -> SolverError {
        SolverError::NonPositiveJacobian { grain: self.grain_id, point, jacobian }
    }

    /// The deformation of `u` and E(u) of the module docs with the sum of the
    /// magnitudes of its terms (its round-off scale); E = ∞ where it
    /// overflows. Err with the first inverted point.
    fn iterate(
        &self,
        grain: &Grain<D>,
        dt: f64,
        forces: (&[Vector<D>], &[Vector<D>]),
        u: &[Vector<D>],
    ) -> Result<Iterate, (usize, f64)> {
        let deformed = self.deformations(grain, u)?;
        let pts = &grain.points;
        let (mut e, mut scale) = (0.0, 0.0);
        for (p, f) in deformed.f_new.iter().enumerate() {
            let (w, w_scale) = grain.material.energy_and_scale(f);
            e += pts.vol0[p] * w;
            scale += pts.vol0[p] * w_scale;
        }
        let stored = (e, scale);
        let (energy, energy_scale) = self.energy(dt, forces, stored, u);
        Ok(Iterate { deformed, stored, energy, energy_scale })
    }

    /// E(u) and its round-off scale from the stored energy of u's
    /// deformation and its scale, `stored` (`Iterate::stored`): the nodal
    /// terms added to them; E = ∞ where it overflows.
    fn energy(&self, dt: f64, forces: (&[Vector<D>], &[Vector<D>]), stored: (f64, f64), u: &[Vector<D>]) -> (f64, f64) {
        let (mut e, mut scale) = stored;
        let s = self.inertia_step(dt);
        for a in 0..u.len() {
            let inertia = self.mass[a] / (2.0 * s * s);
            let work = self.fixed_force(a, forces).dot(&u[a]);
            let carried = self.carried_velocity(a) * dt;
            e += inertia * (u[a] - carried).norm_squared() - work;
            scale += inertia * (u[a].norm_squared() + carried.norm_squared()) + work.abs();
            if self.theta < 1.0 {
                let shift = forces.1[a].dot(&carried) * ((1.0 - self.theta) / self.theta);
                e += shift;
                scale += shift.abs();
            }
        }
        if e.is_finite() {
            (e, scale)
        } else {
            (f64::INFINITY, f64::INFINITY)
        }
    }

    /// The force that E's work term and R hold fixed at node `a`: f_ext + f_c,
    /// or (f_ext + f_c + (1 − θ) f_n)/θ with θ < 1 (`GrainSystem::theta`).
    #[inline(always)]
    fn fixed_force(&self, a: usize, (f_ext, f_c): (&[Vector<D>], &[Vector<D>])) -> Vector<D> {
        if self.theta < 1.0 {
            (f_ext[a] + f_c[a] + self.start_force[a]) / self.theta
        } else {
            f_ext[a] + f_c[a]
        }
    }

    /// Per point h_p = ∂ ln ΔJ_p/∂u and per cell H̄_c = ∂ΔJ̄_c/∂u over the
    /// N nodes of the cell's stencils (F-bar; empty otherwise).
    fn jacobian_derivatives<const N: usize>(&self, deformed: &Deformed) -> JacobianDerivatives {
        let Some(cells) = &self.cells else { return JacobianDerivatives::default() };
        let mut d = JacobianDerivatives {
            h: vec![0.0; D * N * self.cell_of_point.len()],
            h_bar: vec![0.0; D * N * cells.count],
        };
        for (p, &c) in self.cell_of_point.iter().enumerate() {
            let h = &mut d.h[D * N * p..D * N * (p + 1)];
            fbar::log_jacobian_gradient::<D>(&deformed.finc[p], &self.stencils[p].grad[..N], h);
            let w = cells.weight[p] * deformed.dj[p];
            for (acc, hk) in d.h_bar[D * N * c..D * N * (c + 1)].iter_mut().zip(h.iter()) {
                *acc += w * hk;
            }
        }
        d
    }

    /// β and γ of point `p` under F-bar (`fbar::log_beta_gradient`).
    #[inline(always)]
    fn fbar_factors<const N: usize>(
        &self,
        p: usize,
        deformed: &Deformed,
        jd: &JacobianDerivatives,
    ) -> (f64, <Space<D> as Dimension<D>>::Dofs) {
        let (c, dofs) = (self.cell_of_point[p], D * N);
        let ratio = deformed.dj_bar[c] / deformed.dj[p];
        let beta = if D == 2 { ratio.sqrt() } else { ratio.cbrt() };
        let gamma = fbar::log_beta_gradient::<D, N>(&jd.h_bar[dofs * c..], deformed.dj_bar[c], &jd.h[dofs * p..]);
        (beta, gamma)
    }

    /// Residual R = f_ext + f_int(u) + f_c − M a(u) (eq. A.4, a from eq. 12;
    /// with θ < 1 that of `GrainSystem::theta`) of the displacement `u`
    /// deformed as `deformed`, into `r`. Returns the force scales of R
    /// (`Scales`) and what it computed from the deformation (`Internal`). (Newton computes the two parts apart, and the
    /// first only where no earlier solve computed it: `Settled`.)
    #[cfg(test)]
    fn residual(
        &self,
        grain: &Grain<D>,
        dt: f64,
        forces: (&[Vector<D>], &[Vector<D>]),
        deformed: &Deformed,
        r: &mut [f64],
    ) -> Result<(Scales, Internal<D>), SolverError> {
        let internal = self.internal_forces(grain, deformed);
        let scales = self.balance(dt, forces, &internal, r)?;
        Ok((scales, internal))
    }

    /// f_int at u = 0: the internal force of the points' state at t_n.
    pub(super) fn start_internal_force(&self, grain: &Grain<D>) -> Vec<Vector<D>> {
        let at_rest = vec![Vector::<D>::zeros(); self.nodes.len()];
        let deformed = self.deformations(grain, &at_rest).expect("the points' F at t_n are not inverted");
        self.internal_forces(grain, &deformed).f_int
    }

    /// The material's response and the nodal internal forces of `deformed`
    /// (`Internal`).
    fn internal_forces(&self, grain: &Grain<D>, deformed: &Deformed) -> Internal<D> {
        by_stencil!(D, self.internal_forces_with(grain, deformed))
    }

    fn internal_forces_with<const N: usize>(&self, grain: &Grain<D>, deformed: &Deformed) -> Internal<D> {
        let pts = &grain.points;
        let n = self.nodes.len();
        let mut f_int = vec![Vector::<D>::zeros(); n];
        let mut f_abs = vec![Vector::<D>::zeros(); n];
        let mut f_stiff = vec![0.0; n];
        let mut response = Response {
            stress_and_tangent: Vec::with_capacity(pts.len()),
            jacobian: self.jacobian_derivatives::<N>(deformed),
        };
        for p in 0..pts.len() {
            let f_new = deformed.f_new[p];
            let point = <Space<D> as Dimension<D>>::response(&grain.material, &f_new);
            let pi = point.pi();
            let g = self.point_gradients::<N>(p);
            let fp = match &self.cells {
                None => point_internal_force(&pi, g, pts.vol0[p]),
                Some(_) => {
                    let (beta, gamma) = self.fbar_factors::<N>(p, deformed, &response.jacobian);
                    fbar::point_force(&pi, &f_new, beta, g, gamma.as_ref(), pts.vol0[p])
                }
            };
            // Near F = I, where Π cancels, the rounding error of the Π the
            // residual reads is a few ε times the stiffness |𝔸| |F| of its
            // components, not ε |Π|.
            let stiffness = point.tangent_norm() * f_new.norm();
            response.stress_and_tangent.push(point);
            let g_norms = self.point_gradient_norms::<N>(p);
            for k in 0..N {
                let a = self.stencil_nodes[p][k];
                if a != u32::MAX {
                    f_int[a as usize] += fp[k];
                    f_abs[a as usize] += fp[k].abs();
                    f_stiff[a as usize] += pts.vol0[p] * stiffness * g_norms[k];
                }
            }
        }
        Internal { response, f_int, f_abs, f_stiff }
    }

    /// R of the current `u` into `r` from its internal forces and the fixed
    /// external and contact forces, and R's force scales.
    fn balance(
        &self,
        dt: f64,
        (f_ext, f_c): (&[Vector<D>], &[Vector<D>]),
        internal: &Internal<D>,
        r: &mut [f64],
    ) -> Result<Scales, SolverError> {
        let Internal { f_int, f_abs, f_stiff, .. } = internal;
        let n = self.nodes.len();
        let (mut s_ext, mut s_c, mut s_int, mut s_inertia, mut s_abs, mut s_stiff) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut s_displacement, mut s_momentum) = (0.0, 0.0);
        // M a of the balance divided by θ (`GrainSystem::theta`): M (u − Δt v_n)/(θΔt)².
        let (s, theta) = (self.inertia_step(dt), self.theta);
        for a in 0..n {
            let inertia = (self.u[a] / (s * s) - self.carried_velocity(a) / (theta * s)) * self.mass[a];
            s_displacement += (self.u[a] * (self.mass[a] / (s * s))).norm_squared();
            s_momentum += (self.carried_velocity(a) * (self.mass[a] / (theta * s))).norm_squared();
            let ra = if theta < 1.0 {
                s_ext += ((f_ext[a] + self.start_force[a]) / theta).norm_squared();
                s_c += (f_c[a] / theta).norm_squared();
                f_int[a] + self.fixed_force(a, (f_ext, f_c)) - inertia
            } else {
                s_ext += f_ext[a].norm_squared();
                s_c += f_c[a].norm_squared();
                f_ext[a] + f_int[a] + f_c[a] - inertia
            };
            for c in 0..D {
                r[D * a + c] = ra[c];
            }
            s_int += f_int[a].norm_squared();
            s_inertia += inertia.norm_squared();
            s_abs += f_abs[a].norm_squared();
            s_stiff += f_stiff[a] * f_stiff[a];
        }
        if !r.iter().all(|x| x.is_finite()) {
            return Err(SolverError::NotFinite { grain: self.grain_id, quantity: "residual" });
        }
        let (s_ext, s_c, s_int) = (s_ext.sqrt(), s_c.sqrt(), s_int.sqrt());
        let scales = Scales {
            terms: s_ext + s_c + s_int + s_inertia.sqrt(),
            round_off: s_ext
                + s_c
                + s_abs.sqrt()
                + s_displacement.sqrt()
                + s_momentum.sqrt()
                + STRESS_ROUND_OFF / ROUND_OFF * s_stiff.sqrt(),
        };
        Ok(scales)
    }

    /// `stiffness`, its time counted as assembly.
    fn timed_stiffness(
        &mut self,
        grain: &Grain<D>,
        dt: f64,
        at: (&Deformed, &Response<D>),
        tangent: Tangent,
    ) -> Vec<f64> {
        let start = Instant::now();
        let values = self.stiffness(grain, dt, at, tangent);
        self.timings.assembly += since(start);
        values
    }

    /// The tangent K = M/(θΔt)² + Σ_p V⁰_p Gᵀ 𝔸̃ G (eq. A.3; θ = 1 but in
    /// `GrainSystem::theta`'s method) at the displacement
    /// deformed as `deformed`, with the material's `response` there, or with
    /// each point's block projected.
    fn stiffness(
        &self,
        grain: &Grain<D>,
        dt: f64,
        (deformed, response): (&Deformed, &Response<D>),
        tangent: Tangent,
    ) -> Vec<f64> {
        by_stencil!(D, self.stiffness_with(grain, dt, (deformed, response), tangent))
    }

    fn stiffness_with<const N: usize>(
        &self,
        grain: &Grain<D>,
        dt: f64,
        (deformed, response): (&Deformed, &Response<D>),
        tangent: Tangent,
    ) -> Vec<f64> {
        let pts = &grain.points;
        let mut values = vec![0.0; self.pattern.nnz()];
        self.pattern.add_mass(&mut values, &self.mass, self.inertia_step(dt));
        let jd = &response.jacobian;
        let (dofs, block_len) = (D * N, D * D * N * N);
        let (mut cell, mut point, mut q_c) = (vec![0.0; block_len], vec![0.0; block_len], vec![0.0; block_len]);
        let power =
            |p: usize| pts.vol0[p] * fbar::stress_power(&response.stress_and_tangent[p].pi(), &deformed.f_new[p]);
        for (c, points) in self.cell_start.windows(2).enumerate() {
            let points = &self.points_by_cell[points[0] as usize..points[1] as usize];
            cell[..block_len].fill(0.0);
            // Σ_p V⁰ Π:F, the weight of the cell's Q_c (`fbar::add_point_stiffness`)
            let stress_power: f64 =
                if self.cells.is_some() { points.iter().map(|&p| power(p as usize)).sum() } else { 0.0 };
            for &p in points {
                let p = p as usize;
                let g = self.point_gradients::<N>(p);
                let response = &response.stress_and_tangent[p];
                let target = if tangent == Tangent::Projected {
                    point[..block_len].fill(0.0);
                    &mut point
                } else {
                    &mut cell
                };
                // F-bar's γ, the last vector of the block's span (zero in standard kinematics)
                let mut gamma = <Space<D> as Dimension<D>>::ZERO_DOFS;
                match &self.cells {
                    None => add_point_stiffness(response, g, pts.vol0[p], target),
                    Some(cells) => {
                        let beta;
                        (beta, gamma) = self.fbar_factors::<N>(p, deformed, jd);
                        let h_p = &jd.h[dofs * p..];
                        fbar::add_point_stiffness(
                            target,
                            response,
                            &deformed.f_new[p],
                            beta,
                            g,
                            (gamma.as_ref(), h_p),
                            pts.vol0[p],
                        );
                        if tangent == Tangent::Projected {
                            // The point's share of the cell's Q_c term, in its own span.
                            let weight = cells.weight[p] * deformed.dj[p];
                            let h_bar = &jd.h_bar[dofs * c..];
                            fbar::add_cell_curvature_share::<D, N>(
                                target,
                                (h_p, weight),
                                (h_bar, deformed.dj_bar[c]),
                                (stress_power, power(p)),
                            );
                        }
                    }
                }
                if tangent == Tangent::Projected {
                    mirror_upper(&mut point, dofs);
                    let mut span = gradient_rows(g);
                    span.push(gamma);
                    project_positive::<D, N>(&mut point[..block_len], &span);
                    cell[..block_len].iter_mut().zip(&point[..block_len]).for_each(|(c, p)| *c += p);
                }
            }
            if let (Some(cells), Tangent::Consistent) = (&self.cells, tangent) {
                if stress_power != 0.0 {
                    q_c[..block_len].fill(0.0);
                    for &p in points {
                        let (p, h) = (p as usize, &jd.h[dofs * p as usize..]);
                        fbar::add_jacobian_hessian::<D, N>(&mut q_c, h, cells.weight[p] * deformed.dj[p]);
                    }
                    fbar::cell_curvature::<D, N>(&mut q_c, &jd.h_bar[dofs * c..], deformed.dj_bar[c]);
                    add_scaled_upper(&mut cell, &q_c, stress_power, dofs);
                }
            }
            let slots = &self.slots[c * block_len..(c + 1) * block_len];
            let mut add = |slot: u32, v: f64| {
                if slot != u32::MAX {
                    values[slot as usize] += v;
                }
            };
            for i in 0..dofs {
                add(slots[i * dofs + i], cell[i * dofs + i]);
                for j in i + 1..dofs {
                    add(slots[i * dofs + j], cell[i * dofs + j]);
                    add(slots[j * dofs + i], cell[i * dofs + j]);
                }
            }
        }
        values
    }
}

/// Newton's iteration and its directions, and the rotation limit: 2D still.
impl GrainSystem {
    /// The largest Δt at which E of the last solve has a minimum along the
    /// step's rotation u_i = θ W (x_i − x_c) about the centre of mass x_c of
    /// the nodes x_i (W the unit rotation; ∞ where the stored energy does not
    /// soften along it). That increment is linear in the step, F_new =
    /// (I + θW) F̄ (F-bar's J̄/J does not change: both scale by 1 + θ²), so the
    /// stored energy's curvature along it is Σ_p V⁰_p (WF̄):𝔸:(WF̄)
    /// (`rotation_curvature`), the fixed forces' work is linear in u, and the
    /// inertia adds I/Δt² with I = Σ_i m_i |x_i − x_c|²: E is concave along the
    /// rotation once Δt > √(I / −Σ_p V⁰_p (WF̄):𝔸:(WF̄)). For an objective law
    /// (W of C, and C_new = (1 + θ²) C) that curvature is Σ_p V⁰_p tr τ_p, so a
    /// compressed grain under fixed contact forces then has no minimum to go
    /// to, and Newton stalls (the quasi-static §6.1 grain fails the step in
    /// which this falls below its Δt, to 3 %: `Model::step_on`'s `stable_dt`).
    pub fn rotation_limit(&self, grid: &Grid) -> f64 {
        if self.rotation_curvature >= 0.0 {
            return f64::INFINITY;
        }
        // The inertia is I/(θΔt)² (`theta`).
        (self.arms(grid).1 / -self.rotation_curvature).sqrt() / self.theta
    }

    /// The nodes' offsets x_i − x_c from their centre of mass x_c, and their
    /// moment of inertia I = Σ_i m_i |x_i − x_c|² about it.
    fn arms(&self, grid: &Grid) -> (Vec<Vec2>, f64) {
        let x: Vec<Vec2> = self.nodes.iter().map(|&n| grid.node_position(n)).collect();
        let total: f64 = self.mass.iter().sum();
        let centre = x.iter().zip(&self.mass).fold(Vec2::zeros(), |c, (x, m)| c + x * *m) / total;
        let arms: Vec<Vec2> = x.iter().map(|x| x - centre).collect();
        let inertia = arms.iter().zip(&self.mass).map(|(r, m)| m * r.norm_squared()).sum();
        (arms, inertia)
    }

    /// M = Σ_i (x_i − x_c) × f_int,i, the moment of the grain's internal
    /// forces at the last solve's solution about the nodes' start positions
    /// (zero before a solve, and in quasi-static steps, which carry no
    /// momentum).
    ///
    /// Internal forces exert no moment on a body, and these are the gradient
    /// of the stored energy at t_{n+1}, which rotations about the nodes' end
    /// positions x_i + u_i leave unchanged: they have no moment about those.
    /// But a backward-Euler step changes the grid's angular momentum
    /// Σ_i m_i x_i × v_i by Δt times the forces' moment about the start
    /// positions, and there theirs is M = −Σ_i u_i × f_int,i, first order in
    /// Δt. With the rotation u_i = θ W (x_i − x_c) of a spinning grain,
    /// M = θ Σ_i (x_i − x_c)·f_int,i = −θ Σ_p V⁰_p tr(Π F_nᵀ) to first order:
    /// it has the spin's sign in a compressed grain, whose spin then grows by
    /// 1/(1 − (Δt/Δt_r)²) a step (Δt_r of `rotation_limit`), and decays in a
    /// stretched one. G2P takes Δt M out (`update_points`); θΔt M in the
    /// θ-method (`GrainSystem::theta`), whose step weighs these forces by θ
    /// and those at t_n, the gradient at u = 0, which have no moment about the
    /// start positions, by 1 − θ (G2P then also takes out what the points'
    /// motion over the step adds).
    pub(crate) fn internal_moment(&self, grid: &Grid) -> f64 {
        match (&self.settled, self.integrator) {
            (Some(s), Integrator::Dynamic) => {
                debug_assert!(same_bits(&s.u, &self.u), "the internal forces are the last solve's");
                let (arms, _) = self.arms(grid);
                arms.iter().zip(&s.internal.f_int).map(|(r, f)| r.x * f.y - r.y * f.x).sum()
            }
            _ => 0.0,
        }
    }

    /// Solves R(u) = 0 for this grain with external and contact nodal forces
    /// fixed, starting from the current `u`. Returns the iteration history.
    ///
    /// Each iterate's deformation is computed once, by the line search that
    /// accepts it (E needs it); its residual follows from it, and its tangent
    /// only when a Newton step is taken from it.
    pub fn solve(
        &mut self,
        grain: &Grain,
        dt: f64,
        f_ext: &[Vec2],
        f_c: &[Vec2],
        params: &NewtonParams,
    ) -> Result<Vec<NewtonRecord>, SolverError> {
        // A solve that starts converged checks no iteration: the interrupt is read here too.
        if crate::step::interrupted() {
            return Err(SolverError::Interrupted);
        }
        let forces = (f_ext, f_c);
        let mut r = vec![0.0; 2 * self.nodes.len()];
        let mut history: Vec<NewtonRecord> = Vec::new();
        let start = Instant::now();
        let (mut at, mut settled) = match self.settled.take() {
            Some(s) if same_bits(&s.u, &self.u) => {
                let (energy, energy_scale) = self.energy(dt, forces, s.at.stored, &self.u);
                (Iterate { energy, energy_scale, ..s.at }, Some(s.internal))
            }
            _ => (self.iterate(grain, dt, forces, &self.u).map_err(|e| self.inverted(e))?, None),
        };
        self.timings.assembly += since(start);
        loop {
            let start = Instant::now();
            let internal = match settled.take() {
                Some(internal) => internal,
                None => self.internal_forces(grain, &at.deformed),
            };
            let scales = self.balance(dt, forces, &internal, &mut r)?;
            let response = &internal.response;
            self.timings.assembly += since(start);
            let rn = norm(&r);
            // Finite entries can still overflow the norm or the scales (|R| ≳ 1e154): the
            // round-off exit below would then compare inf with inf and accept anything.
            if !(rn.is_finite() && scales.round_off.is_finite()) {
                return Err(SolverError::NotFinite { grain: self.grain_id, quantity: "residual norm" });
            }
            let reference = *self.reference.get_or_insert(Reference { scale: scales.terms, ..Default::default() });
            let criteria_met = history.last().is_some_and(|h: &NewtonRecord| {
                let scale = reference.scale.max(scales.terms);
                h.c1 < params.tol_displacement && h.c2 < params.tol_energy && rn <= params.tol_residual * scale
            });
            if rn <= ROUND_OFF * scales.round_off || criteria_met {
                self.potential = (at.energy, at.energy_scale);
                self.rotation_curvature = rotation_curvature(&grain.points.vol0, &at.deformed, response);
                if !self.solver.has_factorisation() {
                    // No Newton step this step: the contact compliance needs K here.
                    self.tangent = self.timed_stiffness(grain, dt, (&at.deformed, response), Tangent::Consistent);
                }
                self.settled = Some(Settled { u: self.u.clone(), at, internal });
                return Ok(history);
            }
            if history.len() >= params.max_iterations {
                return Err(SolverError::NewtonNotConverged { grain: self.grain_id, history });
            }
            if crate::step::interrupted() {
                return Err(SolverError::Interrupted);
            }
            let reuse = self.solver.has_factorisation()
                && 2 * history.len() < params.max_iterations
                && history.last().is_none_or(|h| rn < params.reuse_contraction * h.residual_norm);
            let du = self.descent_direction(grain, dt, (&at.deformed, response), &r, reuse)?;
            let (alpha, accepted) = self.line_search(grain, dt, forces, &du, &r, &at)?;
            at = accepted;
            let du: Vec<f64> = du.iter().map(|x| x * alpha).collect();
            let dun = norm(&du);
            let energy = du.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>().abs();
            let reference = self.reference.as_mut().expect("set above");
            if reference.energy == 0.0 {
                reference.energy = energy;
            }
            reference.increment = reference.increment.max(dun);
            history.push(NewtonRecord {
                residual_norm: rn,
                increment_norm: dun,
                c1: if reference.increment > 0.0 { dun / reference.increment } else { 0.0 },
                c2: if reference.energy > 0.0 { energy / reference.energy } else { 0.0 },
            });
        }
    }

    /// With `reuse`, the direction of the last factorisation (K of an earlier
    /// iterate of this step) where it descends E (to round-off, any K⁻¹R
    /// with K positive definite does). Else the Newton increment K⁻¹R where
    /// K is positive definite; else that of K with each point's block
    /// projected to positive semi-definite (`project_positive`), which
    /// descends E; should that fail to factorise or descend, that of
    /// K + τ M/Δt² for τ = 1, 10, …, and past `MAX_SHIFTS` the mass-scaled
    /// residual Δt² R/m, which always descends.
    fn descent_direction(
        &mut self,
        grain: &Grain,
        dt: f64,
        (deformed, response): (&Deformed, &Response),
        r: &[f64],
        reuse: bool,
    ) -> Result<Vec<f64>, SolverError> {
        let slope = |du: &[f64]| du.iter().zip(r).map(|(a, b)| a * b).sum::<f64>();
        if reuse {
            if let Ok(du) = self.solve_direction(r) {
                if slope(&du) > 0.0 {
                    return Ok(du);
                }
            }
        }
        let values = self.timed_stiffness(grain, dt, (deformed, response), Tangent::Consistent);
        let start = Instant::now();
        let factorised = self.solver.cholesky(&self.pattern, &values);
        self.timings.factorisation += since(start);
        match factorised {
            Ok(true) => return self.solve_direction(r),
            Err(message) => return Err(SolverError::Factorisation { grain: self.grain_id, message }),
            Ok(false) => {}
        }
        let mut projected = self.timed_stiffness(grain, dt, (deformed, response), Tangent::Projected);
        let mut tau = 0.0;
        for k in 0..=MAX_SHIFTS {
            if k > 0 {
                let next = 10f64.powi(k - 1);
                let added: Vec<f64> = self.mass.iter().map(|m| m * (next - tau)).collect();
                self.pattern.add_mass(&mut projected, &added, self.inertia_step(dt));
                tau = next;
            }
            let start = Instant::now();
            // Positive definite in exact arithmetic; where round-off says otherwise, LU.
            let factorised = self.solver.factorise(&self.pattern, &projected);
            self.timings.factorisation += since(start);
            if factorised.is_err() {
                continue;
            }
            if let Ok(du) = self.solve_direction(r) {
                if slope(&du) > 0.0 {
                    return Ok(du);
                }
            }
        }
        let s = self.inertia_step(dt);
        Ok(r.iter().enumerate().map(|(i, x)| x * s * s / self.mass[i / 2]).collect())
    }

    /// K⁻¹R with the last factorisation.
    fn solve_direction(&mut self, r: &[f64]) -> Result<Vec<f64>, SolverError> {
        let mut du = r.to_vec();
        let start = Instant::now();
        self.solver.solve_last(&self.pattern, &mut du, r.len());
        self.timings.solve += since(start);
        if !du.iter().all(|x| x.is_finite()) {
            return Err(SolverError::NotFinite { grain: self.grain_id, quantity: "Newton increment" });
        }
        Ok(du)
    }

    /// Backtracking on E from the current iterate `at` along `du`: the first
    /// α = 2⁻ᵏ with E(u + α du) ≤ E(u) − c α du·R (Armijo), or α = 1 when E
    /// cannot resolve the predicted decrease (du·R below E's round-off: the
    /// quadratic regime, where Newton's own criteria take over). Moves u;
    /// returns α and the new iterate.
    fn line_search(
        &mut self,
        grain: &Grain,
        dt: f64,
        forces: (&[Vec2], &[Vec2]),
        du: &[f64],
        r: &[f64],
        at: &Iterate,
    ) -> Result<(f64, Iterate), SolverError> {
        let trial = |alpha: f64| -> Vec<Vec2> {
            self.u.iter().enumerate().map(|(a, u)| u + Vec2::new(du[2 * a], du[2 * a + 1]) * alpha).collect()
        };
        let slope = du.iter().zip(r).map(|(a, b)| a * b).sum::<f64>();
        let resolvable = slope > ROUND_OFF * at.energy_scale;
        let start = Instant::now();
        let mut alpha = 1.0;
        let mut inverted = None;
        let mut accepted = None;
        for _ in 0..=MAX_HALVINGS {
            let u = trial(alpha);
            match self.iterate(grain, dt, forces, &u) {
                Err(point) => inverted = Some(point),
                Ok(next) if !resolvable || next.energy <= at.energy - ARMIJO * alpha * slope => {
                    accepted = Some((u, alpha, next));
                    break;
                }
                Ok(_) => inverted = None,
            }
            alpha *= 0.5;
        }
        let accepted = match accepted {
            Some(found) => Some(found),
            // E is flat to round-off along du: take the shortest step.
            None if inverted.is_none() => {
                let shortest = 2.0 * alpha;
                let u = trial(shortest);
                self.iterate(grain, dt, forces, &u)
                    .ok()
                    .filter(|next| next.energy.is_finite())
                    .map(|n| (u, shortest, n))
            }
            None => None,
        };
        self.timings.assembly += since(start);
        match (accepted, inverted) {
            (Some((u, alpha, next)), _) => {
                self.u = u;
                Ok((alpha, next))
            }
            (None, Some(point)) => Err(self.inverted(point)),
            (None, None) => Err(SolverError::NotFinite { grain: self.grain_id, quantity: "incremental potential" }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, Matrix, ShapeFunctions, Vec3, MAX_STENCIL, MAX_STENCIL_3D};
    use crate::implicit::{Direction, Kinematics};

    const SHAPES: [ShapeFunctions; 2] = [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline];
    use crate::material::{Lame, Material, NeoHookean};

    /// `rotation_quadratic`, the stored energy's curvature along the step's
    /// rotation: against central second differences of W((I + θW)F) (θ = 1e-4:
    /// truncation ~1e-8, round-off ~ε W/θ² ~ 1e-8 of the curvature), and for the
    /// objective laws against the closed form tr(Π Fᵀ) in the plane, which
    /// `GrainSystem::rotation_limit` states (W of C, C_new = (1 + θ²) C: to
    /// 1e-9 of |𝔸||F|², the size of the terms both sides sum). Linear elastic,
    /// not objective, has a curvature that is not tr τ: at F = 0.9 I it is 0
    /// where tr τ < 0, so it has no rotation limit.
    #[test]
    fn the_rotation_curvature_is_the_energy_s_second_derivative_along_the_rotation() {
        use crate::material::{LinearElastic, SaintVenantKirchhoff};
        let lame = Lame { lambda: 100e6, mu: 1.5e6 };
        let laws = [
            Material::NeoHookean(NeoHookean(lame)),
            Material::SaintVenantKirchhoff(SaintVenantKirchhoff(lame)),
            Material::LinearElastic(LinearElastic(lame)),
        ];
        let sheared = Tensor2::new(0.9, 0.1, 0.0, 0.05, 0.85, 0.0, 0.0, 0.0, 1.0);
        let compressed = Tensor2::new(0.9, 0.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0, 1.0);
        for law in &laws {
            for f in [sheared, compressed] {
                let plane = law.plane_stress_and_tangent(&f);
                let q = rotation_quadratic(&f, &plane);
                let size = plane.tangent_norm() * f.norm_squared();
                let turned =
                    |t: f64| law.energy_and_scale(&(Tensor2::new(1.0, -t, 0.0, t, 1.0, 0.0, 0.0, 0.0, 1.0) * f)).0;
                let theta = 1e-4;
                let second = (turned(theta) - 2.0 * turned(0.0) + turned(-theta)) / (theta * theta);
                assert!((q - second).abs() <= 1e-6 * size, "{law:?} at {f}: {q:e} against {second:e}");
                let trace_tau: f64 = (0..2).flat_map(|a| (0..2).map(move |d| plane.pi[(a, d)] * f[(a, d)])).sum();
                match law {
                    Material::LinearElastic(_) if f == compressed => {
                        assert!(q.abs() <= 1e-9 * size && trace_tau < 0.0, "{law:?}: {q:e}, tr τ = {trace_tau:e}")
                    }
                    Material::LinearElastic(_) => {}
                    _ => assert!(
                        (q - trace_tau).abs() <= 1e-9 * size,
                        "{law:?} at {f}: {q:e} against tr τ = {trace_tau:e}"
                    ),
                }
            }
        }
    }

    /// The incremental potential E (module docs) against the residual: −∇E = R,
    /// by central differences of E along a few directions, for both kinematics,
    /// with external and contact forces, for both kinds of shape functions,
    /// in backward Euler and in the θ-method at θ = 0.6 (`GrainSystem::theta`),
    /// for a disk in 2D and a sphere in 3D (`residual_against_energy`).
    /// Reference: R is derived as −∂E/∂u
    /// (eq. A.4), so the line search descends what Newton solves. Step 1e-9 m
    /// on displacements of ~1e-5 m: truncation ~1e-8 relative; round-off
    /// ~ε|E|/(1e-9 |R·d|) ~ 1e-6; a wrong or missing term is O(1): 1e-4.
    #[test]
    fn residual_is_minus_the_gradient_of_the_incremental_potential() {
        let h = 2e-3;
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let cases = [Kinematics::Standard, Kinematics::FBar].into_iter().flat_map(|k| SHAPES.map(|s| (k, s)));
        for ((kinematics, shape), theta) in cases.flat_map(|c| [(c, 1.0), (c, 0.6)]) {
            let c = Vec2::new(0.0, 0.01);
            let mut disk = Grain::disk_rings(c, 0.02, h, 2, 990.0, Vec2::zeros(), m);
            disk.points.v.iter_mut().enumerate().for_each(|(p, v)| *v = Vec2::new(0.3, -0.1 * (p % 5) as f64));
            disk.points.f.iter_mut().enumerate().for_each(|(p, f)| f[(0, 1)] = 1e-3 * (p % 3) as f64);
            let grid = Grid::new(Vec2::zeros(), h).with_shape(shape);
            residual_against_energy::<2, MAX_STENCIL>(&disk, &grid, c, (kinematics, theta));
            let c = Vec3::new(0.0013, 0.01, -0.0007);
            let mut sphere = Grain::sphere(c, 0.012, h, 2, 990.0, Vec3::zeros(), m);
            sphere.points.v.iter_mut().enumerate().for_each(|(p, v)| *v = Vec3::new(0.3, -0.1 * (p % 5) as f64, 0.2));
            sphere.points.f.iter_mut().enumerate().for_each(|(p, f)| f[(2, 1)] = 1e-3 * (p % 3) as f64);
            let grid = Grid::new(Vec3::zeros(), h).with_shape(shape);
            residual_against_energy::<3, MAX_STENCIL_3D>(&sphere, &grid, c, (kinematics, theta));
        }
    }

    /// The check of `residual_is_minus_the_gradient_of_the_incremental_potential`
    /// on `grain` about its centre `c`, with gravity along y.
    fn residual_against_energy<const D: usize, const S: usize>(
        grain: &Grain<D>,
        grid: &Grid<D>,
        c: Vector<D>,
        (kinematics, theta): (Kinematics, f64),
    ) where
        Grid<D>: Restrict<D, S>,
        Space<D>: Dimension<D>,
    {
        let mut sys = GrainSystem::<D, S>::new(0, grain, grid, None)
            .unwrap()
            .with_kinematics(kinematics, grain)
            .with_integrator(Integrator::Dynamic, theta, grain);
        let n = sys.nodes.len();
        let a_u = Matrix::<D>::from_fn(|r, k| [[2e-4, 1e-4, 0.0], [0.0, -3e-4, 5e-5], [-1e-4, 0.0, 1e-4]][r][k]);
        let unit = |k: usize, x: f64| Vector::<D>::from_fn(|r, _| if r == k { x } else { 0.0 });
        for (a, u) in sys.u.iter_mut().enumerate() {
            *u = a_u * (grid.node_position(sys.nodes[a]) - c) + unit(1, 5e-7 * (a % 7) as f64);
        }
        let f_ext: Vec<Vector<D>> = (0..n).map(|a| unit(1, -9.81 * sys.mass[a])).collect();
        let f_c: Vec<Vector<D>> = (0..n).map(|a| unit(0, if a % 11 == 0 { 5.0 } else { 0.0 })).collect();
        let dt = 1e-5;
        let mut r = vec![0.0; D * n];
        let at = sys.iterate(grain, dt, (&f_ext, &f_c), &sys.u).unwrap();
        sys.residual(grain, dt, (&f_ext, &f_c), &at.deformed, &mut r).unwrap();
        let eps = 1e-9;
        for seed in 0..4 {
            let d: Vec<Vector<D>> = (0..n)
                .map(|a| {
                    let sizes = [(7, 5), (3, 7), (5, 3)];
                    Vector::<D>::from_fn(|k, _| ((a * sizes[k].0 + seed) % sizes[k].1) as f64 - (sizes[k].1 / 2) as f64)
                })
                .collect();
            let shifted = |s: f64| -> Vec<Vector<D>> { sys.u.iter().zip(&d).map(|(u, d)| u + d * s).collect() };
            let e = |u: &[Vector<D>]| sys.iterate(grain, dt, (&f_ext, &f_c), u).unwrap().energy;
            let slope = (e(&shifted(eps)) - e(&shifted(-eps))) / (2.0 * eps);
            let r_d: f64 = (0..n).map(|a| (0..D).map(|k| r[D * a + k] * d[a][k]).sum::<f64>()).sum();
            let shape = grid.shape;
            println!(
                "{D}D {kinematics:?} {shape:?} θ = {theta} direction {seed}: dE/ds = {slope:.6e}, −R·d = {:.6e}",
                -r_d
            );
            assert!(
                (slope + r_d).abs() < 1e-4 * r_d.abs(),
                "{D}D {kinematics:?} {shape:?} θ = {theta}: dE/ds {slope:e} vs −R·d {:e}",
                -r_d
            );
        }
    }

    /// What `internal_moment` rests on: the internal forces of any displacement
    /// have no moment about the nodes' end positions x_i + u_i, for both
    /// kinematics and shape functions (objective W; to 1e-12 of Σ_i |x_i − x_c|
    /// |f_int,i|, the size of the terms, ~10³ of them); so their moment about the
    /// start positions, what `internal_moment` returns after a solve, is
    /// −Σ_i u_i × f_int,i; for a compressed grain turned by θ and compressed by
    /// ε more, u_i = (θW − ε)(x_i − x_c), that is −θ Σ_p V⁰_p tr(Π F_nᵀ) (Π of
    /// F_{n+1}, by linear completeness, Σ_i ∇N_i ⊗ x_i = I) plus ε times itself:
    /// to 0.5 % (measured 0.1 %; ε = 1e-3, and F-bar's J̄ per cell differs from J where the
    /// step's small non-uniform part moves it).
    #[test]
    fn internal_forces_have_no_moment_about_the_end_positions() {
        let h = 2e-3;
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let c = Vec2::new(0.0, 0.01);
        for (kinematics, shape) in
            [Kinematics::Standard, Kinematics::FBar].into_iter().flat_map(|k| SHAPES.map(|s| (k, s)))
        {
            let mut grain = Grain::disk_rings(c, 0.02, h, 2, 990.0, Vec2::zeros(), m);
            grain.points.f.iter_mut().for_each(|f| *f = Tensor2::new(0.97, 0.0, 0.0, 0.0, 0.96, 0.0, 0.0, 0.0, 1.0));
            let grid = Grid::new(Vec2::zeros(), h).with_shape(shape);
            let mut sys =
                GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_kinematics(kinematics, &grain);
            let (theta, eps) = (0.02, 1e-3);
            for (a, u) in sys.u.iter_mut().enumerate() {
                let x = grid.node_position(sys.nodes[a]) - c;
                *u = Vec2::new(-x.y, x.x) * theta - x * eps + Vec2::new(2e-7 * (a % 3) as f64, 0.0);
            }
            let deformed = sys.deformations(&grain, &sys.u).unwrap();
            let f = sys.internal_forces(&grain, &deformed).f_int;
            let x: Vec<Vec2> = sys.nodes.iter().map(|&n| grid.node_position(n) - c).collect();
            let cross = |a: Vec2, b: Vec2| a.x * b.y - a.y * b.x;
            let size: f64 = x.iter().zip(&f).map(|(x, f)| x.norm() * f.norm()).sum();
            let at_end: f64 = x.iter().zip(&sys.u).zip(&f).map(|((x, u), f)| cross(x + u, *f)).sum();
            assert!(at_end.abs() <= 1e-12 * size, "{kinematics:?} {shape:?}: {at_end:e} against {size:e}");
            let at_start: f64 = x.iter().zip(&f).map(|(x, f)| cross(*x, *f)).sum();
            let trace: f64 = (0..grain.points.len())
                .map(|p| {
                    let pi = grain.material.plane_stress_and_tangent(&deformed.f_new[p]).pi;
                    let fp = &grain.points.f[p];
                    grain.points.vol0[p]
                        * (0..2).flat_map(|a| (0..2).map(move |d| pi[(a, d)] * fp[(a, d)])).sum::<f64>()
                })
                .sum();
            let expected = -theta * trace;
            println!("{kinematics:?} {shape:?}: moment about the end {at_end:.1e} (terms {size:.1e}), about the start {at_start:.4e} (−θ Σ V⁰ tr(Π F_nᵀ) {expected:.4e})");
            assert!(expected > 0.0 && (at_start / expected - 1.0).abs() < 5e-3, "{at_start:e} against {expected:e}");
        }
    }

    /// The θ-method's step (`GrainSystem::theta`) as its definition writes it,
    /// for θ = 1 and ½, on a spinning, prestrained linear-elastic grain (R
    /// linear in u): after a solve under contact forces f_c,
    /// m_i (v_{n+1,i} − v_{n,i}) = Δt (θ f_int,i(u) + (1 − θ) f_n,i + f_c,i)
    /// with v_{n+1} of `end_velocity` and u = Δt (θ v_{n+1} + (1 − θ) v_n),
    /// to the solve's tolerance (a 1e-12 relative residual: 1e-9 of the
    /// impulses); and the compliance W (`compliance`) is the change of v_{n+1}
    /// per unit contact force, against central differences of two solves
    /// under ±δ d_j, which R's linearity makes exact up to the solves'
    /// tolerance: 1e-6 of W, where a wrong power of θ is a factor of 2 or 4.
    #[test]
    fn the_theta_step_balances_momentum_and_its_compliance_is_dv_by_df() {
        use crate::material::LinearElastic;
        let m = Material::LinearElastic(LinearElastic(Lame { lambda: 3e6, mu: 1.5e6 }));
        let (h, c, dt) = (2e-3, Vec2::new(0.0, 0.01), 2e-5);
        let tight = NewtonParams {
            tol_displacement: 1e-12,
            tol_energy: 1e-24,
            tol_residual: 1e-12,
            max_iterations: 30,
            reuse_contraction: 0.0,
        };
        for theta in [1.0, 0.5] {
            let mut grain = Grain::disk_rings(c, 0.02, h, 2, 990.0, Vec2::zeros(), m);
            for (p, (x, v)) in grain.points.x.iter().zip(grain.points.v.iter_mut()).enumerate() {
                *v = Vec2::new(-(x.y - c.y), x.x - c.x) * 50.0 + Vec2::new(0.0, 0.01 * (p % 3) as f64);
            }
            grain.points.f.iter_mut().enumerate().for_each(|(p, f)| f[(1, 1)] = 1.0 - 1e-3 * (p % 4) as f64);
            let grid = Grid::new(Vec2::zeros(), h);
            let mut sys = GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_integrator(
                Integrator::Dynamic,
                theta,
                &grain,
            );
            let n = sys.nodes.len();
            let f_n = sys.start_internal_force(&grain);
            let zero = vec![Vec2::zeros(); n];
            let dirs: Vec<Direction> = [3, n / 2, n - 5].iter().map(|&a| vec![(a, Vec2::new(0.6, -0.8))]).collect();
            let solve = |sys: &mut GrainSystem, f_c: &[Vec2]| -> Vec<Vec2> {
                sys.predict(dt);
                sys.solve(&grain, dt, &zero, f_c, &tight).expect("a linear grain converges");
                (0..n).map(|a| sys.end_velocity(a, dt)).collect()
            };
            let f_c: Vec<Vec2> = (0..n).map(|a| Vec2::new(if a % 13 == 0 { 2.0 } else { 0.0 }, 0.5)).collect();
            let v_end = solve(&mut sys, &f_c);
            let at = sys.iterate(&grain, dt, (&zero, &f_c), &sys.u).unwrap();
            let f_int = sys.internal_forces(&grain, &at.deformed).f_int;
            let impulse_scale: f64 = (0..n).map(|a| (f_int[a].norm() + f_n[a].norm()) * dt).sum::<f64>() / n as f64;
            for a in 0..n {
                let momentum = (v_end[a] - sys.velocity[a]) * sys.mass[a];
                let impulse = (f_int[a] * theta + f_n[a] * (1.0 - theta) + f_c[a]) * dt;
                assert!(
                    (momentum - impulse).norm() < 1e-9 * impulse_scale,
                    "θ = {theta}, node {a}: m Δv {momentum} against the impulse {impulse}"
                );
                let mean = (v_end[a] * theta + sys.velocity[a] * (1.0 - theta)) * dt;
                assert!((sys.u[a] - mean).norm() < 1e-12 * mean.norm().max(1e-9), "θ = {theta}, node {a}: u");
            }
            let w = sys.compliance(&dirs, dt).unwrap();
            let delta = 1e-3;
            for (j, dj) in dirs.iter().enumerate() {
                let pushed = |s: f64| -> Vec<Vec2> {
                    let mut f = zero.clone();
                    dj.iter().for_each(|&(a, d)| f[a] += d * s);
                    f
                };
                let (plus, minus) = (solve(&mut sys, &pushed(delta)), solve(&mut sys, &pushed(-delta)));
                for (i, di) in dirs.iter().enumerate() {
                    let dv: f64 = di.iter().map(|&(a, d)| d.dot(&(plus[a] - minus[a]))).sum::<f64>() / (2.0 * delta);
                    let wij = w[i * dirs.len() + j];
                    println!("θ = {theta}: W[{i}][{j}] = {wij:.6e}, dv/df = {dv:.6e}");
                    assert!((dv - wij).abs() < 1e-6 * w[j * dirs.len() + j].abs(), "θ = {theta}: W[{i}][{j}]");
                }
            }
        }
    }

    /// K x = R solved by the factorisation, for a grain factorised column by
    /// column (h = 2 mm, 218 dofs) and ones factorised supernodally (h = 0.5 mm,
    /// 2738 dofs; h = 2 mm with quadratic B-splines, whose tangent is denser):
    /// ‖K x − R‖ against ‖R‖. A backward-stable solve leaves
    /// ‖K x − R‖ ≈ ε ‖K‖ ‖x‖, a few 1e-16 ‖R‖ here (printed); 1e-9 is far
    /// above that and far below the O(1) of a wrong or mispermuted solve.
    #[test]
    fn both_cholesky_variants_solve_the_tangent_system_and_give_its_compliance() {
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 100e6, mu: 1.5e6 }));
        let c = Vec2::new(0.0, 0.01);
        let (bilinear, spline) = (ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline);
        for (h, shape, supernodal) in [(2e-3, bilinear, false), (0.5e-3, bilinear, true), (2e-3, spline, true)] {
            let grain = Grain::disk(c, 0.02, h, 2, 990.0, Vec2::zeros(), m);
            let grid = Grid::new(Vec2::zeros(), h).with_shape(shape);
            let mut sys = GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None)
                .unwrap()
                .with_kinematics(Kinematics::FBar, &grain);
            let n = sys.nodes.len();
            for (a, u) in sys.u.iter_mut().enumerate() {
                let x = grid.node_position(sys.nodes[a]) - c;
                *u = Vec2::new(2e-4 * x.x + 1e-4 * x.y, -3e-4 * x.y + 5e-7 * (a % 7) as f64);
            }
            let zero = vec![Vec2::zeros(); n];
            let dt = 1e-5;
            let at = sys.iterate(&grain, dt, (&zero, &zero), &sys.u).unwrap();
            let mut r = vec![0.0; 2 * n];
            let (_, internal) = sys.residual(&grain, dt, (&zero, &zero), &at.deformed, &mut r).unwrap();
            let values = sys.stiffness(&grain, dt, (&at.deformed, &internal.response), Tangent::Consistent);
            assert_eq!(sys.solver.cholesky(&sys.pattern, &values), Ok(true));
            assert_eq!(sys.pattern.ordering.is_supernodal(), supernodal, "{} dofs", 2 * n);
            let mut x = r.clone();
            sys.solver.solve_last(&sys.pattern, &mut x, 2 * n).unwrap();
            let mut kx = vec![0.0; 2 * n];
            let full = sys.pattern.full(&values);
            for j in 0..2 * n {
                for k in sys.pattern.col_ptr[j] as usize..sys.pattern.col_ptr[j + 1] as usize {
                    kx[sys.pattern.row_idx[k] as usize] += full[k] * x[j];
                }
            }
            let err = kx.iter().zip(&r).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt() / norm(&r);
            println!("h = {h}, {shape:?}: {} dofs, supernodal {supernodal}: ‖Kx − R‖/‖R‖ = {err:.1e}", 2 * n);
            assert!(err < 1e-9, "h = {h}: relative residual {err:e}");
            // The compliance from one forward pass, y_i · y_j, against d_iᵀ (K⁻¹ d_j)
            // from full solves: the same to round-off, and symmetric to the bit.
            let dirs: Vec<Direction> = (0..70)
                .map(|j| {
                    (0..3).map(|k| ((7 * j + 11 * k) % n, Vec2::new(1.0 + k as f64, (j % 5) as f64 - 2.0))).collect()
                })
                .collect();
            let w = sys.cholesky_compliance(&dirs, dt).expect("a Cholesky factorisation");
            let solved = sys.lu_compliance(&dirs, dt);
            let scale = solved.iter().fold(0.0, |a: f64, b| a.max(b.abs()));
            let m = dirs.len();
            let worst = w.iter().zip(&solved).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / scale;
            println!("  compliance of {m} directions: largest difference {worst:.1e} of the largest entry");
            assert!(worst < 1e-10, "h = {h}: the forward-pass compliance is {worst:e} off the solved one");
            assert!((0..m).all(|i| (0..m).all(|j| w[i * m + j] == w[j * m + i])), "not symmetric");
        }
    }

    /// The projected tangent K_P (`Tangent::Projected`) of a compressed grain
    /// against the consistent K: each point's block loses its negative part,
    /// so K − K_P = Σ_p neg(K_p) is negative semi-definite and K_P − M/Δt²
    /// positive semi-definite. Checked on 40 pseudo-random vectors x, as
    /// xᵀ(K − K_P)x ≤ 0 and xᵀ(K_P − M/Δt²)x ≥ 0 to 1e-12 of xᵀ|K|x (the
    /// eigendecompositions' round-off); a term the projected assembly drops
    /// or counts twice (F-bar's cell curvature, which the consistent one adds
    /// per cell) breaks the first. The compression makes the projection act:
    /// K_P differs from K by more than 1e-6 of K's largest entry.
    #[test]
    fn the_projected_tangent_removes_only_negative_parts() {
        let h = 2e-3;
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let c = Vec2::new(0.0, 0.01);
        let dt = 1e-4;
        for (kinematics, shape) in
            [Kinematics::Standard, Kinematics::FBar].into_iter().flat_map(|k| SHAPES.map(|s| (k, s)))
        {
            let grain = Grain::disk(c, 0.02, h, 2, 990.0, Vec2::zeros(), m);
            let grid = Grid::new(Vec2::zeros(), h).with_shape(shape);
            let mut sys =
                GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_kinematics(kinematics, &grain);
            let n = sys.nodes.len();
            for (a, u) in sys.u.iter_mut().enumerate() {
                let x = grid.node_position(sys.nodes[a]) - c;
                *u = Vec2::new(0.02 * x.x + 0.05 * x.x * x.y / 0.01, -0.15 * x.y + 1e-5 * (a % 5) as f64);
            }
            let zero = vec![Vec2::zeros(); n];
            let at = sys.iterate(&grain, dt, (&zero, &zero), &sys.u).unwrap();
            let mut r = vec![0.0; 2 * n];
            let (_, internal) = sys.residual(&grain, dt, (&zero, &zero), &at.deformed, &mut r).unwrap();
            let response = (&at.deformed, &internal.response);
            let k = sys.stiffness(&grain, dt, response, Tangent::Consistent);
            let kp = sys.stiffness(&grain, dt, response, Tangent::Projected);
            let form = |values: &[f64], x: &[f64]| {
                let values = sys.pattern.full(values);
                let mut s = 0.0;
                for col in 0..2 * n {
                    for e in sys.pattern.col_ptr[col] as usize..sys.pattern.col_ptr[col + 1] as usize {
                        s += x[sys.pattern.row_idx[e] as usize] * values[e] * x[col];
                    }
                }
                s
            };
            let largest = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let moved = k.iter().zip(&kp).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(moved > 1e-6 * largest, "{kinematics:?} {shape:?}: the projection changed nothing");
            let mut mass_term = vec![0.0; k.len()];
            sys.pattern.add_mass(&mut mass_term, &sys.mass, dt);
            let abs_k: Vec<f64> = k.iter().map(|v| v.abs()).collect();
            for trial in 0..40 {
                let x: Vec<f64> = (0..2 * n).map(|i| ((i * 7919 + trial * 104729) as f64 * 0.618).sin()).collect();
                let scale = form(&abs_k, &x);
                let removed = form(&k, &x) - form(&kp, &x);
                let positive = form(&kp, &x) - form(&mass_term, &x);
                assert!(removed <= 1e-12 * scale, "{kinematics:?} {shape:?}: xᵀ(K − K_P)x = {removed:e} > 0");
                assert!(positive >= -1e-12 * scale, "{kinematics:?} {shape:?}: xᵀ(K_P − M/Δt²)x = {positive:e} < 0");
            }
            println!("{kinematics:?} {shape:?}: K_P moved {:.1e} of K's largest entry", moved / largest);
        }
    }

    /// The tangent K = −∂R/∂u against central differences of the residual,
    /// for both kinematics and both kinds of shape functions, on disks in 2D
    /// (both layouts) and a sphere in 3D (step 1e-9 m on displacements of
    /// ~1e-5 m: truncation ~1e-8 relative, round-off ~ε|R|/1e-9 ~ 1e-7
    /// relative; a missing or wrong term is O(1)): 1e-5 relative to the
    /// column's norm.
    #[test]
    fn tangent_matches_finite_differences() {
        let h = 2e-3;
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 100e6, mu: 1.5e6 }));
        let cases = [Kinematics::Standard, Kinematics::FBar].into_iter().flat_map(|k| SHAPES.map(|s| (k, s)));
        for (kinematics, shape) in cases {
            let c = Vec2::new(0.0, 0.01);
            let grid = Grid::new(Vec2::zeros(), h).with_shape(shape);
            for rings in [false, true] {
                let grain = if rings {
                    Grain::disk_rings(c, 0.02, h, 2, 990.0, Vec2::zeros(), m)
                } else {
                    Grain::disk(c, 0.02, h, 2, 990.0, Vec2::zeros(), m)
                };
                let worst = tangent_against_differences::<2, MAX_STENCIL>(&grain, &grid, c, kinematics);
                println!("2D {kinematics:?} {shape:?} rings {rings}: worst relative column error {worst:.2e}");
                assert!(worst < 1e-5, "2D {kinematics:?} {shape:?}: tangent off by {worst:.2e}");
            }
            let c = Vec3::new(0.0013, 0.01, -0.0007);
            let sphere = Grain::sphere(c, 0.012, h, 2, 990.0, Vec3::zeros(), m);
            let grid = Grid::new(Vec3::zeros(), h).with_shape(shape);
            let worst = tangent_against_differences::<3, MAX_STENCIL_3D>(&sphere, &grid, c, kinematics);
            println!("3D {kinematics:?} {shape:?}: worst relative column error {worst:.2e}");
            assert!(worst < 1e-5, "3D {kinematics:?} {shape:?}: tangent off by {worst:.2e}");
        }
    }

    /// The largest relative error of every seventh column of K against the
    /// central differences of R (`tangent_matches_finite_differences`), at a
    /// displacement with shear, stretch and a node-by-node ripple about `c`.
    fn tangent_against_differences<const D: usize, const S: usize>(
        grain: &Grain<D>,
        grid: &Grid<D>,
        c: Vector<D>,
        kinematics: Kinematics,
    ) -> f64
    where
        Grid<D>: Restrict<D, S>,
        Space<D>: Dimension<D>,
    {
        let mut sys = GrainSystem::<D, S>::new(0, grain, grid, None).unwrap().with_kinematics(kinematics, grain);
        let n = sys.nodes.len();
        for (a, u) in sys.u.iter_mut().enumerate() {
            let x = grid.node_position(sys.nodes[a]) - c;
            *u = Vector::<D>::from_fn(|k, _| match k {
                0 => 2e-4 * x[0] + 1e-4 * x[1] + 3e-4 * x[0] * x[1] / 0.01,
                1 => -3e-4 * x[1] + 5e-5 * (a % 7) as f64 * 1e-2,
                _ => 1e-4 * x[2] - 2e-4 * x[0] * x[2] / 0.01,
            });
        }
        let zero = vec![Vector::<D>::zeros(); n];
        let dt = 1e-6;
        let residual = |sys: &GrainSystem<D, S>| {
            let mut r = vec![0.0; D * n];
            let at = sys.iterate(grain, dt, (&zero, &zero), &sys.u).unwrap();
            sys.residual(grain, dt, (&zero, &zero), &at.deformed, &mut r).unwrap();
            r
        };
        let at = sys.iterate(grain, dt, (&zero, &zero), &sys.u).unwrap();
        let mut r = vec![0.0; D * n];
        let (_, internal) = sys.residual(grain, dt, (&zero, &zero), &at.deformed, &mut r).unwrap();
        let values = sys.stiffness(grain, dt, (&at.deformed, &internal.response), Tangent::Consistent);
        let full = sys.pattern.full(&values);
        let eps = 1e-9;
        let mut worst: f64 = 0.0;
        for j in (0..D * n).step_by(7) {
            let u0 = sys.u.clone();
            sys.u[j / D][j % D] += eps;
            let rp = residual(&sys);
            sys.u = u0.clone();
            sys.u[j / D][j % D] -= eps;
            let rm = residual(&sys);
            sys.u = u0;
            let mut col = vec![0.0; D * n];
            let (s, e) = (sys.pattern.col_ptr[j] as usize, sys.pattern.col_ptr[j + 1] as usize);
            for k in s..e {
                col[sys.pattern.row_idx[k] as usize] = full[k];
            }
            let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
            let err = (0..D * n).map(|i| (col[i] + (rp[i] - rm[i]) / (2.0 * eps)).powi(2)).sum::<f64>().sqrt();
            worst = worst.max(err / norm);
        }
        worst
    }
}
