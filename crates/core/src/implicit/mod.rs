//! The implicit grain solver (paper §4, Appendix A): for one grain and one
//! step, P2G on the grain's window, then Newton on the nodal displacement u
//! with the consistent tangent and a sparse direct solve.

/// Calls `self.f::<N>(args)` with N the grain's stencil length in dimension
/// `$d` (4 bilinear or 9 quadratic B-spline in 2D, 8 trilinear or 27 in 3D),
/// so that the point kernels' loops have constant trip counts.
macro_rules! by_stencil {
    ($d:expr, $self:ident . $f:ident ( $($arg:expr),* )) => {
        match ($d, $self.stencil_len()) {
            (2, 4) => $self.$f::<4>($($arg),*),
            (2, 9) => $self.$f::<9>($($arg),*),
            (3, 8) => $self.$f::<8>($($arg),*),
            (3, 27) => $self.$f::<27>($($arg),*),
            (d, n) => unreachable!("stencils have 4 or 9 nodes in 2D, 8 or 27 in 3D, not {n} in {d}D"),
        }
    };
}

mod assembly;
mod explicit;
mod fbar;
mod linear_solve;
mod newton;

pub use explicit::explicit_update;
pub use fbar::Kinematics;
pub use newton::NewtonParams;

use std::time::Instant;

use rustc_hash::FxHashMap;

use crate::contact::Weights;
use crate::dimension::{Dimension, Space};
use crate::error::SolverError;
use crate::grain::{Grain, Transfer};
use crate::grid::{
    Grid, Mat2, Matrix, NodeIndex, Restrict, ShapeFunctions, Stencil, Vec2, Vector, Window, MAX_STENCIL,
};
use crate::material::Tensor2;
use assembly::Pattern;
use linear_solve::LinearSolver;

/// Nodal masses below this fraction of the grain's largest nodal mass are
/// dropped: such a node only touches a point through a weight of ~1e-12 and
/// would make the tangent singular to round-off.
const MASS_CUTOFF: f64 = 1e-12;

/// `MASS_CUTOFF` of quadratic B-splines, whose points' shape functions are
/// then restricted to the nodes kept (`Grid::restricted`).
///
/// A B-spline node beyond a grain's surface that only points at the edge of
/// its support reach, ε of a cell inside it (N_i = ε²/2, |∇N_i| = ε/h), moves
/// those points' F alone, and the mode it gives them has a stiffness, a mass
/// and a contact load that all scale alike in ε, so a small ε does not make
/// it harmless: with F-bar only their cell's mean volume change constrains it,
/// and compressed under a plate Newton creeps along such nodes where a
/// flattened row of points crosses a half-cell line. Dropping them and
/// restricting the shape functions by moving least squares keeps the
/// partition of unity and linear reproduction, so the transfers keep mass and
/// momenta exactly and rigid motions strain nothing; a point gives up N_i <
/// 4e-5 and |∇N_i| h < 0.008. The value covers the creeping nodes measured at
/// D/40 (≤ 9e-6 of the largest nodal mass); from 3e-5 up the frictionless
/// two-disk stack of `tests/verification/test_pair_fe.py` slides apart much
/// sooner, for a reason not found (docs/method.md, "Contacts at material
/// points", its D/40 paragraph, has the measurements).
const BSPLINE_MASS_CUTOFF: f64 = 1e-5;

/// The `MASS_CUTOFF` of shape functions `shape`.
fn mass_cutoff(shape: ShapeFunctions) -> f64 {
    match shape {
        ShapeFunctions::Bilinear => MASS_CUTOFF,
        ShapeFunctions::QuadraticBSpline => BSPLINE_MASS_CUTOFF,
    }
}

/// The shape functions of a grain's points at x_p^n: their stencils, the
/// window that encloses them, which of its nodes are kept (hold more than the
/// cutoff of `mass_cutoff`), and which points' shape functions are restricted
/// to the nodes kept (quadratic B-splines, `BSPLINE_MASS_CUTOFF`; a bilinear
/// point keeps its stencil and only loses the nodes dropped).
pub(crate) struct PointShapes<const D: usize = 2, const S: usize = MAX_STENCIL> {
    pub stencils: Vec<Stencil<D, S>>,
    pub window: Window<D>,
    /// The window's local index of each stencil node (`u32::MAX` past the
    /// stencil's length), found once for every use.
    pub locals: Vec<[u32; S]>,
    pub kept: Vec<bool>,
    pub restricted: Vec<bool>,
}

impl<const D: usize, const S: usize> PointShapes<D, S>
where
    Grid<D>: Restrict<D, S>,
{
    /// The shape functions of points at `x` of masses `mass` on `grid`.
    pub fn new(grid: &Grid<D>, x: &[Vector<D>], mass: &[f64]) -> PointShapes<D, S> {
        let mut stencils: Vec<Stencil<D, S>> = x.iter().map(|x| grid.stencil_sized(x)).collect();
        let window = Window::enclosing(&stencils);
        let locals: Vec<[u32; S]> = stencils
            .iter()
            .map(|st| {
                std::array::from_fn(|k| match k < st.len {
                    true => window.local(st.node(k)).expect("stencil inside its window") as u32,
                    false => u32::MAX,
                })
            })
            .collect();
        let mut nodal = vec![0.0; window.len()];
        for (p, st) in stencils.iter().enumerate() {
            for k in 0..st.len {
                nodal[locals[p][k] as usize] += mass[p] * st.n[k];
            }
        }
        let cutoff = mass_cutoff(grid.shape) * nodal.iter().cloned().fold(0.0, f64::max);
        let kept: Vec<bool> = nodal.iter().map(|&m| m > cutoff).collect();
        let mut restricted = vec![false; x.len()];
        if grid.shape == ShapeFunctions::QuadraticBSpline {
            for (p, st) in stencils.iter_mut().enumerate() {
                let keep: [bool; S] = std::array::from_fn(|k| k < st.len && kept[locals[p][k] as usize]);
                if keep[..st.len].iter().any(|&k| !k) {
                    *st = grid.restrict(&x[p], st, &keep);
                    restricted[p] = true;
                }
            }
        }
        PointShapes { stencils, window, locals, kept, restricted }
    }

    /// D_p = Σ_i N_i (x_i − x_p) ⊗ (x_i − x_p) of point `p` at `x` (APIC's
    /// inertia, `Grid::affine_inertia`), with its restricted shape functions
    /// where they are.
    pub fn inertia(&self, grid: &Grid<D>, p: usize, x: &Vector<D>) -> Matrix<D> {
        match self.restricted[p] {
            false => grid.affine_inertia(x),
            true => grid.inertia_of(x, &self.stencils[p]),
        }
    }
}

/// The deformation of a trial displacement (see `GrainSystem::deformations`).
pub(crate) struct Deformed {
    pub finc: Vec<Tensor2>,
    pub f_new: Vec<Tensor2>,
    pub dj: Vec<f64>,
    /// ΔJ̄ per cell (F-bar only).
    pub dj_bar: Vec<f64>,
}

/// How a step treats inertia.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// The step carries the momentum of t_n: backward Euler (eqs. 10–12),
    /// or with θ < 1 Moreau–Jean's θ-method (`StepParams::theta`).
    Dynamic,
    /// Quasi-static loading: every step starts from rest, so E of
    /// `newton` keeps only Σ m_i |u_i|² / (2Δt²) of the inertia — a
    /// proximal term that holds grains without contacts in place and whose
    /// force, the out-of-balance M u/Δt², falls as (t_e/Δt)² against the
    /// elastic forces of a grain of elastic time t_e, at a fixed displacement
    /// per step. Points leave the step at the rate u/Δt (PIC).
    QuasiStatic,
}

/// Wall time spent in the phases of the grain solver (s), for benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// P2G and G2P.
    pub transfers: f64,
    /// Stress, tangent, residual and assembly of K.
    pub assembly: f64,
    /// Numeric (and, when the pattern changed, symbolic) factorisation.
    pub factorisation: f64,
    /// Triangular solves.
    pub solve: f64,
}

impl std::ops::AddAssign for Timings {
    fn add_assign(&mut self, o: Timings) {
        self.transfers += o.transfers;
        self.assembly += o.assembly;
        self.factorisation += o.factorisation;
        self.solve += o.solve;
    }
}

/// Seconds since `start`.
pub(crate) fn since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64()
}

/// One grain's grid state for one step: its window, the active nodes (with
/// mass), the nodal masses and velocities at t_n, and the Newton scratch.
pub struct GrainSystem<const D: usize = 2, const S: usize = MAX_STENCIL>
where
    Space<D>: Dimension<D>,
{
    pub grain_id: usize,
    pub window: Window<D>,
    /// Common-grid index of each active node.
    pub nodes: Vec<NodeIndex<D>>,
    /// Active node of each window node, `u32::MAX` where inactive.
    active_of_local: Vec<u32>,
    /// Shape functions of every material point at x_p^n.
    stencils: Vec<Stencil<D, S>>,
    /// Active node of each stencil entry (`u32::MAX`: dropped node, N ≈ 0,
    /// or past the stencil's length).
    stencil_nodes: Vec<[u32; S]>,
    /// Whether each point's shape functions are restricted to the nodes kept
    /// (`BSPLINE_MASS_CUTOFF`).
    restricted: Vec<bool>,
    /// Lumped nodal mass m_i = Σ_p m_p N_i(x_p) (eq. 4).
    pub mass: Vec<f64>,
    /// Nodal mass gradient ∇m_i = Σ_p m_p ∇N_i(x_p), for contact normals.
    pub mass_gradient: Vec<Vector<D>>,
    /// Nodal velocity at t_n from P2G (eq. 5).
    pub velocity: Vec<Vector<D>>,
    /// Nodal displacement over the step (the unknown).
    pub u: Vec<Vector<D>>,
    pattern: Pattern,
    /// Time spent in this step's phases.
    pub timings: Timings,
    /// How F follows u, and the cells of F-bar.
    kinematics: Kinematics,
    integrator: Integrator,
    /// θ of Moreau and Jean's θ-method in a dynamic step (Jean 1999, *The
    /// non-smooth contact dynamics method*, CMAME 177): over the step
    /// u = Δt (θ v_{n+1} + (1 − θ) v_n) and
    /// M (v_{n+1} − v_n) = Δt (θ f_{n+1} + (1 − θ) f_n + f_c), f the
    /// internal and external forces, the contact impulse Δt f_c acting on
    /// v_{n+1}, which the Signorini and Coulomb conditions read. θ = 1 is
    /// backward Euler (eqs. 10–12), which damps an oscillation of frequency ω
    /// by 1/√(1 + (ωΔt)²) a step; θ = ½ is the trapezoidal rule, which keeps
    /// the amplitude of a linear oscillation at any Δt. Divided by θ, the
    /// balance is backward Euler's with the inertia M/(θΔt)² about the
    /// displacement Δt v_n and the fixed force (f_ext + f_c + (1 − θ) f_n)/θ,
    /// f_n the internal force at u = 0: the gradient of an incremental
    /// potential still (`newton`). 1 in a quasi-static step.
    theta: f64,
    /// (1 − θ) f_n per active node; empty where θ = 1.
    start_force: Vec<Vector<D>>,
    transfer: Transfer,
    cells: Option<fbar::Cells>,
    /// References of eq. (16) for the current step.
    reference: Option<newton::Reference>,
    /// The last solve's solution, for the next solve from it (`newton::Settled`).
    settled: Option<newton::Settled<D>>,
    /// E and its round-off scale at the last solve's solution.
    potential: (f64, f64),
    /// The stored energy's curvature along the step's rotation at the last
    /// solve's solution (`rotation_limit`).
    rotation_curvature: f64,
    /// K at the last converged solve (for the contact compliance).
    tangent: Vec<f64>,
    /// The last compliance, kept while its inputs stay the same.
    compliance: Option<Compliance<D>>,
    /// The grid cell of each point (points share a cell when their stencils
    /// do), numbered in order of first appearance.
    cell_of_point: Vec<usize>,
    /// The points of each cell, cell by cell in increasing order (cell c's
    /// are `points_by_cell[cell_start[c]..cell_start[c + 1]]`): the tangent
    /// sums a cell's point blocks before it adds them to K.
    points_by_cell: Vec<u32>,
    cell_start: Vec<u32>,
    /// The cell of each lowest stencil node.
    cell_of_lowest: FxHashMap<NodeIndex<D>, usize>,
    /// Tangent entries of each cell's block (see `Pattern::point_slots`),
    /// `block_len` per cell.
    slots: Vec<u32>,
    /// g_k = F_nᵀ ∇N_k(x_p^n) of every point's stencil nodes
    /// (`assembly::pulled_gradients`), stencil by stencil: fixed over the
    /// step, so computed once for all its residuals and tangents.
    gradients: Vec<Vector<D>>,
    /// |g_k|, in the same order.
    gradient_norms: Vec<f64>,
    solver: LinearSolver,
}

/// The points of each of `count` cells in increasing order, and where each
/// cell's run starts (`GrainSystem::points_by_cell`).
fn group_by_cell(cell_of_point: &[usize], count: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; count + 1];
    for &c in cell_of_point {
        start[c + 1] += 1;
    }
    for c in 0..count {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut points = vec![0u32; cell_of_point.len()];
    for (p, &c) in cell_of_point.iter().enumerate() {
        points[next[c] as usize] = p as u32;
        next[c] += 1;
    }
    (points, start)
}

/// g_k = F_nᵀ ∇N_k of every stencil node of every point, stencil by stencil.
fn pulled_gradients_of<const D: usize, const S: usize>(stencils: &[Stencil<D, S>], f_n: &[Tensor2]) -> Vec<Vector<D>> {
    let mut g = Vec::with_capacity(stencils.iter().map(|st| st.len).sum());
    for (st, f) in stencils.iter().zip(f_n) {
        match (D, st.len) {
            (2, 4) => g.extend(assembly::pulled_gradients::<D, 4, S>(f, &st.grad)),
            (2, 9) => g.extend(assembly::pulled_gradients::<D, 9, S>(f, &st.grad)),
            (3, 8) => g.extend(assembly::pulled_gradients::<D, 8, S>(f, &st.grad)),
            (3, 27) => g.extend(assembly::pulled_gradients::<D, 27, S>(f, &st.grad)),
            (d, n) => unreachable!("stencils have 4 or 9 nodes in 2D, 8 or 27 in 3D, not {n} in {d}D"),
        }
    }
    g
}

/// A compliance W and what it was computed from: the factorisation
/// (`LinearSolver::generation`), the contact directions and Δt.
struct Compliance<const D: usize> {
    generation: u64,
    dirs: Vec<Direction<D>>,
    dt: f64,
    w: Vec<f64>,
}

/// A contact direction of `GrainSystem::compliance`: a sparse vector over
/// the grain's active nodes, (node, its vector).
pub type Direction<const D: usize = 2> = Vec<(usize, Vector<D>)>;

/// Contact directions solved together by `GrainSystem::lu_compliance`.
const COMPLIANCE_BLOCK: usize = 64;

impl<const D: usize, const S: usize> GrainSystem<D, S>
where
    Grid<D>: Restrict<D, S>,
    Space<D>: Dimension<D>,
{
    /// P2G: window, active nodes, masses, momenta (eq. 5) and the sparsity
    /// pattern of the tangent. `previous` donates its symbolic factorisation
    /// when the active nodes are unchanged (the common case in slow motion).
    /// Err where faer cannot analyse the pattern (its indices overflow, or
    /// memory runs out).
    pub fn new(
        grain_id: usize,
        grain: &Grain<D>,
        grid: &Grid<D>,
        previous: Option<GrainSystem<D, S>>,
    ) -> Result<GrainSystem<D, S>, SolverError> {
        let start = Instant::now();
        let pts = &grain.points;
        let PointShapes { stencils, window, locals, kept, restricted } = PointShapes::new(grid, &pts.x, &pts.mass);
        let mut mass = vec![0.0; window.len()];
        let mut momentum = vec![Vector::<D>::zeros(); window.len()];
        let mut mass_gradient = vec![Vector::<D>::zeros(); window.len()];
        for (p, st) in stencils.iter().enumerate() {
            for k in 0..st.len {
                let l = locals[p][k] as usize;
                let w = pts.mass[p] * st.n[k];
                mass[l] += w;
                momentum[l] += pts.v[p] * w;
                mass_gradient[l] += st.grad[k] * pts.mass[p];
            }
        }
        let mut active_of_local = vec![u32::MAX; window.len()];
        let mut nodes = Vec::new();
        for (l, &k) in kept.iter().enumerate() {
            if k {
                active_of_local[l] = nodes.len() as u32;
                nodes.push(window.node(l));
            }
        }
        let active: Vec<usize> = (0..window.len()).filter(|&l| active_of_local[l] != u32::MAX).collect();
        let stencil_nodes: Vec<[u32; S]> = locals
            .iter()
            .map(|local| local.map(|l| if l == u32::MAX { u32::MAX } else { active_of_local[l as usize] }))
            .collect();
        // The same window and active nodes give the same pattern, and a cell
        // of the same lowest node the same slots: kept from the last step
        // (moved whole where every cell is the last step's, in its order).
        let previous = previous.filter(|prev| prev.window == window && prev.nodes == nodes);
        let mut cells = FxHashMap::default();
        let mut first_point = Vec::new();
        let cell_of_point = stencils
            .iter()
            .enumerate()
            .map(|(p, st)| {
                *cells.entry(st.lowest).or_insert_with(|| {
                    first_point.push(p);
                    first_point.len() - 1
                })
            })
            .collect::<Vec<usize>>();
        let block_len = stencils.first().map_or(0, |st| D * D * st.len * st.len);
        let (pattern, slots, solver) = match previous {
            Some(prev) if prev.cell_of_lowest == cells => (prev.pattern, prev.slots, prev.solver.symbolic_only()),
            Some(prev) => {
                let mut slots = Vec::with_capacity(cells.len() * block_len);
                for &p in &first_point {
                    match prev.cell_of_lowest.get(&stencils[p].lowest) {
                        Some(&c) => slots.extend_from_slice(&prev.slots[c * block_len..(c + 1) * block_len]),
                        None => slots.extend(prev.pattern.point_slots(&stencil_nodes[p][..stencils[p].len])),
                    }
                }
                (prev.pattern, slots, prev.solver.symbolic_only())
            }
            None => {
                let pattern = Pattern::new(&window, &active_of_local, nodes.len(), grid.shape.reach())
                    .map_err(|message| SolverError::Factorisation { grain: grain_id, message })?;
                let slots = first_point
                    .iter()
                    .flat_map(|&p| pattern.point_slots(&stencil_nodes[p][..stencils[p].len]))
                    .collect();
                (pattern, slots, LinearSolver::new())
            }
        };
        let (points_by_cell, cell_start) = group_by_cell(&cell_of_point, cells.len());
        let gradients = pulled_gradients_of(&stencils, &pts.f);
        let gradient_norms = gradients.iter().map(|g| g.norm()).collect();
        let timings = Timings { transfers: since(start), ..Default::default() };
        Ok(GrainSystem {
            grain_id,
            timings,
            kinematics: Kinematics::Standard,
            integrator: Integrator::Dynamic,
            theta: 1.0,
            start_force: Vec::new(),
            transfer: Transfer::Flip { pic_fraction: 0.0 },
            cells: None,
            window,
            velocity: active.iter().map(|&l| momentum[l] / mass[l]).collect(),
            mass: active.iter().map(|&l| mass[l]).collect(),
            mass_gradient: active.iter().map(|&l| mass_gradient[l]).collect(),
            u: vec![Vector::<D>::zeros(); nodes.len()],
            nodes,
            active_of_local,
            stencils,
            stencil_nodes,
            restricted,
            tangent: Vec::new(),
            compliance: None,
            potential: (0.0, 0.0),
            rotation_curvature: 0.0,
            reference: None,
            settled: None,
            pattern,
            cell_of_point,
            points_by_cell,
            cell_start,
            cell_of_lowest: cells,
            slots,
            gradients,
            gradient_norms,
            solver,
        })
    }

    /// Switches the point kinematics (standard by default).
    pub fn with_kinematics(mut self, kinematics: Kinematics, grain: &Grain<D>) -> GrainSystem<D, S> {
        self.kinematics = kinematics;
        self.cells = (kinematics == Kinematics::FBar).then(|| {
            let pts = &grain.points;
            let volumes: Vec<f64> = pts.f.iter().zip(&pts.vol0).map(|(f, v)| f.determinant() * v).collect();
            fbar::Cells::new(&self.cell_of_point, self.slots.len() / self.block_len(), &volumes)
        });
        self
    }

    /// Sets how the step treats inertia (dynamic by default) and, for a
    /// dynamic step, its θ (`theta`; 1 by default, and ignored quasi-statically).
    /// With θ < 1 it computes f_n, so the kinematics must be set before.
    pub fn with_integrator(mut self, integrator: Integrator, theta: f64, grain: &Grain<D>) -> GrainSystem<D, S> {
        self.integrator = integrator;
        self.theta = if integrator == Integrator::Dynamic { theta } else { 1.0 };
        self.start_force = Vec::new();
        if self.theta < 1.0 {
            let f_n = self.start_internal_force(grain);
            self.start_force = f_n.iter().map(|f| f * (1.0 - self.theta)).collect();
        }
        self
    }

    /// θΔt, the step whose inertia M/(θΔt)² the balance divided by θ carries
    /// (`theta`).
    pub(crate) fn inertia_step(&self, dt: f64) -> f64 {
        self.theta * dt
    }

    /// Sets what the points' velocities carry (FLIP without PIC by default).
    /// APIC adds each point's affine momentum to its nodes,
    /// m_i v_i += Σ_p m_p B_p a_i(x_p) (`Grid::affine_weights`): with B_p = C D_p
    /// that is Σ_p N_i m_p C (x_i − x_p) (`Grid::affine_inertia`), which keeps
    /// Σ_i m_i v_i and adds the points' affine spin to Σ_i x_i × m_i v_i.
    pub fn with_transfer(mut self, transfer: Transfer, grain: &Grain<D>, grid: &Grid<D>) -> GrainSystem<D, S> {
        self.transfer = transfer;
        if transfer == Transfer::Apic {
            let pts = &grain.points;
            let mut affine = vec![Vector::<D>::zeros(); self.nodes.len()];
            for (p, st) in self.stencils.iter().enumerate() {
                let weights = match self.restricted[p] {
                    false => grid.affine_weights(&pts.x[p], st),
                    true => grid.affine_weights_of(&pts.x[p], st),
                };
                for (k, &a) in self.stencil_nodes[p].iter().enumerate() {
                    if a != u32::MAX {
                        affine[a as usize] += pts.b[p] * weights[k] * pts.mass[p];
                    }
                }
            }
            for ((v, a), m) in self.velocity.iter_mut().zip(&affine).zip(&self.mass) {
                *v += a / *m;
            }
        }
        self
    }

    /// The nodal velocity whose momentum the step carries: v_n, or zero in
    /// a quasi-static step.
    pub(crate) fn carried_velocity(&self, node: usize) -> Vector<D> {
        match self.integrator {
            Integrator::Dynamic => self.velocity[node],
            Integrator::QuasiStatic => Vector::<D>::zeros(),
        }
    }

    /// F_{n+1} of every point for displacement `u`, with the increments and
    /// (F-bar) the cell means ΔJ̄; or the first point with J ≤ 0 or NaN.
    pub(crate) fn deformations(&self, grain: &Grain<D>, u: &[Vector<D>]) -> Result<Deformed, (usize, f64)> {
        let pts = &grain.points;
        let finc: Vec<Tensor2> = by_stencil!(D, self.increments(pts.len(), u));
        let dj: Vec<f64> = finc.iter().map(|f| f.determinant()).collect();
        if let Some(p) = dj.iter().position(|j| j.is_nan() || *j <= 0.0) {
            return Err((p, dj[p] * pts.f[p].determinant()));
        }
        let Some(cells) = &self.cells else {
            let f_new = finc.iter().zip(&pts.f).map(|(fi, f)| fi * f).collect();
            return Ok(Deformed { finc, f_new, dj, dj_bar: Vec::new() });
        };
        let dj_bar = cells.mean(&self.cell_of_point, &dj);
        if let Some(p) = (0..pts.len()).find(|&p| !(dj_bar[self.cell_of_point[p]] > 0.0)) {
            return Err((p, dj_bar[self.cell_of_point[p]] * pts.f[p].determinant()));
        }
        let f_new = (0..pts.len())
            .map(|p| {
                // β = (ΔJ̄/ΔJ)^{1/D}, of the in-plane part of a plane-strain F in 2D.
                let ratio = dj_bar[self.cell_of_point[p]] / dj[p];
                let mut fbar = finc[p] * if D == 2 { ratio.sqrt() } else { ratio.cbrt() };
                if D == 2 {
                    fbar[(2, 2)] = 1.0;
                }
                fbar * pts.f[p]
            })
            .collect();
        Ok(Deformed { finc, f_new, dj, dj_bar })
    }

    /// F_inc of the first `count` points (`increment`).
    fn increments<const N: usize>(&self, count: usize, u: &[Vector<D>]) -> Vec<Tensor2> {
        (0..count).map(|p| self.increment::<N>(p, u)).collect()
    }

    /// The incremental deformation gradient F_inc = I + Σ_i u_i ⊗ ∇N_i(x_p^n).
    fn increment<const N: usize>(&self, p: usize, u: &[Vector<D>]) -> Tensor2 {
        let mut finc = Tensor2::identity();
        let st = &self.stencils[p];
        for k in 0..N {
            let a = self.stencil_nodes[p][k];
            if a == u32::MAX {
                continue;
            }
            let (ui, g) = (u[a as usize], st.grad[k]);
            for r in 0..D {
                for c in 0..D {
                    finc[(r, c)] += ui[r] * g[c];
                }
            }
        }
        finc
    }

    /// Active nodes of each material point's stencil (`u32::MAX`: no mass).
    pub fn point_nodes(&self, p: usize) -> &[u32] {
        &self.stencil_nodes[p][..self.stencils[p].len]
    }

    /// Shape-function weights N_i(x_p^n) of material point `p`'s stencil, in the
    /// order of `point_nodes`.
    pub fn point_weights(&self, p: usize) -> &[f64] {
        &self.stencils[p].n[..self.stencils[p].len]
    }

    /// The shape functions of material point `p` at x_p^n.
    pub fn point_shape(&self, p: usize) -> &Stencil<D, S> {
        &self.stencils[p]
    }

    /// How many points have their shape functions restricted to the nodes
    /// kept (`BSPLINE_MASS_CUTOFF`).
    pub fn restricted_points(&self) -> usize {
        self.restricted.iter().filter(|&&r| r).count()
    }

    /// Entries of a point's block over its unknowns, (Dn)² for stencils of
    /// n nodes (the same for every point of the grid).
    pub(crate) fn block_len(&self) -> usize {
        D * D * self.stencil_len() * self.stencil_len()
    }

    /// Nodes of a point's stencil (the same for every point of the grid).
    fn stencil_len(&self) -> usize {
        self.stencils.first().map_or(4, |st| st.len)
    }

    /// Active node of a common-grid node, if this grain has mass there.
    pub fn active_node(&self, node: NodeIndex<D>) -> Option<usize> {
        let l = self.window.local(node)?;
        let a = self.active_of_local[l];
        (a != u32::MAX).then_some(a as usize)
    }

    /// Condensed compliance of this grain at its contact directions:
    /// W_ij = d_iᵀ K⁻¹ d_j / (θ²Δt) (`compliance_step`), the change of the
    /// velocity along d_i per unit force along d_j (Delassus operator), with
    /// the factorisation of the last
    /// Newton iteration: W only steers the contact iteration, whose fixed
    /// point is checked against true grain solves, so a tangent some iterates
    /// old (`NewtonParams::reuse_contraction`) costs nothing in accuracy.
    /// `dirs` are sparse vectors over the active nodes (`Direction`: one
    /// entry at a node contact, a point's stencil at a point contact); returns W row-major. Its cost
    /// counts as contact time, not in `timings`. A grain whose factorisation
    /// has not changed since the last call (its Newton took no step, or only
    /// chord steps) gets the same W again without a solve.
    pub fn compliance(&mut self, dirs: &[Direction<D>], dt: f64) -> Result<Vec<f64>, SolverError> {
        if !self.solver.has_factorisation() {
            self.solver
                .factorise(&self.pattern, &self.tangent)
                .map_err(|message| SolverError::Factorisation { grain: self.grain_id, message })?;
        }
        let generation = self.solver.generation();
        if let Some(c) = &self.compliance {
            if c.generation == generation && c.dirs == dirs && c.dt == dt {
                return Ok(c.w.clone());
            }
        }
        let w = self.cholesky_compliance(dirs, dt).unwrap_or_else(|| self.lu_compliance(dirs, dt));
        self.compliance = Some(Compliance { generation, dirs: dirs.to_vec(), dt, w: w.clone() });
        Ok(w)
    }

    /// θ²Δt: a contact force f along d_j adds f d_j/θ to the balance divided
    /// by θ (`theta`), which K⁻¹ makes a displacement, and v_{n+1} changes by
    /// that over θΔt.
    fn compliance_step(&self, dt: f64) -> f64 {
        self.theta * self.inertia_step(dt)
    }

    /// The directions as dense columns over the dofs, column-major.
    fn dense_directions(&self, dirs: &[Direction<D>]) -> Vec<f64> {
        let n = D * self.nodes.len();
        let mut x = vec![0.0; n * dirs.len()];
        for (j, dj) in dirs.iter().enumerate() {
            for &(a, d) in dj {
                for c in 0..D {
                    x[j * n + D * a + c] += d[c];
                }
            }
        }
        x
    }

    /// W from a Cholesky factorisation K = Pᵀ L Lᵀ P: with y_j = L⁻¹ P d_j,
    /// W_ij = y_i · y_j / (θ²Δt), one forward pass through the factor instead of
    /// the two of a solve, and W symmetric to the last bit. Memory of n × m
    /// for m directions. None when the factorisation is an LU.
    fn cholesky_compliance(&self, dirs: &[Direction<D>], dt: f64) -> Option<Vec<f64>> {
        let (m, n) = (dirs.len(), D * self.nodes.len());
        let mut y = self.dense_directions(dirs);
        self.solver.forward_last(&self.pattern, &mut y, n)?;
        let y = faer::MatRef::from_column_major_slice(&y, n, m);
        let mut gram = faer::Mat::<f64>::zeros(m, m);
        // On this thread: the grains' solves already run in parallel.
        faer::linalg::matmul::matmul(
            gram.as_mut(),
            faer::Accum::Replace,
            y.transpose(),
            y,
            1.0 / self.compliance_step(dt),
            faer::Par::Seq,
        );
        Some((0..m * m).map(|k| gram[(k / m, k % m)]).collect())
    }

    /// W from an LU: K⁻¹ d_j for a block of directions at a time, one pass
    /// through the factor per block and memory of n × COMPLIANCE_BLOCK.
    fn lu_compliance(&self, dirs: &[Direction<D>], dt: f64) -> Vec<f64> {
        let (m, n) = (dirs.len(), D * self.nodes.len());
        let mut w = vec![0.0; m * m];
        let step = self.compliance_step(dt);
        for first in (0..m).step_by(COMPLIANCE_BLOCK) {
            let block = &dirs[first..m.min(first + COMPLIANCE_BLOCK)];
            let mut x = self.dense_directions(block);
            self.solver.solve_last(&self.pattern, &mut x, n);
            for (j, xj) in x.chunks_exact(n).enumerate() {
                for (i, di) in dirs.iter().enumerate() {
                    let dot: f64 = di.iter().map(|&(a, d)| (0..D).map(|c| d[c] * xj[D * a + c]).sum::<f64>()).sum();
                    w[i * m + first + j] = dot / step;
                }
            }
        }
        w
    }

    /// Shares nodal forces out to the material points by mass,
    /// f_p = Σ_i (m_p N_i(x_p^n) / m_i) f_i: the shares of a node add up to
    /// its force, so the point field sums to the nodal total (for ParaView).
    pub fn to_points(&self, grain: &Grain<D>, nodal: &[Vector<D>]) -> Vec<Vector<D>> {
        let pts = &grain.points;
        (0..pts.len())
            .map(|p| {
                let mut f = Vector::<D>::zeros();
                for (k, &a) in self.stencil_nodes[p].iter().enumerate() {
                    if a != u32::MAX {
                        f += nodal[a as usize] * (pts.mass[p] * self.stencils[p].n[k] / self.mass[a as usize]);
                    }
                }
                f
            })
            .collect()
    }

    /// Nodal velocity at t_{n+1}: v = u / Δt (eq. 10), or with θ < 1
    /// v = (u/Δt − (1 − θ) v_n)/θ (`theta`).
    pub fn end_velocity(&self, node: usize, dt: f64) -> Vector<D> {
        let v = self.u[node] / dt;
        if self.theta < 1.0 {
            (v - self.velocity[node] * (1.0 - self.theta)) / self.theta
        } else {
            v
        }
    }

    /// g_k of point `p`'s N stencil nodes (`gradients`).
    #[inline(always)]
    pub(crate) fn point_gradients<const N: usize>(&self, p: usize) -> &[Vector<D>; N] {
        self.gradients[N * p..N * (p + 1)].try_into().expect("N is the stencil length")
    }

    /// |g_k| of point `p`'s N stencil nodes.
    #[inline(always)]
    pub(crate) fn point_gradient_norms<const N: usize>(&self, p: usize) -> &[f64] {
        &self.gradient_norms[N * p..N * (p + 1)]
    }

    /// The largest displacement of a material point over the step, max_p |Σ_i N_i u_i| (m):
    /// what the MPM CFL rule bounds.
    pub fn largest_point_displacement(&self) -> f64 {
        let moved = |(st, nodes): (&Stencil<D, S>, &[u32; S])| {
            (0..st.len)
                .filter(|&k| nodes[k] != u32::MAX)
                .fold(Vector::<D>::zeros(), |du, k| du + self.u[nodes[k] as usize] * st.n[k])
        };
        self.stencils.iter().zip(&self.stencil_nodes).map(|p| moved(p).norm()).fold(0.0, f64::max)
    }
}

/// The parts that read 2D kernels still: the contact weights and G2P's
/// angular-momentum correction.
impl GrainSystem {
    /// Velocity at t_{n+1} of the grain at a point contact: Σ_i w_i v_i over
    /// the grain's nodes and weights there.
    pub fn weighted_end_velocity(&self, weights: &Weights, dt: f64) -> Vec2 {
        weights.iter().map(|(a, n)| self.end_velocity(a, dt) * n).sum()
    }

    /// (active node, w_i) of point `p`'s stencil for the material at offset
    /// r from x_p^n, carried by the point's affine motion:
    /// w_i = N_i(x_p) + ∇N_i(x_p)·r, so that Σ_i w_i u_i = u_p + (∇u) r is
    /// the displacement the step's F update gives that material, and a force
    /// shared with these weights acts at x_p + r (Σ_i w_i x_i = x_p + r where
    /// the shape functions reproduce linear fields).
    pub fn offset_weights(&self, p: usize, r: Vec2) -> Weights {
        let st = &self.stencils[p];
        Weights::new(
            self.stencil_nodes[p][..st.len]
                .iter()
                .zip(st.n.iter().zip(&st.grad))
                .filter(|(&a, _)| a != u32::MAX)
                .map(|(&a, (n, grad))| (a as usize, n + grad.dot(&r))),
        )
    }

    /// Σ_i w_i² / m_i: the inverse of the m* of eqs. (6–7) that a force
    /// shared with weights w meets.
    pub fn mobility(&self, weights: &Weights) -> f64 {
        weights.iter().map(|(a, w)| w * w / self.mass[a]).sum()
    }

    /// G2P: positions x += Σ N_i u_i; velocities by the transfer — FLIP's
    /// increment blended with PIC (`Transfer::Flip`; always PIC in a
    /// quasi-static step), or APIC's v_p = Σ N_i v_i and
    /// B_p = Σ N_i v_i ⊗ (x_i − x_p) at x_p^n (`Transfer::Apic`), v_i the
    /// nodal velocity at t_{n+1} (`end_velocity`), less the angular momentum
    /// θΔt M that the step's internal forces gave the grain (`internal_moment`);
    /// F ← F_{n+1} of the kinematics (volume follows as J V⁰). The points'
    /// angular momentum Σ_p m_p (x_p × v_p + B_p's) then changes by
    /// Σ_i x_i × m_i (v_{n+1,i} − v_{n,i}) + Σ_p m_p Δu_p × v_p, where
    /// Δu_p = Σ_i N_i u_i is parallel to v_p = Σ_i N_i v_{n+1,i} in backward
    /// Euler; with θ < 1, Δu_p = Δt (θ v_p + (1 − θ) Σ_i N_i v_{n,i}) is not,
    /// and the second sum, which the points' motion over the step adds and
    /// the continuum's v × v = 0 does not, is taken out too.
    pub fn update_points(&mut self, grain: &mut Grain, grid: &Grid, dt: f64) {
        let start = Instant::now();
        let moment = self.internal_moment(grid);
        // Σ_p m_p Δu_p × v_p at t_{n+1} (see the docs above).
        let mut carried = 0.0;
        let pts = &mut grain.points;
        for p in 0..pts.len() {
            let st = &self.stencils[p];
            let (mut du, mut v_new, mut v_old) = (Vec2::zeros(), Vec2::zeros(), Vec2::zeros());
            let (mut b, mut b_old) = (Mat2::zeros(), Mat2::zeros());
            for k in 0..st.len {
                let a = self.stencil_nodes[p][k];
                if a == u32::MAX {
                    continue;
                }
                let a = a as usize;
                du += self.u[a] * st.n[k];
                v_new += self.u[a] * (st.n[k] / dt);
                v_old += self.velocity[a] * st.n[k];
                if self.transfer == Transfer::Apic {
                    let arm = (grid.node_position(st.node(k)) - pts.x[p]).transpose();
                    b += self.u[a] * (arm * (st.n[k] / dt));
                    if self.theta < 1.0 {
                        b_old += self.velocity[a] * (arm * st.n[k]);
                    }
                }
            }
            if self.theta < 1.0 {
                // Σ N_i u_i/Δt is the θ-mean of the velocities (`end_velocity`).
                v_new = (v_new - v_old * (1.0 - self.theta)) / self.theta;
                b = (b - b_old * (1.0 - self.theta)) / self.theta;
                carried += pts.mass[p] * (du.x * v_new.y - du.y * v_new.x);
            }
            match self.transfer {
                Transfer::Apic => (pts.v[p], pts.b[p]) = (v_new, b),
                Transfer::Flip { pic_fraction } => {
                    let pic = if self.integrator == Integrator::QuasiStatic { 1.0 } else { pic_fraction };
                    let flip = pts.v[p] + v_new - v_old;
                    pts.v[p] = flip * (1.0 - pic) + v_new * pic;
                }
            }
            pts.x[p] += du;
        }
        let mut spurious = self.inertia_step(dt) * moment;
        if self.theta < 1.0 {
            spurious += carried;
        }
        if spurious != 0.0 {
            grain.add_angular_momentum(-spurious, grid, self.transfer);
        }
        let deformed = self.deformations(grain, &self.u).expect("a converged step inverts no point");
        grain.points.f = deformed.f_new;
        // What the last solve computed holds for this step's points only.
        self.settled = None;
        self.timings.transfers += since(start);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Vec3, MAX_STENCIL_3D};
    use crate::material::{Lame, Material, NeoHookean};
    use std::ops::AddAssign;

    /// A B-spline sphere's shape functions in 3D drop the nodes that hold a
    /// sliver of its mass (`BSPLINE_MASS_CUTOFF`) and restrict the points that
    /// reached them; every point's shape functions stay a partition of unity
    /// on the nodes kept and reproduce its position, so P2G keeps the mass and
    /// the first moment Σ m_p x_p exactly (round-off), as in 2D.
    #[test]
    fn a_sphere_s_shape_functions_keep_mass_and_moment_in_3d() {
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let grain = Grain::sphere(Vec3::new(0.0013, -0.0007, 0.0021), 0.012, 2e-3, 2, 990.0, Vec3::zeros(), m);
        let grid = Grid::new(Vec3::zeros(), 2e-3).with_shape(ShapeFunctions::QuadraticBSpline);
        let pts = &grain.points;
        let shapes: PointShapes<3, MAX_STENCIL_3D> = PointShapes::new(&grid, &pts.x, &pts.mass);
        let restricted = shapes.restricted.iter().filter(|&&r| r).count();
        assert!(restricted > 0 && shapes.kept.iter().any(|&k| !k), "nothing was dropped");
        let (mut mass, mut moment) = (vec![0.0; shapes.window.len()], vec![Vec3::zeros(); shapes.window.len()]);
        for (p, st) in shapes.stencils.iter().enumerate() {
            for k in 0..st.len {
                let l = shapes.window.local(st.node(k)).unwrap();
                assert!(shapes.kept[l] || st.n[k] == 0.0, "a dropped node keeps a weight");
                mass[l] += pts.mass[p] * st.n[k];
                moment[l] += pts.mass[p] * st.n[k] * grid.node_position(st.node(k));
            }
        }
        let (total, first) = (grain.mass(), grain.center() * grain.mass());
        assert!((mass.iter().sum::<f64>() - total).abs() < 1e-13 * total);
        assert!((moment.iter().sum::<Vec3>() - first).norm() < 1e-13 * total * 0.012);
        println!("{restricted} of {} points restricted", pts.len());
    }

    /// P2G of a sphere by the solver's own `GrainSystem<3, 27>` (quadratic
    /// B-splines, its restricted points included), spinning rigidly at ω about
    /// its centre c, v_p = ω × (x_p − c), with APIC's B_p = W D_p (W the skew
    /// matrix of ω, D_p each point's inertia, `PointShapes::inertia`). References:
    /// the transfers keep the mass and the momentum Σ m_p v_p, and APIC carries
    /// an affine velocity field exactly (Jiang et al. 2015), so every node moves
    /// at ω × (x_i − c); each to round-off of the sums (1e-13 of the totals,
    /// 1e-12 of |ω| R at a node, where a node's velocity divides its momentum by
    /// masses down to 1e-5 of the largest). The grid's displacement Δt ω × (x_i − c)
    /// moves the points by Δt ω × (x_p − c), and the pattern has three unknowns a node.
    #[test]
    fn a_sphere_s_p2g_keeps_mass_and_momentum_and_apic_carries_its_spin_in_3d() {
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let (c, d, h) = (Vec3::new(0.0013, -0.0007, 0.0021), 0.012, 2e-3);
        let mut grain = Grain::sphere(c, d, h, 2, 990.0, Vec3::zeros(), m);
        let grid = Grid::new(Vec3::zeros(), h).with_shape(ShapeFunctions::QuadraticBSpline);
        let omega = Vec3::new(30.0, -50.0, 80.0);
        let w = omega.cross_matrix();
        let shapes: PointShapes<3, MAX_STENCIL_3D> = PointShapes::new(&grid, &grain.points.x, &grain.points.mass);
        for p in 0..grain.points.len() {
            let x = grain.points.x[p];
            grain.points.v[p] = omega.cross(&(x - c));
            grain.points.b[p] = w * shapes.inertia(&grid, p, &x);
        }
        let sys = GrainSystem::<3, MAX_STENCIL_3D>::new(0, &grain, &grid, None).unwrap().with_transfer(
            Transfer::Apic,
            &grain,
            &grid,
        );
        let total = grain.mass();
        assert!((sys.mass.iter().sum::<f64>() - total).abs() < 1e-13 * total);
        let momentum: Vec3 = grain.points.v.iter().zip(&grain.points.mass).map(|(v, m)| v * *m).sum();
        let nodal: Vec3 = sys.velocity.iter().zip(&sys.mass).map(|(v, m)| v * *m).sum();
        let speed = omega.norm() * 0.5 * d;
        assert!((nodal - momentum).norm() < 1e-13 * total * speed, "{nodal} against {momentum}");
        let worst = (0..sys.nodes.len())
            .map(|a| (sys.velocity[a] - omega.cross(&(grid.node_position(sys.nodes[a]) - c))).norm())
            .fold(0.0, f64::max);
        println!(
            "{} nodes, {} restricted points: worst nodal velocity error {:.1e} of ω R",
            sys.nodes.len(),
            sys.restricted_points(),
            worst / speed
        );
        assert!(worst < 1e-12 * speed, "APIC's nodal velocity is {worst:e} m/s off the rigid spin");
        assert!(
            sys.restricted_points() > 0
                && sys.block_len() == 9 * 27 * 27
                && sys.pattern.n_dofs() == 3 * sys.nodes.len()
        );
        let dt = 1e-4;
        let mut sys = sys;
        sys.u = (0..sys.nodes.len()).map(|a| omega.cross(&(grid.node_position(sys.nodes[a]) - c)) * dt).collect();
        let farthest = grain.points.x.iter().map(|x| (omega.cross(&(x - c)) * dt).norm()).fold(0.0, f64::max);
        assert!((sys.largest_point_displacement() - farthest).abs() < 1e-12 * farthest);
    }

    /// An affine nodal displacement u_i = A (x_i − c) gives every point of a
    /// sphere F_inc = I + A, with trilinear shape functions and quadratic
    /// B-splines (their restricted points included): both reproduce linear
    /// fields. F-bar leaves it so: ΔJ is then the same at every point, so each
    /// cell's mean is it and β = 1. Round-off of sums over 27 nodes: 1e-13.
    #[test]
    fn affine_nodal_displacements_give_every_point_of_a_sphere_their_increment_in_3d() {
        let m = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let (c, h) = (Vec3::new(0.0013, -0.0007, 0.0021), 2e-3);
        let grain = Grain::sphere(c, 0.012, h, 2, 990.0, Vec3::zeros(), m);
        let a = Matrix::<3>::new(2e-3, -1e-3, 5e-4, 3e-4, -4e-3, 1e-3, -2e-4, 6e-4, 1.5e-3);
        for (shape, kinematics) in [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline]
            .into_iter()
            .flat_map(|s| [(s, Kinematics::Standard), (s, Kinematics::FBar)])
        {
            let grid = Grid::new(Vec3::zeros(), h).with_shape(shape);
            let mut sys = GrainSystem::<3, MAX_STENCIL_3D>::new(0, &grain, &grid, None)
                .unwrap()
                .with_kinematics(kinematics, &grain);
            sys.u = sys.nodes.iter().map(|&n| a * (grid.node_position(n) - c)).collect();
            let deformed = sys.deformations(&grain, &sys.u).unwrap();
            let mut expected = Tensor2::identity();
            expected.fixed_view_mut::<3, 3>(0, 0).add_assign(&a);
            let worst = deformed.f_new.iter().map(|f| (f - expected).norm()).fold(0.0, f64::max);
            println!("{shape:?}, {kinematics:?}: {} points, largest |F − (I + A)| = {worst:.1e}", grain.points.len());
            assert!(worst < 1e-13, "{shape:?}, {kinematics:?}: F off I + A by {worst:e}");
        }
    }
}
