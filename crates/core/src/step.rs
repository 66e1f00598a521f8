//! One time step of the coupled MPM–CD scheme, phase by phase (paper §2, §4):
//! P2G → detect contacts → { grain Newton ⇄ contact update } → G2P.
//!
//! A step either succeeds and commits the new state, or fails and leaves the
//! model exactly as it was (the last good state can still be saved).
//!
//! Under MPI (paper §5) each rank steps the grains it owns; the pair (α, β)
//! is detected and updated by α's owner, which receives from β's owner only
//! contact-side data: β's nodes and surface points near α
//! (`ContactSide`), β's velocities at the pair's contacts (at a node, or
//! through β's weights at a point) and the rows of β's compliance; β's owner
//! receives the pair's contact nodes and forces. Each of those exchanges is a named function of
//! `parallel::phases`, which says who sends what to whom and in what order.
//! With one rank (`Serial`) this is the same code.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::contact::{
    delassus, pair_contacts, project, wall_contacts, Body, ContactNode, ContactNormal, ContactSide, Detection, Site,
    Wall,
};
use crate::error::SolverError;
use crate::grain::{Grain, MaterialPoints, Transfer};
use crate::grid::{Grid, Vec2};
use crate::implicit::{GrainSystem, Integrator, Kinematics, NewtonParams, Timings};
use crate::parallel::phases::{
    gather_active_pairs, gather_windows, send_beta_velocities, send_sides_to_alpha_owners, share_contact_nodes,
    share_forces, ActivePair,
};
use crate::parallel::{agree, max_over_ranks, sum_over_ranks, Comm, ExactSum, Plan, Serial, Timed};

/// How contact forces are updated between grain solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// The paper's local relations (eqs. 6–7) with the lumped nodal masses.
    /// Converges only while Δt is far below the elastic time of the
    /// lightest contact node; slow or stalled where a node holds a sliver
    /// of mass.
    Paper,
    /// Each grain's condensed compliance (`contact::delassus`).
    Delassus,
}

/// Parameters of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Δt (s).
    pub dt: f64,
    pub newton: NewtonParams,
    /// Contact criterion: the relative change of the forces and the relative
    /// violation of the Signorini and Coulomb conditions are both below it
    /// (`Model::update_contacts`).
    pub contact_tol: f64,
    pub contact_max_iterations: usize,
    /// In dynamic steps without friction, the compliance update's
    /// Gauss–Seidel sweeps stop once a sweep changes the forces by less than
    /// this fraction of the last accepted update's relative change
    /// (`delassus::sweep_tolerance`); 0, and always with friction or
    /// quasi-statically, solves every linearised problem to
    /// `delassus::SWEEP_TOL`.
    pub sweep_forcing: f64,
    /// The caller retries a failed step at a smaller Δt: a contact iteration
    /// that stalls (`STALL_WINDOW`) fails at once instead of using up
    /// `contact_max_iterations`.
    pub give_up_on_stall: bool,
    pub coupling: Coupling,
    pub detection: Detection,
    /// Normal of a grain–grain contact: per node or per pair.
    pub normal: ContactNormal,
    /// Standard or F-bar point kinematics.
    pub kinematics: Kinematics,
    /// Dynamic or quasi-static steps.
    pub integrator: Integrator,
    /// θ of a dynamic step, in [½, 1]: 1 is backward Euler, ½ the trapezoidal
    /// rule (`GrainSystem::theta`).
    pub theta: f64,
    /// What the points' velocities carry between grid and points.
    pub transfer: Transfer,
    /// Body force per unit mass (m/s²).
    pub gravity: Vec2,
    /// The MPM CFL rule: a step in which a material point would move more
    /// than this many cells fails (`SolverError::StepTooLarge`) before it
    /// commits, so that the caller can retry it at a smaller Δt.
    pub max_cell_fraction: f64,
}

impl StepParams {
    /// The core's defaults (those of the scenario schema) with step `dt`.
    pub fn with_dt(dt: f64) -> StepParams {
        StepParams {
            dt,
            newton: NewtonParams::default(),
            contact_tol: 1e-6,
            contact_max_iterations: 500,
            sweep_forcing: 1e-2,
            give_up_on_stall: false,
            coupling: Coupling::Delassus,
            detection: Detection::Point,
            normal: ContactNormal::Pair,
            kinematics: Kinematics::FBar,
            integrator: Integrator::Dynamic,
            theta: 1.0,
            transfer: Transfer::Flip { pic_fraction: 0.0 },
            gravity: Vec2::zeros(),
            max_cell_fraction: 0.5,
        }
    }
}

/// What a successful step measured.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Newton iterations of the step: per contact iteration, the largest
    /// count over grains (the critical path), summed over contact iterations.
    pub newton_iterations: usize,
    /// Grain solves in the coupled iteration (1 when the warm start holds),
    /// the damped contact update's trials included.
    pub contact_iterations: usize,
    /// Potential contact nodes of the step (the size of the contact problem).
    pub contact_nodes: usize,
    /// Contact nodes carrying f_n > 0.
    pub active_contact_nodes: usize,
    /// Pairs of bodies (grain–grain and grain–wall) with at least one contact
    /// node carrying f_n > 0.
    pub active_contacts: usize,
    /// The grain–grain ones among them (Z = 2 × this / grains).
    pub grain_contacts: usize,
    /// Force exerted by the grains on each wall (N per unit thickness).
    pub wall_forces: Vec<Vec2>,
    /// Time of the grain-solver phases, summed over this rank's grains (s).
    pub timings: Timings,
    /// Time of contact detection and contact updates on this rank, less
    /// the communication within them (s).
    pub contact_seconds: f64,
    /// Time in communication calls on this rank: moving data and waiting
    /// for the other ranks (s; 0 in a serial run but for the call overhead).
    pub comm_seconds: f64,
    /// The largest displacement of a material point in the step, in cells
    /// (what `StepParams::max_cell_fraction` bounds).
    pub largest_move: f64,
    /// The largest Δt the next step should take: `STABLE_FRACTION` of the
    /// smallest `GrainSystem::rotation_limit` over the grains (∞ where none is
    /// compressed), the same on every rank.
    pub stable_dt: f64,
    /// The dual function g of the damped contact update and its round-off
    /// scale at each accepted update (`Model::coupled_iteration`; empty
    /// with the paper's coupling or with friction): g rises along them.
    pub dual: Vec<(f64, f64)>,
    /// With friction, the natural residual ψ of the contact problem at each
    /// accepted update of the compliance coupling (`Model::coupled_iteration`):
    /// it falls along them.
    pub contact_residuals: Vec<f64>,
    /// Trials of the damped contact update under which a grain could not
    /// solve (`Model::coupled_iteration`), each followed by a shorter one.
    pub unsolvable_trials: usize,
    /// Halvings of the warm start before every grain could solve under it
    /// (`WarmStart`).
    pub weakened_warm_starts: usize,
}

/// The names of a step report's counts, in the order `StepReport::counts` gives
/// them: the keys of the binding's report, which Python reads from here
/// (`softgrain._native.report_counts()`) for its series columns and checkpoints.
pub const REPORT_COUNTS: [&str; 6] = [
    "newton_iterations",
    "contact_iterations",
    "contact_nodes",
    "active_contact_nodes",
    "active_contacts",
    "grain_contacts",
];

impl StepReport {
    /// A report of `counts` (in the order of `REPORT_COUNTS`) and the force on
    /// each wall, before the step's timings, limits and diagnostics are added.
    pub fn new(counts: [usize; REPORT_COUNTS.len()], wall_forces: Vec<Vec2>) -> StepReport {
        let [newton_iterations, contact_iterations, contact_nodes, active_contact_nodes, active_contacts, grain_contacts] =
            counts;
        StepReport {
            newton_iterations,
            contact_iterations,
            contact_nodes,
            active_contact_nodes,
            active_contacts,
            grain_contacts,
            wall_forces,
            timings: Timings::default(),
            contact_seconds: 0.0,
            comm_seconds: 0.0,
            largest_move: 0.0,
            stable_dt: f64::INFINITY,
            dual: Vec::new(),
            contact_residuals: Vec::new(),
            unsolvable_trials: 0,
            weakened_warm_starts: 0,
        }
    }

    /// The counts named by `REPORT_COUNTS`, in its order.
    pub fn counts(&self) -> [usize; REPORT_COUNTS.len()] {
        [
            self.newton_iterations,
            self.contact_iterations,
            self.contact_nodes,
            self.active_contact_nodes,
            self.active_contacts,
            self.grain_contacts,
        ]
    }
}

type ContactKey = (usize, Body, Site);

/// `StepReport::stable_dt` as a fraction of the rotation limit: the stress
/// grows within the next step, and near the limit E is nearly flat along the
/// rotation and Newton slow. 0.7 leaves half the inertia's curvature along it
/// (1 − 0.7²). Quasi-static §6.1 grains taking every step at this fraction of
/// the limit (20 µm a step from Δt = 1–4 ms, three laws and discretisations,
/// `docs/method.md`) needed no retry and the fewest steps and least time of
/// the fractions 0.5, 0.7 and 0.9; at 0.9 two of the three retried a step
/// near the limit, which costs more than the steps it saves.
pub const STABLE_FRACTION: f64 = 0.7;

/// A contact iteration stalls when its last `STALL_WINDOW` residuals are none
/// below half the smallest one before them: an iteration that contracts by
/// 0.966 per pass or better passes (the compliance update takes about 2
/// passes to 1e-6); one that cycles between active sets, as at too large a
/// Δt, does not, and neither does the paper's update where it crawls (0.99 per
/// pass at sliver nodes): a step that will be retried is better retried.
const STALL_WINDOW: usize = 20;

fn stalled(history: &[f64]) -> bool {
    let Some(split) = history.len().checked_sub(STALL_WINDOW) else { return false };
    let best = |h: &[f64]| h.iter().copied().fold(f64::INFINITY, f64::min);
    split > 0 && best(&history[split..]) > 0.5 * best(&history[..split])
}

/// Set by `interrupt` (from another thread, e.g. where a signal is seen) and
/// cleared when a step begins: the step then running stops at its grains' next
/// solve or Newton iteration with `SolverError::Interrupted`, leaving the model
/// as it was. Process-wide, like the signals it stands for.
static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Asks the step now running to stop at once (`INTERRUPT`).
pub fn interrupt() {
    INTERRUPT.store(true, Ordering::Relaxed);
}

/// Whether `interrupt` was called since the step began.
pub(crate) fn interrupted() -> bool {
    INTERRUPT.load(Ordering::Relaxed)
}

/// Grains, walls and the common grid: all state needed to continue a run
/// (what a checkpoint keeps of it: `state::State`).
#[derive(Debug, Clone)]
pub struct Model {
    pub grid: Grid,
    /// Every grain; under MPI the grains of other ranks keep no points.
    pub grains: Vec<Grain>,
    pub walls: Vec<Wall>,
    pub time: f64,
    pub step: u64,
    /// The contact nodes of the last step that carry f_n > 0 and act on this
    /// rank's grains, in key order: the contact network, and the warm start
    /// of the next step (for the pairs whose α this rank owns).
    pub contacts: Vec<ContactNode>,
    /// Coulomb coefficient of two grains by their materials' `material_id`
    /// (symmetric; missing entries are 0).
    pub friction: Vec<Vec<f64>>,
    /// Rank owning each grain (empty: all on rank 0), and this model's rank.
    owner: Vec<usize>,
    rank: usize,
}

/// Why a model refuses a grain or a friction table while it is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildError {
    /// `Model::add_grain`: the grain holds no material point.
    EmptyGrain,
    /// `Model::set_friction`: the table is not square, symmetric and >= 0.
    FrictionTable,
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BuildError::EmptyGrain => write!(f, "the grain holds no material point; refine the cell size"),
            BuildError::FrictionTable => write!(f, "the friction table must be square, symmetric and >= 0"),
        }
    }
}

impl std::error::Error for BuildError {}

impl Model {
    pub fn new(grid: Grid, grains: Vec<Grain>, walls: Vec<Wall>) -> Model {
        Model {
            grid,
            grains,
            walls,
            time: 0.0,
            step: 0,
            contacts: Vec::new(),
            friction: Vec::new(),
            owner: Vec::new(),
            rank: 0,
        }
    }

    /// Adds a grain and returns its index; a grain without material points
    /// (a disk smaller than the grid's sub-cells) is refused, since every
    /// measure of a grain divides by its mass. (A grain of another rank keeps
    /// no points, but it is built whole on every rank first: `set_partition`.)
    pub fn add_grain(&mut self, grain: Grain) -> Result<usize, BuildError> {
        if grain.points.is_empty() {
            return Err(BuildError::EmptyGrain);
        }
        self.grains.push(grain);
        Ok(self.grains.len() - 1)
    }

    /// Sets the Coulomb coefficients between grains by `material_id`
    /// (`Model::friction`): `pair_friction` reads entry (i, j) for either
    /// order of the pair, so the table must be symmetric, and square so that
    /// both orders exist.
    pub fn set_friction(&mut self, table: Vec<Vec<f64>>) -> Result<(), BuildError> {
        let n = table.len();
        let square = table.iter().all(|row| row.len() == n);
        let refused = |i: usize, j: usize| table[i][j] != table[j][i] || table[i][j].is_nan() || table[i][j] < 0.0;
        if !square || (0..n).any(|i| (0..n).any(|j| refused(i, j))) {
            return Err(BuildError::FrictionTable);
        }
        self.friction = table;
        Ok(())
    }

    /// Coulomb coefficient between grains `a` and `b`.
    pub fn pair_friction(&self, a: usize, b: usize) -> f64 {
        let (i, j) = (self.grains[a].material_id, self.grains[b].material_id);
        self.friction.get(i).and_then(|row| row.get(j)).copied().unwrap_or(0.0)
    }

    /// The rank owning grain `g`.
    pub fn owner(&self, g: usize) -> usize {
        self.owner.get(g).copied().unwrap_or(0)
    }

    /// Whether this rank steps grain `g`.
    pub fn owns(&self, g: usize) -> bool {
        self.owner(g) == self.rank
    }

    /// The last step's contact nodes of the pairs whose α this rank owns
    /// (all of them in a serial run): each contact once over the ranks.
    pub fn own_contacts(&self) -> impl Iterator<Item = &ContactNode> {
        self.contacts.iter().filter(|c| self.owns(c.alpha))
    }

    /// The rank whose part this model is (0 until `set_partition`).
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Makes this model rank `rank`'s part of a run distributed by `owner`
    /// (the rank of each grain): the other ranks' grains drop their points,
    /// and the warm start keeps the pairs whose α this rank owns.
    pub fn set_partition(&mut self, owner: Vec<usize>, rank: usize) -> Result<(), String> {
        if owner.len() != self.grains.len() {
            return Err(format!("{} owners given for {} grains", owner.len(), self.grains.len()));
        }
        if !owner.contains(&rank) {
            return Err(format!("rank {rank} owns no grain"));
        }
        (self.owner, self.rank) = (owner, rank);
        for g in 0..self.grains.len() {
            if !self.owns(g) {
                self.grains[g].points = MaterialPoints::empty();
            }
        }
        let owner = &self.owner;
        self.contacts.retain(|c| owner[c.alpha] == rank);
        Ok(())
    }

    /// Advances the model by one step of `params.dt`.
    pub fn step(
        &mut self,
        params: &StepParams,
        cache: &mut Vec<Option<GrainSystem>>,
    ) -> Result<StepReport, SolverError> {
        self.step_on(params, cache, &mut Serial)
    }

    /// One step of this rank's part of the model, collectively with every
    /// rank of `comm`.
    pub fn step_on(
        &mut self,
        params: &StepParams,
        cache: &mut Vec<Option<GrainSystem>>,
        comm: &mut dyn Comm,
    ) -> Result<StepReport, SolverError> {
        assert_eq!(comm.rank(), self.rank, "the model is another rank's part");
        INTERRUPT.store(false, Ordering::Relaxed);
        let comm = &mut Timed::new(comm);
        let dt = params.dt;
        let mut systems = self.prepare(cache, params, comm)?;
        let start = Instant::now();
        let mut plan = self.plan(&systems, comm)?;
        let mut mine = self.detect(&systems, &plan, params, comm)?;
        activate(&mut plan, &mine, comm)?;
        let mut foreign = share_contact_nodes(comm, &plan, &mine)?;
        let f_ext: Vec<Vec<Vec2>> = systems
            .iter()
            .map(|s| s.as_ref().map_or(Vec::new(), |s| s.mass.iter().map(|m| params.gravity * *m).collect()))
            .collect();
        let mut contact_seconds = crate::implicit::since(start) - comm.seconds;
        systems.par_iter_mut().flatten().for_each(|s| s.predict(dt));
        let mut contacts = Contacts { plan: &plan, mine: &mut mine, foreign: &mut foreign };
        let coupled =
            self.coupled_iteration(&mut systems, &mut contacts, &f_ext, params, &mut contact_seconds, comm)?;
        let (largest_move, stable_dt) = self.limits(&systems, comm)?;
        if largest_move > params.max_cell_fraction {
            return Err(SolverError::StepTooLarge { largest_move, limit: params.max_cell_fraction });
        }
        let grid = &self.grid;
        self.grains.par_iter_mut().zip(systems.par_iter_mut()).for_each(|(g, s)| {
            if let Some(s) = s {
                s.update_points(g, grid, dt);
            }
        });
        let mut report = self.report(&mine, coupled.newton, coupled.solves, comm)?;
        report.contact_seconds = contact_seconds;
        report.comm_seconds = comm.seconds;
        report.largest_move = largest_move;
        report.stable_dt = stable_dt;
        report.dual = coupled.dual;
        report.contact_residuals = coupled.residuals;
        report.unsolvable_trials = coupled.unsolvable_trials;
        report.weakened_warm_starts = coupled.weakened_warm_starts;
        for s in systems.iter().flatten() {
            report.timings += s.timings;
        }
        mine.append(&mut foreign);
        mine.retain(|c| c.f_n > 0.0);
        mine.sort_by_key(ContactNode::key);
        self.contacts = mine;
        self.time += dt;
        self.step += 1;
        *cache = systems;
        Ok(report)
    }

    /// The last step's contact force on each material point of each grain
    /// (`GrainSystem::to_points`); zero before the first step or when the
    /// cache does not hold the last step's systems (after a restart).
    pub fn point_contact_forces(&self, cache: &[Option<GrainSystem>]) -> Vec<Vec<Vec2>> {
        let complete = cache.len() == self.grains.len() && (0..cache.len()).all(|g| cache[g].is_some() == self.owns(g));
        if !complete || self.contacts.is_empty() {
            return self.grains.iter().map(|g| vec![Vec2::zeros(); g.points.len()]).collect();
        }
        let nodal = nodal_contact_forces(cache, self.contacts.iter());
        self.grains
            .iter()
            .zip(cache)
            .zip(&nodal)
            .map(|((g, s), f)| s.as_ref().map_or(Vec::new(), |s| s.to_points(g, f)))
            .collect()
    }

    /// The largest displacement of a material point of any rank's grains over
    /// the step, in cells, and `StepReport::stable_dt` after the step's last
    /// solves (both the same on every rank).
    fn limits(&self, systems: &[Option<GrainSystem>], comm: &mut dyn Comm) -> Result<(f64, f64), SolverError> {
        let grid = &self.grid;
        let local = systems
            .par_iter()
            .flatten()
            .map(|s| [s.largest_point_displacement(), 1.0 / s.rotation_limit(grid)])
            .reduce(|| [0.0; 2], |a, b| [a[0].max(b[0]), a[1].max(b[1])]);
        let [moved, inverse_limit] = max_over_ranks(comm, &local)?[..] else { unreachable!("two values") };
        Ok((moved / grid.h, STABLE_FRACTION / inverse_limit))
    }

    /// Every grain's window, gathered from the owners, and the step's plan.
    fn plan(&self, systems: &[Option<GrainSystem>], comm: &mut dyn Comm) -> Result<Plan, SolverError> {
        let owned = systems.iter().flatten().map(|s| (s.grain_id, s.window));
        let windows = gather_windows(comm, owned, self.grains.len())?;
        let owner = (0..self.grains.len()).map(|g| self.owner(g)).collect();
        Ok(Plan::new(&windows, owner, self.rank))
    }

    /// Every potential contact node (grain–grain and grain–wall) of this
    /// rank's pairs, in key order with the forces of the last step where it
    /// was active.
    fn detect(
        &self,
        systems: &[Option<GrainSystem>],
        plan: &Plan,
        params: &StepParams,
        comm: &mut dyn Comm,
    ) -> Result<Vec<ContactNode>, SolverError> {
        let dt = params.dt;
        let side = |g: usize, partner: usize| {
            let system = systems[g].as_ref().expect("an owned grain");
            ContactSide::new(&self.grains[g], system, &plan.windows[partner], dt)
        };
        let remote: Vec<(usize, ContactSide)> = plan
            .pairs
            .par_iter()
            .enumerate()
            .filter(|(_, &(a, b))| plan.owns(b) && !plan.owns(a))
            .map(|(k, &(a, b))| (k, side(b, a)))
            .collect();
        let received = send_sides_to_alpha_owners(comm, plan, remote)?;
        let mut mine: Vec<ContactNode> = plan
            .pairs
            .par_iter()
            .filter(|(a, _)| plan.owns(*a))
            .flat_map_iter(|&(a, b)| {
                let sb_local = plan.owns(b).then(|| side(b, a));
                let k = plan.pair_index(a, b).expect("a candidate pair");
                let sb = sb_local.as_ref().unwrap_or_else(|| &received[&k]);
                pair_contacts(&side(a, b), sb, (params.detection, params.normal), self.pair_friction(a, b))
            })
            .collect();
        let t_next = self.time + dt;
        mine.par_extend(systems.par_iter().enumerate().flat_map_iter(|(g, s)| {
            let walls = |s: &GrainSystem| {
                wall_contacts((g, &self.grains[g], s), &self.walls, &self.grid, params.detection, dt, t_next)
            };
            s.as_ref().map_or(Vec::new(), walls)
        }));
        mine.sort_by_key(ContactNode::key);
        let warm: rustc_hash::FxHashMap<ContactKey, (f64, f64)> =
            self.contacts.iter().map(|c| (c.key(), (c.f_n, c.f_t))).collect();
        for c in mine.iter_mut() {
            if let Some(&(f_n, f_t)) = warm.get(&c.key()) {
                (c.f_n, c.f_t) = (f_n, f_t);
            }
        }
        Ok(mine)
    }

    /// P2G for every grain of this rank, reusing last step's symbolic
    /// factorisations; `None` for the grains of other ranks.
    fn prepare(
        &self,
        cache: &mut Vec<Option<GrainSystem>>,
        params: &StepParams,
        comm: &mut dyn Comm,
    ) -> Result<Vec<Option<GrainSystem>>, SolverError> {
        cache.resize_with(self.grains.len(), || None);
        let previous: Vec<Option<GrainSystem>> = cache.iter_mut().map(Option::take).collect();
        let systems: Result<Vec<Option<GrainSystem>>, SolverError> = self
            .grains
            .par_iter()
            .zip(previous.into_par_iter())
            .enumerate()
            .map(|(g, (grain, prev))| {
                self.owns(g)
                    .then(|| {
                        Ok(GrainSystem::new(g, grain, &self.grid, prev)?
                            .with_kinematics(params.kinematics, grain)
                            .with_integrator(params.integrator, params.theta, grain)
                            .with_transfer(params.transfer, grain, &self.grid))
                    })
                    .transpose()
            })
            .collect();
        let agreed = agree(comm, systems.as_ref().map(|_| 0.0).map_err(Clone::clone));
        agreed.and(systems)
    }

    /// The paper's scheme: grains solve with the current contact forces, then
    /// every contact force is updated from the relative velocities (eqs. 6–7),
    /// until the forces stop changing.
    ///
    /// With the compliance update and no friction, the update is a projected
    /// Newton step of the dual problem, and it is damped so that the dual
    /// function rises (`UpdateSearch`): for each grain, u(f) minimises
    /// E(u) − f·D u, so g(f) = Σ_grains min_u E + Σ_walls Δt f·v_wall
    /// (− Σ f_n g_c over point contacts of gap g_c, `ContactNode::velocity_shift`) is
    /// concave in the contact forces f, its gradient is −Δt times the relative
    /// velocities at the contacts (shifted by g_c/Δt at a point) and its Hessian −Δt W, with W the
    /// Delassus operator (`delassus`). The contact solution maximises g over
    /// f_n ≥ 0 (its optimality conditions are velocity Signorini). The update f̂
    /// raises g's quadratic model q at the current forces over f_n ≥ 0 (the
    /// linearised problem, which `delassus::solve` solves by Gauss–Seidel from
    /// f: each of its updates maximises q along one coordinate, so q rises
    /// from the first sweep on, and the sweeps may stop early,
    /// `StepParams::sweep_forcing`). q(f̂) ≥ q(f) makes f̂ − f an ascent
    /// direction (∇g·(f̂ − f) ≥ ½ Δt (f̂ − f)ᵀ W (f̂ − f) > 0), the segment to f̂
    /// stays feasible, and backtracking along it until Armijo's condition holds
    /// (a trial under which a grain cannot solve, its Newton stalling or a
    /// point inverting, leaves g unknown and is backtracked alike)
    /// makes g rise at every accepted update. Every trial's grains start Newton
    /// from their solution at f, not from the last (longer) trial's: where a
    /// grain's E is not convex, the chain of trials could otherwise carry it
    /// into another local minimum, and g as evaluated then jumps below its
    /// value at f even as θ → 0 (measured on the λ = 100 MPa compaction at
    /// 20 µs: one grain 3.6e-4 J/m below its value at f, against an expected
    /// rise of 4e-4 at θ = 1/64; the step failed and was retried at 10 µs).
    /// It is a feasible-direction method on a
    /// concave function with Lipschitz gradient, whose limit points are
    /// maxima (Bertsekas, *Nonlinear Programming*, 1999, §2.2), where each
    /// grain's E is convex (M/Δt² makes it so near equilibrium below the
    /// rotation limit, `GrainSystem::rotation_limit`, which the caller keeps
    /// the steps within through `StepReport::stable_dt`). Where g does not
    /// rise even at the shortest step, that premise is
    /// broken and the step fails (`NoDualAscent`), to be retried at a smaller
    /// Δt.
    ///
    /// With friction the Coulomb law is not the maximum of g over the cone
    /// (that would be an associated, dilatant law), and g is no merit. The
    /// update is then damped on the natural residual instead,
    /// ψ(f) = ‖f − proj(f − (m*/Δt) v(f))‖ / ‖f‖ of eqs. (6–7) (`update_contacts`), which is
    /// zero exactly at the contact solution: a trial is accepted when
    /// ψ(f + θ(f̂ − f)) ≤ (1 − c θ) ψ(f). f̂ solves the contact problem of the
    /// grains linearised about f (`delassus::solve`, W the exact derivative of
    /// v), so it is the Newton step of the equation ψ = 0 wherever the trial
    /// keeps every node's stick, slip or separation, and there ψ falls at
    /// the rate −ψ along it and Armijo's condition holds for small θ: a
    /// globalised Newton method on a merit function (Pang, *Math. Oper. Res.*
    /// 15, 1990; for frictional contact, Christensen, Klarbring, Pang &
    /// Strömberg, *Int. J. Numer. Meth. Eng.* 42, 1998). Where the states
    /// change within the update and ψ does not fall even at θ = 1/64, the step
    /// fails (`NoResidualDecrease`) and is retried at a smaller Δt. Taken
    /// whole instead, as before, the update cycled: nine disks of μ_f = 0.3
    /// compressed from 20 µs (`dual_ascent.rs`) retried 15 steps, the contact
    /// residual stalling near 8e-2; damped, 2, both Newton failures.
    fn coupled_iteration(
        &self,
        systems: &mut [Option<GrainSystem>],
        contacts: &mut Contacts,
        f_ext: &[Vec<Vec2>],
        params: &StepParams,
        contact_seconds: &mut f64,
        comm: &mut Timed,
    ) -> Result<Coupled, SolverError> {
        let (mut newton, mut solves, mut history, mut accepted) = (0, 0, Vec::new(), Vec::new());
        let (mut unsolvable_trials, mut weakened) = (0, 0);
        let compliance = params.coupling == Coupling::Delassus;
        let frictional = compliance && !self.frictionless(contacts.mine, comm)?;
        let damped = compliance && !frictional;
        // Without friction any sweeps give an ascent direction of g; with friction
        // ψ's descent rests on f̂ being the Newton step, solved to `SWEEP_TOL`.
        // Quasi-static grains, held by their weak proximal term alone, fail under
        // the trials of early-stopped sweeps (the λ = 100 MPa grain of
        // `quasi_static.rs` at its third step): they too solve to `SWEEP_TOL`.
        let early = !frictional && params.integrator == Integrator::Dynamic;
        let forcing = if early { params.sweep_forcing } else { 0.0 };
        let mut residuals = Vec::new();
        let mut search: Option<UpdateSearch> = None;
        // Without inertia weaker forces leave a grain no closer to a solution.
        let mut warm = (params.integrator == Integrator::Dynamic).then(|| WarmStart::new(contacts.mine));
        loop {
            let f_c = nodal_contact_forces(systems, contacts.acting());
            // Every grain solves, even where one fails: collecting into a Result would
            // stop the others wherever the scheduler had got to, and what they had
            // solved (their Newton references and factorisations) would then steer
            // the next trial differently from run to run. The error is the first
            // grain's.
            let counts: Vec<Result<usize, SolverError>> = systems
                .par_iter_mut()
                .zip(self.grains.par_iter())
                .zip(f_ext.par_iter().zip(f_c.par_iter()))
                .filter_map(|((s, g), (fe, fc))| s.as_mut().map(|s| (s, g, fe, fc)))
                .map(|(s, g, fe, fc)| s.solve(g, params.dt, fe, fc, &params.newton).map(|h| h.len()))
                .collect();
            let counts: Result<Vec<usize>, SolverError> = counts.into_iter().collect();
            let counts = agree(comm, counts.map(|c| c.into_iter().max().unwrap_or(0) as f64));
            solves += 1;
            let counts = match (counts, search.as_mut()) {
                // A grain that cannot solve under the trial forces (Newton stalls, or
                // a point inverts) leaves g unknown there: the trial is rejected
                // like one that does not raise g, and the forces move back
                // towards those the grains last solved under.
                (Err(e), Some(s)) if unsolvable(&e) => {
                    if s.step <= SHORTEST_STEP || solves >= params.contact_max_iterations {
                        return Err(e);
                    }
                    (s.step, unsolvable_trials) = (0.5 * s.step, unsolvable_trials + 1);
                    contacts.set_forces(&s.trial(), comm)?;
                    s.restart_from_base(systems);
                    continue;
                }
                (Err(e), None) if warm.as_ref().is_some_and(|w| w.can_shrink(&e)) => {
                    let w = warm.as_mut().expect("checked above");
                    if !w.acts(comm)? {
                        return Err(e);
                    }
                    weakened += 1;
                    contacts.set_forces(&w.shrink(), comm)?;
                    // Newton starts again from the predictor, as in the first solve.
                    systems.iter_mut().flatten().for_each(|s| s.predict(params.dt));
                    continue;
                }
                (counts, _) => counts?,
            };
            warm = None;
            newton += counts as usize;
            let (start, waited) = (Instant::now(), comm.seconds);
            let dual = if damped { Some(self.dual(systems, contacts.mine, params.dt, comm)?) } else { None };
            if let (Some(s), Some(value)) = (search.as_mut(), dual) {
                if !s.accepts(value) {
                    if s.step <= SHORTEST_STEP {
                        return Err(SolverError::NoDualAscent { updates: history.len() });
                    }
                    s.step *= 0.5;
                    contacts.set_forces(&s.trial(), comm)?;
                    s.restart_from_base(systems);
                    *contact_seconds += crate::implicit::since(start) - (comm.seconds - waited);
                    if solves >= params.contact_max_iterations {
                        return Err(SolverError::ContactNotConverged { history });
                    }
                    continue;
                }
            }
            if let Some(d) = dual {
                accepted.push((d.value, d.scale));
            }
            let sweep_tol = delassus::sweep_tolerance(forcing, history.last().copied());
            let update = self.update_contacts(systems, contacts, params, comm, sweep_tol)?;
            *contact_seconds += crate::implicit::since(start) - (comm.seconds - waited);
            if let (true, Some(s)) = (frictional, search.as_mut()) {
                if !s.accepts(Merit::of_residual(update.residual)) {
                    if s.step <= SHORTEST_STEP {
                        return Err(SolverError::NoResidualDecrease { updates: history.len() });
                    }
                    if solves >= params.contact_max_iterations {
                        return Err(SolverError::ContactNotConverged { history });
                    }
                    s.step *= 0.5;
                    contacts.set_forces(&s.trial(), comm)?;
                    s.restart_from_base(systems);
                    continue;
                }
            }
            if frictional {
                residuals.push(update.residual);
            }
            history.push(update.change);
            if update.change <= params.contact_tol {
                return Ok(Coupled {
                    newton,
                    solves,
                    dual: accepted,
                    residuals,
                    unsolvable_trials,
                    weakened_warm_starts: weakened,
                });
            }
            if solves >= params.contact_max_iterations || (params.give_up_on_stall && stalled(&history)) {
                return Err(SolverError::ContactNotConverged { history });
            }
            let base: Vec<(f64, f64)> = contacts.mine.iter().map(|c| (c.f_n, c.f_t)).collect();
            contacts.set_forces(&update.proposed, comm)?;
            let merit = match frictional {
                true => Some((Merit::of_residual(update.residual), update.residual)),
                false => dual.map(|value| (value, update.slope)),
            };
            search = merit.map(|(value, slope)| UpdateSearch {
                base,
                base_u: systems.iter().map(|s| s.as_ref().map(|s| s.u.clone())).collect(),
                proposed: update.proposed,
                value,
                slope,
                step: 1.0,
            });
        }
    }

    /// Whether no contact node of any rank has friction.
    fn frictionless(&self, mine: &[ContactNode], comm: &mut dyn Comm) -> Result<bool, SolverError> {
        let local = mine.iter().map(|c| c.friction).fold(0.0, f64::max);
        Ok(max_over_ranks(comm, &[local])?[0] <= 0.0)
    }

    /// The dual function g of `coupled_iteration` at the grains' last solves,
    /// and the size of its terms (its round-off scale), exact over all ranks.
    fn dual(
        &self,
        systems: &[Option<GrainSystem>],
        mine: &[ContactNode],
        dt: f64,
        comm: &mut dyn Comm,
    ) -> Result<Merit, SolverError> {
        let (mut value, mut scale) = (ExactSum::default(), ExactSum::default());
        for s in systems.iter().flatten() {
            let (e, e_scale) = s.potential();
            value.add(e);
            scale.add(e_scale);
        }
        for c in mine {
            // A point contact's gap term keeps the gradient −Δt v_rel with its shift.
            let work = match c.beta {
                Body::Wall(w) => dt * (c.force().dot(&self.walls[w].velocity) - c.f_n * c.velocity_shift(dt)),
                Body::Grain(_) if c.point.is_some() => -dt * c.f_n * c.velocity_shift(dt),
                Body::Grain(_) => continue,
            };
            value.add(work);
            scale.add(work.abs());
        }
        let sums = sum_over_ranks(comm, &[value, scale])?;
        Ok(Merit { value: sums[0], scale: sums[1] })
    }

    /// The contact update of every contact node (`Update`): the proposed
    /// forces, the larger of the relative change of the loads they put on the
    /// grains (`changed_loads`), ‖Δf‖ / max(‖f‖, f_floor), and
    /// the relative violation of the Signorini and Coulomb conditions by the
    /// current forces and velocities, ‖f − proj(f − (m*/Δt) v)‖ / max(‖f‖,
    /// f_floor): the natural residual of eqs. (6–7), zero exactly when the
    /// graphs of Fig. 2 hold (for the paper's coupling it is the change
    /// itself; for the compliance update it checks the linearised solution
    /// against the true grain solve). The floor, (ε_R/contact_tol) Σ S_g with
    /// S_g the size of grain g's Newton residual terms, makes a change that
    /// Newton's own residual guard (ε_R S_g) cannot resolve count as none: it
    /// stops the iteration on round-off forces at nodes that barely touch.
    /// The caller only replaces the forces when the change exceeds
    /// `contact_tol`, so the committed forces are exactly those the grains
    /// last saw and the grains' momentum balances the reported wall forces.
    /// The norms are exact sums over all ranks, so every rank takes the same
    /// decision. `sweep_tol`: how exactly the compliance update solves its
    /// linearised problem (`delassus::sweep_tolerance`).
    fn update_contacts(
        &self,
        systems: &mut [Option<GrainSystem>],
        contacts: &mut Contacts,
        params: &StepParams,
        comm: &mut dyn Comm,
        sweep_tol: f64,
    ) -> Result<Update, SolverError> {
        let (dt, tol, plan) = (params.dt, params.contact_tol, contacts.plan);
        let v_rel = self.relative_velocities(systems, contacts, dt, comm)?;
        let mine = &*contacts.mine;
        let local: Vec<(f64, f64)> = mine
            .iter()
            .zip(&v_rel)
            .map(|(c, v)| project(c.f_n, c.f_t, v.dot(&c.normal), v.dot(&c.tangent), c.reduced_mass, dt, c.friction))
            .collect();
        let proposed = match params.coupling {
            Coupling::Paper => local.clone(),
            Coupling::Delassus => {
                let rows = delassus::compliance_rows(systems, plan, (mine, contacts.foreign), dt, comm)?;
                delassus::solve(&rows, plan, mine, &v_rel, comm, sweep_tol)?
            }
        };
        let norms = |forces: &[(f64, f64)]| {
            let (mut d2, mut f2) = (ExactSum::default(), ExactSum::default());
            for (c, (f_n, f_t)) in mine.iter().zip(forces) {
                d2.add((f_n - c.f_n).powi(2));
                d2.add((f_t - c.f_t).powi(2));
                f2.add(f_n * f_n);
                f2.add(f_t * f_t);
            }
            [d2, f2]
        };
        let [p_d2, p_f2] = changed_loads(mine, &proposed);
        // ∇g·(f̂ − f) = −Δt Σ (f̂ − f)·v_rel (`coupled_iteration`).
        let mut slope = ExactSum::default();
        for ((c, v), (f_n, f_t)) in mine.iter().zip(&v_rel).zip(&proposed) {
            slope.add(-dt * ((f_n - c.f_n) * v.dot(&c.normal) + (f_t - c.f_t) * v.dot(&c.tangent)));
        }
        let scale: ExactSum = systems.iter().flatten().map(GrainSystem::force_scale).collect();
        let [l_d2, l_f2] = norms(&local);
        let sums = sum_over_ranks(comm, &[p_d2, p_f2, l_d2, l_f2, scale, slope])?;
        let floor = params.newton.tol_residual / tol * sums[4];
        let relative = |d2: f64, f2: f64| {
            if d2 == 0.0 {
                0.0
            } else {
                d2.sqrt() / f2.sqrt().max(floor).max(f64::MIN_POSITIVE)
            }
        };
        let residual = relative(sums[2], sums[3]);
        let change = relative(sums[0], sums[1]).max(residual);
        Ok(Update { proposed, change, residual, slope: sums[5] })
    }

    /// v_α − v_β at t_{n+1} at every contact node of this rank's pairs; β's
    /// owner sends its velocities where β is another rank's grain.
    fn relative_velocities(
        &self,
        systems: &[Option<GrainSystem>],
        contacts: &Contacts,
        dt: f64,
        comm: &mut dyn Comm,
    ) -> Result<Vec<Vec2>, SolverError> {
        let plan = contacts.plan;
        let system = |g: usize| systems[g].as_ref().expect("an owned grain");
        let velocity = |g: usize, node: usize| system(g).end_velocity(node, dt);
        let foreign = &*contacts.foreign;
        let beta_velocity = |c: &ContactNode, b: usize| match &c.point {
            Some(p) => system(b).weighted_end_velocity(&p.beta, dt),
            None => velocity(b, c.beta_node.expect("β node")),
        };
        let v_foreign: Vec<Vec2> = foreign
            .iter()
            .map(|c| {
                let Body::Grain(b) = c.beta else { unreachable!("a foreign contact is between grains") };
                beta_velocity(c, b)
            })
            .collect();
        let remote = send_beta_velocities(comm, plan, (foreign, &v_foreign), contacts.mine)?;
        Ok(contacts
            .mine
            .iter()
            .zip(remote)
            .map(|(c, remote)| {
                let v_beta = match c.beta {
                    Body::Wall(w) => self.walls[w].velocity,
                    Body::Grain(b) if plan.owns(b) => beta_velocity(c, b),
                    Body::Grain(_) => remote.expect("β's owner sent"),
                };
                let v_alpha = match &c.point {
                    Some(p) => system(c.alpha).weighted_end_velocity(&p.alpha, dt),
                    None => velocity(c.alpha, c.alpha_node),
                };
                v_alpha - v_beta + c.normal * c.velocity_shift(dt)
            })
            .collect())
    }

    fn report(
        &self,
        mine: &[ContactNode],
        newton_iterations: usize,
        contact_iterations: usize,
        comm: &mut dyn Comm,
    ) -> Result<StepReport, SolverError> {
        let mut sums = vec![ExactSum::default(); 4 + 2 * self.walls.len()];
        for c in mine {
            if let Body::Wall(w) = c.beta {
                sums[4 + 2 * w].add(-c.force().x);
                sums[5 + 2 * w].add(-c.force().y);
            }
        }
        let mut pairs: Vec<(usize, Body)> = mine.iter().filter(|c| c.f_n > 0.0).map(|c| (c.alpha, c.beta)).collect();
        pairs.dedup();
        let grain_pairs = pairs.iter().filter(|(_, b)| matches!(b, Body::Grain(_))).count();
        let counts = [mine.len(), mine.iter().filter(|c| c.f_n > 0.0).count(), pairs.len(), grain_pairs];
        for (s, n) in sums.iter_mut().zip(counts) {
            s.add(n as f64);
        }
        let totals = sum_over_ranks(comm, &sums)?;
        let count = |k: usize| totals[k] as usize;
        let counts = [newton_iterations, contact_iterations, count(0), count(1), count(2), count(3)];
        Ok(StepReport::new(counts, totals[4..].chunks(2).map(|f| Vec2::new(f[0], f[1])).collect()))
    }
}

/// Gathers which pairs have contact nodes (candidate index, or grain for
/// its walls) and colours them (`Plan::activate`).
fn activate(plan: &mut Plan, mine: &[ContactNode], comm: &mut dyn Comm) -> Result<(), SolverError> {
    let mut local = Vec::new();
    let mut last = None;
    for c in mine {
        if last != Some((c.alpha, c.beta)) {
            last = Some((c.alpha, c.beta));
            local.push(match c.beta {
                Body::Grain(b) => ActivePair::Candidate(plan.pair_index(c.alpha, b).expect("a candidate pair")),
                Body::Wall(_) => ActivePair::Wall(c.alpha),
            });
        }
    }
    let (active, mut wall_grains) = gather_active_pairs(comm, &local)?;
    wall_grains.dedup();
    plan.activate(&active, &wall_grains);
    Ok(())
}

/// What a converged coupled iteration did (`Model::coupled_iteration`).
struct Coupled {
    /// Newton iterations: per grain solve, the largest count over grains.
    newton: usize,
    /// Grain solves, the damped update's trials included.
    solves: usize,
    /// The dual function and its round-off scale at each accepted update.
    dual: Vec<(f64, f64)>,
    /// With friction, the natural residual at each accepted update.
    residuals: Vec<f64>,
    /// Trials rejected because a grain could not solve under them.
    unsolvable_trials: usize,
    /// Halvings of the warm start (`WarmStart`).
    weakened_warm_starts: usize,
}

/// One contact update (`Model::update_contacts`).
struct Update {
    /// The new forces of this rank's pairs, in the order of `Contacts::mine`.
    proposed: Vec<(f64, f64)>,
    /// The contact criterion's measure.
    change: f64,
    /// Its second part: the natural residual ψ of the current forces.
    residual: f64,
    /// ∇g·(f̂ − f) of the dual function (`Model::coupled_iteration`), over all ranks.
    slope: f64,
}

/// What the damped contact update raises (`Model::coupled_iteration`) at one
/// set of forces: the dual function g, or with friction minus the natural
/// residual ψ.
#[derive(Debug, Clone, Copy)]
struct Merit {
    value: f64,
    /// Σ of the magnitudes of g's terms: g is resolved to about
    /// `DUAL_ROUND_OFF` of this (0 for ψ, a relative norm).
    scale: f64,
}

impl Merit {
    fn of_residual(psi: f64) -> Merit {
        Merit { value: -psi, scale: 0.0 }
    }
}

/// Armijo's sufficient-increase constant of the damped contact update.
const MERIT_ARMIJO: f64 = 1e-4;

/// Rounding of the dual function relative to the size of its terms: each
/// grain's E sums thousands of point energies and inertia terms (see
/// `implicit::newton::ROUND_OFF` for the same margin).
const DUAL_ROUND_OFF: f64 = 1e3 * f64::EPSILON;

/// The shortest step of the damped contact update: a direction along which
/// the merit does not rise even at θ = 1/64 of f̂ − f, though its derivative
/// says it must, shows the premise of the argument broken (a grain's E not
/// convex at this Δt; with friction, a change of stick, slip and separation
/// within the update), and the step fails, to be retried at a smaller Δt.
const SHORTEST_STEP: f64 = 1.0 / 64.0;

/// The backtracking of a contact update along f + θ (f̂ − f).
struct UpdateSearch {
    /// f and f̂ of this rank's pairs.
    base: Vec<(f64, f64)>,
    /// Each grain's u solved at f: every trial starts from it.
    base_u: Vec<Option<Vec<Vec2>>>,
    proposed: Vec<(f64, f64)>,
    /// The merit at f, and its derivative along f̂ − f: ∇g·(f̂ − f), or ψ(f).
    value: Merit,
    slope: f64,
    /// θ of the trial the grains were last solved with.
    step: f64,
}

impl UpdateSearch {
    /// Whether the grains' solve at the trial forces raised the merit
    /// enough: Armijo, or a rise that g cannot resolve.
    fn accepts(&self, trial: Merit) -> bool {
        let round_off = DUAL_ROUND_OFF * (self.value.scale + trial.scale);
        let predicted = MERIT_ARMIJO * self.step * self.slope;
        self.slope <= round_off || trial.value - self.value.value >= predicted - round_off
    }

    /// Puts back every grain's u solved at f, so that the next trial's Newton
    /// starts there and not from the last (longer) trial's solution.
    fn restart_from_base(&self, systems: &mut [Option<GrainSystem>]) {
        for (s, u) in systems.iter_mut().zip(&self.base_u) {
            if let (Some(s), Some(u)) = (s.as_mut(), u) {
                s.u.clone_from(u);
            }
        }
    }

    /// The forces f + θ (f̂ − f).
    fn trial(&self) -> Vec<(f64, f64)> {
        let t = self.step;
        self.base.iter().zip(&self.proposed).map(|(b, p)| (b.0 + t * (p.0 - b.0), b.1 + t * (p.1 - b.1))).collect()
    }
}

/// Whether a grain solve failing with `e` means the grains cannot solve
/// under these forces (not a broken exchange or an interrupt).
fn unsolvable(e: &SolverError) -> bool {
    !matches!(e, SolverError::Communication { .. } | SolverError::Interrupted)
}

/// The first solve of a step under the last step's forces scaled by θ = 1, ½, …:
/// where a grain cannot solve under the warm start (measured on the λ = 100 MPa
/// compaction at 20 µs, step 53: Newton on one grain lowers E steadily for 60
/// iterations, the last step's forces pushing it far from where they balance),
/// weaker forces bring its minimum closer (θ → 0 leaves inertia and elasticity
/// alone), and the coupled iteration then finds the forces from there, instead
/// of the step being retried at half its Δt. Any forces in the cones are a
/// start of the dual ascent, and θ f is in them. Dynamic steps only: a
/// quasi-static grain under weakened forces has no inertia to hold it, and
/// its Newton fails more slowly (the quasi-static B-spline grain of
/// `test_large_strain.py`: 134 s with the weakening, 26 s without, the
/// same 20 retries).
struct WarmStart {
    forces: Vec<(f64, f64)>,
    scale: f64,
}

impl WarmStart {
    fn new(mine: &[ContactNode]) -> WarmStart {
        WarmStart { forces: mine.iter().map(|c| (c.f_n, c.f_t)).collect(), scale: 1.0 }
    }

    /// Whether a first solve failing with `e` is tried again under weaker forces.
    fn can_shrink(&self, e: &SolverError) -> bool {
        unsolvable(e) && self.scale > SHORTEST_STEP
    }

    /// Whether any rank's warm start has a force to shrink.
    fn acts(&self, comm: &mut dyn Comm) -> Result<bool, SolverError> {
        let local = self.forces.iter().fold(0.0f64, |m, f| m.max(f.0.abs()).max(f.1.abs()));
        Ok(max_over_ranks(comm, &[local])?[0] > 0.0)
    }

    /// Halves θ; returns θ f.
    fn shrink(&mut self) -> Vec<(f64, f64)> {
        self.scale *= 0.5;
        self.forces.iter().map(|&(f_n, f_t)| (self.scale * f_n, self.scale * f_t)).collect()
    }
}

/// The contact nodes a rank works with during a step.
struct Contacts<'a> {
    plan: &'a Plan,
    /// Of this rank's pairs (α owned), in key order.
    mine: &'a mut Vec<ContactNode>,
    /// Of other ranks' pairs whose β this rank owns, in key order.
    foreign: &'a mut Vec<ContactNode>,
}

impl Contacts<'_> {
    /// Every contact node acting on this rank's grains, in key order (the
    /// order of the sums of nodal forces, as in a serial run).
    fn acting(&self) -> impl Iterator<Item = &ContactNode> {
        let mut all: Vec<&ContactNode> = self.mine.iter().chain(self.foreign.iter()).collect();
        all.sort_by_key(|c| c.key());
        all.into_iter()
    }

    /// Sets the forces of this rank's pairs (in the order of `mine`) and
    /// sends them to β's owners.
    fn set_forces(&mut self, forces: &[(f64, f64)], comm: &mut dyn Comm) -> Result<(), SolverError> {
        for (c, &(f_n, f_t)) in self.mine.iter_mut().zip(forces) {
            (c.f_n, c.f_t) = (f_n, f_t);
        }
        self.share_forces(comm)
    }

    /// Sends the forces of this rank's pairs to β's owners, and takes those
    /// of the other ranks' pairs whose β this rank owns.
    fn share_forces(&mut self, comm: &mut dyn Comm) -> Result<(), SolverError> {
        let forces = share_forces(comm, self.plan, self.mine, self.foreign)?;
        for (c, (f_n, f_t)) in self.foreign.iter_mut().zip(forces) {
            (c.f_n, c.f_t) = (f_n, f_t);
        }
        Ok(())
    }
}

/// ‖Δ‖² and ‖·‖² of the loads the contacts put on the grains under
/// `proposed` forces, over this rank's contacts: a node contact's force is
/// the load on its node, and point contacts' are summed at the nodes they
/// share with their weights, per pair of bodies and side. Points of one
/// contact patch whose stencils nearly coincide share their forces in many
/// ways that load the grain alike (the Delassus operator is singular along
/// those ways, and the update drifts there: 7e-5 of the forces a pass, with
/// the Signorini residual at 5e-11, on the §6.1 grain of λ = 3 MPa at
/// h = D/20 near d/D = 0.05); only their nodal sum moves the grains.
fn changed_loads(mine: &[ContactNode], proposed: &[(f64, f64)]) -> [ExactSum; 2] {
    let (mut d2, mut f2) = (ExactSum::default(), ExactSum::default());
    let mut at_nodes: rustc_hash::FxHashMap<(usize, Body, bool, usize), (Vec2, Vec2)> = Default::default();
    for (c, &(f_n, f_t)) in mine.iter().zip(proposed) {
        let (new, old) = (c.normal * f_n + c.tangent * f_t, c.force());
        match &c.point {
            Some(p) => {
                let sides = [(false, &p.alpha, 1.0), (true, &p.beta, -1.0)];
                for (beta_side, weights, sign) in sides {
                    for (a, w) in weights.iter() {
                        let load = at_nodes.entry((c.alpha, c.beta, beta_side, a)).or_default();
                        load.0 += new * (sign * w);
                        load.1 += old * (sign * w);
                    }
                }
            }
            None => {
                d2.add((f_n - c.f_n).powi(2));
                d2.add((f_t - c.f_t).powi(2));
                f2.add(f_n * f_n);
                f2.add(f_t * f_t);
            }
        }
    }
    for (new, old) in at_nodes.values() {
        d2.add((new - old).norm_squared());
        f2.add(new.norm_squared());
    }
    [d2, f2]
}

/// Contact force on each active node of each of this rank's grains: +f on
/// α, −f on β, summed in the order given.
fn nodal_contact_forces<'a>(
    systems: &[Option<GrainSystem>],
    contacts: impl Iterator<Item = &'a ContactNode>,
) -> Vec<Vec<Vec2>> {
    let mut f: Vec<Vec<Vec2>> =
        systems.iter().map(|s| vec![Vec2::zeros(); s.as_ref().map_or(0, |s| s.nodes.len())]).collect();
    for c in contacts {
        match (&systems[c.alpha], &c.point) {
            (Some(_), Some(p)) => p.alpha.iter().for_each(|(a, n)| f[c.alpha][a] += c.force() * n),
            (Some(_), None) => f[c.alpha][c.alpha_node] += c.force(),
            (None, _) => {}
        }
        if let (Body::Grain(b), Some(nb)) = (c.beta, c.beta_node) {
            match (&systems[b], &c.point) {
                (Some(_), Some(p)) => p.beta.iter().for_each(|(a, n)| f[b][a] -= c.force() * n),
                (Some(_), None) => f[b][nb] -= c.force(),
                (None, _) => {}
            }
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::{stalled, BuildError, Model, StepReport, REPORT_COUNTS, STALL_WINDOW};
    use crate::grain::Grain;
    use crate::grid::{Grid, Vec2};
    use crate::material::{Lame, Material, NeoHookean};

    fn model() -> Model {
        Model::new(Grid::new(Vec2::zeros(), 1e-3), Vec::new(), Vec::new())
    }

    fn disk(diameter: f64) -> Grain {
        let material = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        Grain::disk(Vec2::new(0.0, 0.0), diameter, 1e-3, 2, 990.0, Vec2::zeros(), material)
    }

    /// `StepReport::new` puts each count in its field, and each name of
    /// `REPORT_COUNTS` labels the count of that field: distinct counts come
    /// out at the places of their names.
    #[test]
    fn report_counts_follow_their_names() {
        let report = StepReport::new([1, 2, 3, 4, 5, 6], Vec::new());
        let fields = (report.newton_iterations, report.contact_iterations, report.contact_nodes);
        let more = (report.active_contact_nodes, report.active_contacts, report.grain_contacts);
        assert_eq!((fields, more), ((1, 2, 3), (4, 5, 6)), "new puts each count in its field");
        let counts = report.counts();
        let at = |name: &str| counts[REPORT_COUNTS.iter().position(|n| *n == name).expect("a name")];
        assert_eq!(at("newton_iterations"), report.newton_iterations);
        assert_eq!(at("contact_iterations"), report.contact_iterations);
        assert_eq!(at("contact_nodes"), report.contact_nodes);
        assert_eq!(at("active_contact_nodes"), report.active_contact_nodes);
        assert_eq!(at("active_contacts"), report.active_contacts);
        assert_eq!(at("grain_contacts"), report.grain_contacts);
    }

    /// A disk smaller than a sub-cell's centre spacing holds no point and is
    /// refused, the model unchanged; a grain with points gets the next index.
    #[test]
    fn an_empty_grain_is_refused() {
        let mut m = model();
        assert_eq!(m.add_grain(disk(0.02)), Ok(0));
        let speck = disk(1e-5);
        assert!(speck.points.is_empty());
        assert_eq!(m.add_grain(speck), Err(BuildError::EmptyGrain));
        assert_eq!(m.grains.len(), 1);
        assert_eq!(m.add_grain(disk(0.01)), Ok(1));
    }

    /// A square, symmetric, non-negative table is taken; a ragged, an
    /// asymmetric, a negative or a NaN one is refused and the table kept.
    #[test]
    fn the_friction_table_is_square_symmetric_and_non_negative() {
        let mut m = model();
        let good = vec![vec![0.0, 0.3], vec![0.3, 0.5]];
        assert_eq!(m.set_friction(good.clone()), Ok(()));
        for bad in [
            vec![vec![0.0, 0.3], vec![0.3]],
            vec![vec![0.0, 0.3, 0.1], vec![], vec![0.1, 0.0, 0.0]],
            vec![vec![0.0, 0.3], vec![0.2, 0.5]],
            vec![vec![-0.1]],
            vec![vec![f64::NAN]],
        ] {
            assert_eq!(m.set_friction(bad.clone()), Err(BuildError::FrictionTable), "{bad:?}");
        }
        assert_eq!(m.friction, good);
        assert_eq!(m.set_friction(Vec::new()), Ok(()));
    }

    /// A residual falling by 0.85 per iteration (slower than the paper's
    /// coupling) never stalls; one cycling between two values does, once the
    /// window has passed; a short history never does.
    #[test]
    fn stall_detection() {
        let linear: Vec<f64> = (0..200).map(|k| 0.85f64.powi(k)).collect();
        assert!((1..=linear.len()).all(|n| !stalled(&linear[..n])));
        let cycling: Vec<f64> = (0..60).map(|k| if k % 2 == 0 { 0.3 } else { 0.5 }).collect();
        assert!(!stalled(&cycling[..STALL_WINDOW]));
        assert!(stalled(&cycling[..STALL_WINDOW + 1]));
    }
}
