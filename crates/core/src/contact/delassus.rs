//! Contact update with each grain's condensed compliance (Delassus operator,
//! as LMGC90 does for meshed deformable bodies): the contact problem of the
//! linearised grains, v = v⁰ + W (f − f⁰), is solved with projected
//! Gauss–Seidel on the Signorini and Coulomb graphs. Where the paper's local
//! relation (eqs. 6–7) sees only the nodal mass, W also sees the grain's
//! stiffness and the coupling between contact nodes, so the coupled iteration
//! converges in a few passes even at nodes holding a sliver of mass.
//!
//! Distributed: the rank owning α updates the pair (α, β). It holds the rows
//! of W_α and W_β for the pair's unknowns (W_β comes from β's owner) and
//! the velocity they have accumulated, u_k = W_k[pair rows, :] (f − f⁰), per
//! grain k. Gauss–Seidel runs colour by colour (`Plan::colour`): the pairs
//! of a colour share no grain, so their updates commute (and run on the
//! rank's threads in parallel, `Sides`), and after each
//! colour the force increments go to the ranks holding rows of the grains
//! they act on. The sweep order, hence every result, is the same for any
//! number of ranks. The exchanges are `parallel::phases::send_compliance_rows`
//! and `parallel::phases::share_increments`.

use std::sync::{Mutex, MutexGuard};

use nalgebra::{DMatrix, DVector};
use rustc_hash::FxHashMap;

use rayon::prelude::*;

use super::{Body, ContactNode};
use crate::error::SolverError;
use crate::grid::Vec2;
use crate::implicit::{Direction, GrainSystem};
use crate::parallel::phases::{send_compliance_rows, share_increments, Increment};
use crate::parallel::{agree, max_over_ranks, Comm, Plan};

/// PGS sweeps are stopped when the largest force change of a sweep is below
/// a fraction of the largest force (`sweep_tolerance`, or after `MAX_SWEEPS`);
/// the fraction is never below this, a linearised problem solved to round-off.
pub const SWEEP_TOL: f64 = 1e-12;
const MAX_SWEEPS: usize = 10_000;

/// The fraction of the largest force below which the sweeps of an update
/// stop, for the forcing term `forcing` (`StepParams::sweep_forcing`) and the
/// relative change of the step's last accepted update (None before the
/// first): an inexact Newton step of the contact problem (Dembo, Eisenstat &
/// Steihaug, *SIAM J. Numer. Anal.* 19, 1982), as accurate as the outer
/// iteration can use, where solving each to `SWEEP_TOL` took a tenth of the
/// λ = 100 MPa compaction's time in sweeps whose precision the next grain
/// solves discard.
pub fn sweep_tolerance(forcing: f64, last_change: Option<f64>) -> f64 {
    (forcing * last_change.unwrap_or(1.0)).max(SWEEP_TOL)
}

/// A pair of bodies: (α, β).
pub type PairKey = (usize, Body);

/// Rows of grain k's compliance for one pair's unknowns, against every
/// unknown that acts on k.
#[derive(Debug, Clone)]
pub(crate) struct BlockRows {
    /// First column of each pair acting on k (its unknowns are contiguous).
    pub(crate) columns: FxHashMap<PairKey, usize>,
    pub(crate) width: usize,
    /// First column of this pair's own unknowns.
    pub(crate) own: usize,
    pub(crate) rows: Vec<f64>,
}

/// One pair this rank updates.
struct Pair {
    key: PairKey,
    phase: usize,
    /// (contact within the pair, tangential) of each unknown.
    dofs: Vec<(usize, bool)>,
    first_contact: usize,
    /// Where α's side, then β's for a grain β, is in `Sides`: (grain slot,
    /// index among the sides of that grain).
    sides: Vec<(usize, usize)>,
    v0: Vec<f64>,
    f: Vec<f64>,
    /// Whether a pass solves this pair's own problem exactly
    /// (`Pair::exact_sweep`) instead of one unknown at a time.
    exact: bool,
}

/// One grain's part of a pair: its compliance rows for the pair's unknowns,
/// the same stored by column (`add_column` reads one at every update, and a
/// row-major column is strided by the width of the grain's whole block),
/// and the velocity u_k they have accumulated.
struct Side {
    rows: BlockRows,
    /// `rows.rows` column-major: entry (r, c) at c × (the pair's unknowns) + r.
    by_column: Vec<f64>,
    u: Vec<f64>,
}

impl Side {
    fn new(rows: BlockRows) -> Side {
        let n = rows.rows.len() / rows.width;
        let by_column = (0..rows.width * n).map(|k| rows.rows[(k % n) * rows.width + k / n]).collect();
        Side { rows, by_column, u: vec![0.0; n] }
    }

    /// W_k[i, j] between the pair's own unknowns i and j.
    fn entry(&self, i: usize, j: usize) -> f64 {
        self.rows.rows[i * self.rows.width + self.rows.own + j]
    }

    /// u += W_k[:, column of (pair, i)] δ.
    fn add_column(&mut self, pair: &PairKey, i: usize, delta: f64) {
        let n = self.u.len();
        let col = self.rows.columns[pair] + i;
        for (u, w) in self.u.iter_mut().zip(&self.by_column[col * n..(col + 1) * n]) {
            *u += w * delta;
        }
    }
}

/// The sides of every pair held here, grouped by grain: a pair's update
/// reads and changes only the sides on its own grains, so pairs that share
/// no grain (those of one colour) update in parallel, each holding its
/// grains' locks, and every side sees the same sequence of changes as in a
/// serial sweep.
struct Sides {
    slot: FxHashMap<usize, usize>,
    of_grain: Vec<Mutex<Vec<Side>>>,
}

impl Sides {
    /// u += W[:, (pair, i)] δ on every side held here of the pair's grains.
    fn apply(&self, pair: &PairKey, i: usize, delta: f64) {
        for k in grains_of(pair) {
            if let Some(&slot) = self.slot.get(&k) {
                for side in self.of_grain[slot].lock().expect("a side lock").iter_mut() {
                    side.add_column(pair, i, delta);
                }
            }
        }
    }
}

/// α, and β if it is a grain.
fn grains_of(pair: &PairKey) -> impl Iterator<Item = usize> {
    std::iter::once(pair.0).chain(match pair.1 {
        Body::Grain(b) => Some(b),
        Body::Wall(_) => None,
    })
}

/// The rows of the grains' compliance for each of this rank's pairs:
/// W_k[pair's unknowns, every unknown acting on k] for its grain(s) k, from
/// the factorisations of the grains' last Newton iterations. Computed anew at
/// every contact iteration, so that the update is a Newton step of the contact
/// problem about the current grain solves: a W kept from the step's first
/// solve misses how far a large step deforms the grains, and the coupled
/// iteration then stalls (quasi-static steps of the 30-grain compaction at
/// Δt = 0.125–0.5 ms: contact residual 2e-3 to 0.5 after 20 passes).
pub struct Rows(FxHashMap<(usize, PairKey), BlockRows>);

/// `Rows` for this rank's pairs (`mine`, key order); `foreign`: the contacts
/// of other ranks' pairs whose β this rank owns (their rows go to α's owner).
pub fn compliance_rows(
    systems: &mut [Option<GrainSystem>],
    plan: &Plan,
    (mine, foreign): (&[ContactNode], &[ContactNode]),
    dt: f64,
    comm: &mut dyn Comm,
) -> Result<Rows, SolverError> {
    let (blocks, status) = match grain_blocks(systems, plan, mine, foreign, dt).into_iter().collect() {
        Ok(blocks) => (blocks, Ok(0.0)),
        Err(e) => (Vec::new(), Err(e)),
    };
    agree(comm, status)?;
    let mut blocks: FxHashMap<(usize, PairKey), BlockRows> = blocks.into_iter().flatten().collect();
    // Rows of β's compliance for the pairs whose α another rank owns.
    let outgoing: Vec<(PairKey, BlockRows)> = {
        let mut keys: Vec<(usize, PairKey)> = blocks.keys().filter(|(_, key)| !plan.owns(key.0)).copied().collect();
        keys.sort_unstable();
        keys.into_iter().map(|k| (k.1, blocks.remove(&k).expect("a block"))).collect()
    };
    for (key, rows) in send_compliance_rows(comm, plan, outgoing)? {
        let Body::Grain(b) = key.1 else { unreachable!("wall rows stay with their grain") };
        blocks.insert((b, key), rows);
    }
    Ok(Rows(blocks))
}

/// The contact forces of this rank's pairs (`mine`, key order) that solve
/// the linearised contact problem with compliance `rows`, starting from the
/// current forces and relative velocities `v_rel` (per contact of `mine`),
/// to `sweep_tol` (`sweep_tolerance`).
pub fn solve(
    rows: &Rows,
    plan: &Plan,
    mine: &[ContactNode],
    v_rel: &[Vec2],
    comm: &mut dyn Comm,
    sweep_tol: f64,
) -> Result<Vec<(f64, f64)>, SolverError> {
    let (mut pairs, sides) = local_pairs(plan, mine, v_rel, &rows.0);
    // Phase by phase; a stable sort keeps key order within each.
    pairs.sort_by_key(|p| p.phase);
    for _ in 0..MAX_SWEEPS {
        let mut largest_change: f64 = 0.0;
        let mut rest = &mut pairs[..];
        for phase in 0..=plan.colours {
            let n = rest.iter().take_while(|p| p.phase == phase).count();
            let (members, after) = std::mem::take(&mut rest).split_at_mut(n);
            rest = after;
            // Pairs of a colour share no grain; wall pairs (the last phase) may.
            let sweep = |p: &mut Pair| {
                let exact = if p.exact { p.exact_sweep(&sides, mine) } else { None };
                exact.unwrap_or_else(|| p.sweep(&sides, mine))
            };
            let changes: Vec<Vec<(usize, f64)>> = if phase < plan.colours {
                members.par_iter_mut().map(sweep).collect()
            } else {
                members.iter_mut().map(sweep).collect()
            };
            let deltas: Vec<Increment> =
                members.iter().zip(&changes).flat_map(|(p, c)| c.iter().map(|&(i, delta)| (p.key, i, delta))).collect();
            largest_change = deltas.iter().fold(largest_change, |m, d| m.max(d.2.abs()));
            for (key, i, delta) in share_increments(comm, plan, phase, &deltas)? {
                sides.apply(&key, i, delta);
            }
        }
        let largest = pairs.iter().flat_map(|p| &p.f).fold(0.0f64, |m, x| m.max(x.abs()));
        let global = max_over_ranks(comm, &[largest_change, largest])?;
        if global[0] <= sweep_tol * global[1] {
            break;
        }
    }
    let mut forces: Vec<(f64, f64)> = mine.iter().map(|c| (c.f_n, c.f_t)).collect();
    for p in &pairs {
        for (&(c, tangential), &value) in p.dofs.iter().zip(&p.f) {
            let slot = &mut forces[p.first_contact + c];
            if tangential {
                slot.1 = value;
            } else {
                slot.0 = value;
            }
        }
    }
    Ok(forces)
}

impl Pair {
    /// One projected Gauss–Seidel pass over this pair's unknowns, each update
    /// applied at once to every side of its grains; returns the changes
    /// (unknown, δ).
    fn sweep(&mut self, sides: &Sides, mine: &[ContactNode]) -> Vec<(usize, f64)> {
        let mut held: Vec<MutexGuard<Vec<Side>>> =
            self.sides.iter().map(|&(slot, _)| sides.of_grain[slot].lock().expect("a side lock")).collect();
        let mut changes = Vec::new();
        for i in 0..self.dofs.len() {
            let (mut v, mut diag) = (self.v0[i], 0.0);
            for (&(_, index), grain) in self.sides.iter().zip(&held) {
                v += grain[index].u[i];
                diag += grain[index].entry(i, i);
            }
            let (c, tangential) = self.dofs[i];
            let trial = self.f[i] - v / diag;
            let new = if tangential {
                let bound = mine[self.first_contact + c].friction * self.f[i - 1];
                trial.clamp(-bound, bound)
            } else {
                trial.max(0.0)
            };
            let delta = new - self.f[i];
            self.f[i] = new;
            if delta != 0.0 {
                for grain in held.iter_mut() {
                    grain.iter_mut().for_each(|side| side.add_column(&self.key, i, delta));
                }
                changes.push((i, delta));
            }
        }
        changes
    }

    /// One block Gauss–Seidel pass over a pair: its own linearised contact
    /// problem with the other pairs' forces held, v = v⁽ᵏ⁾ + W_pp δ, each
    /// normal force f_n ≥ 0 with v_n ≥ 0 and f_n v_n = 0, each tangential
    /// force within ±μ_f f_n of the normal force the pass starts from, where
    /// v_t is 0 unless it is at a bound that v_t pushes it against. That is a
    /// convex quadratic over a box, solved exactly (`box_active_set`); the
    /// next pass takes the friction bounds from the
    /// normal forces this one ends with, and the passes' fixed point is the
    /// Coulomb law. Point contacts need it: neighbouring points of one patch
    /// have nearly proportional stencils, W_pp is nearly singular along their
    /// difference, and scalar Gauss–Seidel contracts there at 1 − O(1/κ) a
    /// sweep (the §6.1 grain with quadratic B-splines at 1 µs: 10 000 sweeps
    /// an update for 80 updates, the iteration stalling at 1.3× its
    /// tolerance). Returns the changes (unknown, δ), as `sweep`, or None,
    /// changing nothing, where round-off leaves a free block not positive
    /// definite (stencils that coincide to the last bits).
    fn exact_sweep(&mut self, sides: &Sides, mine: &[ContactNode]) -> Option<Vec<(usize, f64)>> {
        let mut held: Vec<MutexGuard<Vec<Side>>> =
            self.sides.iter().map(|&(slot, _)| sides.of_grain[slot].lock().expect("a side lock")).collect();
        let n = self.dofs.len();
        let w = DMatrix::from_fn(n, n, |i, j| {
            self.sides.iter().zip(&held).map(|(&(_, index), grain)| grain[index].entry(i, j)).sum::<f64>()
        });
        let mut v: DVector<f64> = DVector::from_fn(n, |i, _| {
            self.sides.iter().zip(&held).fold(self.v0[i], |v, (&(_, index), grain)| v + grain[index].u[i])
        });
        let before = self.f.clone();
        let bounds: Vec<(f64, f64)> = (0..n)
            .map(|i| match self.dofs[i] {
                (c, true) => {
                    let b = mine[self.first_contact + c].friction * before[i - 1];
                    (-b, b)
                }
                (_, false) => (0.0, f64::INFINITY),
            })
            .collect();
        // A friction force the last pass's normal force allowed may lie beyond this one's.
        for (i, &(lo, hi)) in bounds.iter().enumerate() {
            let clamped = self.f[i].clamp(lo, hi);
            v += w.column(i) * (clamped - self.f[i]);
            self.f[i] = clamped;
        }
        if !box_active_set(&w, &mut v, &mut self.f, &bounds) {
            self.f = before;
            return None;
        }
        let changes: Vec<(usize, f64)> =
            self.f.iter().zip(&before).enumerate().filter(|(_, (f, b))| f != b).map(|(i, (f, b))| (i, f - b)).collect();
        for &(i, delta) in &changes {
            for grain in held.iter_mut() {
                grain.iter_mut().for_each(|side| side.add_column(&self.key, i, delta));
            }
        }
        Some(changes)
    }
}

/// Minimises ½ δᵀ W δ + vᵀ δ over f + δ in the box `bounds` (lower, upper
/// per unknown), from f in it, by a primal active-set method (Lawson &
/// Hanson, *Solving Least Squares Problems*, 1974, ch. 23, with two-sided
/// bounds): Newton on the free unknowns, stopping at the first bound met,
/// then freeing the bound unknown that the gradient pushes furthest into the
/// box. W symmetric positive definite: each step lowers the quadratic and it
/// ends in finitely many. f and v (= v⁰ + W (f − f⁰)) are updated in place;
/// false where round-off leaves a free block not positive definite.
fn box_active_set(w: &DMatrix<f64>, v: &mut DVector<f64>, f: &mut [f64], bounds: &[(f64, f64)]) -> bool {
    let n = f.len();
    let mut free: Vec<bool> = (0..n).map(|i| bounds[i].0 < f[i] && f[i] < bounds[i].1).collect();
    for _ in 0..3 * n + 3 {
        let set: Vec<usize> = (0..n).filter(|&i| free[i]).collect();
        if !set.is_empty() {
            let a = DMatrix::from_fn(set.len(), set.len(), |r, c| w[(set[r], set[c])]);
            let Some(cholesky) = a.cholesky() else { return false };
            let d = cholesky.solve(&DVector::from_fn(set.len(), |r, _| -v[set[r]]));
            // The longest step along d that stays in the box, and the bound it meets.
            let (mut step, mut blocking) = (1.0, None);
            for (r, &i) in set.iter().enumerate().filter(|&(r, _)| d[r] != 0.0) {
                let bound = if d[r] < 0.0 { bounds[i].0 } else { bounds[i].1 };
                let reach = (bound - f[i]) / d[r];
                if reach < step {
                    (step, blocking) = (reach.max(0.0), Some((i, bound)));
                }
            }
            for (r, &i) in set.iter().enumerate() {
                f[i] += step * d[r];
                *v += w.column(i) * (step * d[r]);
            }
            if let Some((i, bound)) = blocking {
                (f[i], free[i]) = (bound, false);
                continue;
            }
        }
        // Optimal on the free set: free the bound force that Gauss–Seidel
        // would move most into the box, as long as it would move it at all.
        let largest = f.iter().fold(0.0f64, |m, &f| m.max(f.abs()));
        let into_box = |j: usize| {
            let rise = -v[j] / w[(j, j)];
            let (lo, hi) = bounds[j];
            if (f[j] <= lo && rise > 0.0) || (f[j] >= hi && rise < 0.0) {
                rise.abs()
            } else {
                0.0
            }
        };
        let pick = (0..n)
            .filter(|&j| !free[j] && bounds[j].0 < bounds[j].1 && into_box(j) > SWEEP_TOL * largest)
            .max_by(|&a, &b| into_box(a).total_cmp(&into_box(b)));
        match pick {
            Some(j) => free[j] = true,
            None => break,
        }
    }
    true
}

/// This rank's pairs, grouped from `mine`, with their rows and starting state.
fn local_pairs(
    plan: &Plan,
    mine: &[ContactNode],
    v_rel: &[Vec2],
    blocks: &FxHashMap<(usize, PairKey), BlockRows>,
) -> (Vec<Pair>, Sides) {
    let mut pairs: Vec<Pair> = Vec::new();
    let (mut slot, mut of_grain): (FxHashMap<usize, usize>, Vec<Vec<Side>>) = Default::default();
    let mut start = 0;
    while start < mine.len() {
        let key = (mine[start].alpha, mine[start].beta);
        let end = start + mine[start..].iter().take_while(|c| (c.alpha, c.beta) == key).count();
        let contacts = &mine[start..end];
        let dofs: Vec<(usize, bool)> = contacts
            .iter()
            .enumerate()
            .flat_map(|(c, cn)| std::iter::once((c, false)).chain((cn.friction > 0.0).then_some((c, true))))
            .collect();
        let dir = |&(c, t): &(usize, bool)| if t { contacts[c].tangent } else { contacts[c].normal };
        let v0 = dofs.iter().map(|d| v_rel[start + d.0].dot(&dir(d))).collect();
        let f = dofs.iter().map(|&(c, t)| if t { contacts[c].f_t } else { contacts[c].f_n }).collect();
        let sides = grains_of(&key)
            .map(|k| {
                let s = *slot.entry(k).or_insert_with(|| {
                    of_grain.push(Vec::new());
                    of_grain.len() - 1
                });
                of_grain[s].push(Side::new(blocks[&(k, key)].clone()));
                (s, of_grain[s].len() - 1)
            })
            .collect();
        let phase = match key.1 {
            Body::Grain(b) => plan.colour[plan.pair_index(key.0, b).expect("a candidate pair")],
            Body::Wall(_) => plan.colours,
        };
        // Node contacts act on distinct nodes, and Gauss–Seidel contracts fast
        // there (1.7 sweeps an update on the 30-grain compaction).
        let exact = contacts.iter().any(|c| c.point.is_some());
        pairs.push(Pair { key, phase, dofs, first_contact: start, sides, v0, f, exact });
        start = end;
    }
    (pairs, Sides { slot, of_grain: of_grain.into_iter().map(Mutex::new).collect() })
}

/// For each owned grain k, W_k over every unknown acting on k (key order),
/// split into the rows of each pair: ((k, pair), rows). A force +f on α is
/// −f on β, and v is v_α − v_β, so both grains add their compliance with
/// the same sign.
type Blocks = Vec<((usize, PairKey), BlockRows)>;

fn grain_blocks(
    systems: &mut [Option<GrainSystem>],
    plan: &Plan,
    mine: &[ContactNode],
    foreign: &[ContactNode],
    dt: f64,
) -> Vec<Result<Blocks, SolverError>> {
    let mut acting: Vec<Vec<&ContactNode>> = vec![Vec::new(); systems.len()];
    for c in mine.iter().chain(foreign) {
        if plan.owns(c.alpha) {
            acting[c.alpha].push(c);
        }
        if let Body::Grain(b) = c.beta {
            if plan.owns(b) {
                acting[b].push(c);
            }
        }
    }
    systems
        .par_iter_mut()
        .zip(acting.into_par_iter())
        .enumerate()
        .filter(|(_, (s, list))| s.is_some() && !list.is_empty())
        .map(|(k, (system, mut list))| {
            list.sort_by_key(|c| c.key());
            let system = system.as_mut().expect("an owned grain");
            let mut dirs: Vec<Direction> = Vec::new();
            let mut firsts: Vec<(PairKey, usize, usize)> = Vec::new();
            for c in &list {
                let key = (c.alpha, c.beta);
                if firsts.last().map(|f| f.0) != Some(key) {
                    firsts.push((key, dirs.len(), 0));
                }
                let (stencil, sign): (Vec<(usize, f64)>, f64) = match (c.alpha == k, &c.point) {
                    (true, Some(p)) => (p.alpha.iter().collect(), 1.0),
                    (true, None) => (vec![(c.alpha_node, 1.0)], 1.0),
                    (false, Some(p)) => (p.beta.iter().collect(), -1.0),
                    (false, None) => (vec![(c.beta_node.expect("β node"), 1.0)], -1.0),
                };
                let along = |d: Vec2| -> Direction { stencil.iter().map(|&(a, n)| (a, d * (n * sign))).collect() };
                dirs.push(along(c.normal));
                if c.friction > 0.0 {
                    dirs.push(along(c.tangent));
                }
                firsts.last_mut().expect("a pair").2 += c.dofs();
            }
            let w = system.compliance(&dirs, dt)?;
            let width = dirs.len();
            let columns: FxHashMap<PairKey, usize> = firsts.iter().map(|&(key, first, _)| (key, first)).collect();
            Ok(firsts
                .iter()
                .map(|&(key, first, n)| {
                    let rows = w[first * width..(first + n) * width].to_vec();
                    ((k, key), BlockRows { columns: columns.clone(), width, own: first, rows })
                })
                .collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One wall pair on grain 0 of unknowns `dofs` (contact, tangential), with
    /// compliance `w` (row-major), relative velocities `v0` and forces 0.
    fn wall_pair(w: &[f64], v0: &[f64], dofs: Vec<(usize, bool)>) -> (Pair, Sides) {
        let (n, key) = (v0.len(), (0, Body::Wall(0)));
        let rows = BlockRows { columns: [(key, 0)].into_iter().collect(), width: n, own: 0, rows: w.to_vec() };
        let pair = Pair {
            key,
            phase: 0,
            dofs,
            first_contact: 0,
            sides: vec![(0, 0)],
            v0: v0.to_vec(),
            f: vec![0.0; n],
            exact: true,
        };
        let sides = Sides { slot: [(0, 0)].into_iter().collect(), of_grain: vec![Mutex::new(vec![Side::new(rows)])] };
        (pair, sides)
    }

    /// Eight rims on a wall line, two a cell, each loading the grid with the
    /// quadratic B-spline weights of its x (the y weights, common to all, drop
    /// out): W = B Bᵀ + 1e-8 I has rank 7 but for the diagonal, and is nearly
    /// singular along forces that B maps to nothing. The grain approaches
    /// fastest at the middle (v0 = −1 + 0.2 (x − x̄)²), symmetric about x̄.
    fn patch() -> (Vec<f64>, Vec<f64>) {
        let weight = |t: f64| match t.abs() {
            t if t < 0.5 => 0.75 - t * t,
            t if t < 1.5 => 0.5 * (1.5 - t).powi(2),
            _ => 0.0,
        };
        let x: Vec<f64> = (0..8).map(|i| 1.25 + 0.5 * i as f64).collect();
        let b = |i: usize, node: usize| weight(x[i] - node as f64);
        let w = (0..64)
            .map(|k| {
                (0..8).map(|node| b(k / 8, node) * b(k % 8, node)).sum::<f64>() + if k % 9 == 0 { 1e-8 } else { 0.0 }
            })
            .collect();
        let mean = x.iter().sum::<f64>() / 8.0;
        (w, x.iter().map(|x| -1.0 + 0.2 * (x - mean).powi(2)).collect())
    }

    /// The largest violation of the Signorini conditions f ≥ 0, v ≥ 0,
    /// f·v = 0 with v = v0 + W f, relative to the largest force and to |v0| ≤ 1.
    fn signorini_violation(w: &[f64], v0: &[f64], f: &[f64]) -> f64 {
        let n = v0.len();
        let scale = f.iter().fold(f64::MIN_POSITIVE, |m, x| m.max(x.abs()));
        (0..n)
            .map(|i| {
                let v = v0[i] + (0..n).map(|j| w[i * n + j] * f[j]).sum::<f64>();
                (-f[i] / scale).max(-v).max((f[i] / scale * v).abs())
            })
            .fold(0.0, f64::max)
    }

    /// The largest difference of two force vectors, relative to the largest force of `b`.
    fn difference(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        a.iter().zip(b).map(|(a, b)| (a - b).abs() / scale).fold(0.0, f64::max)
    }

    /// The exact pass solves the nearly singular patch in one pass, to the
    /// solution found independently by trying every active set (W is positive
    /// definite, so it is unique) and mirror-symmetric as the patch is.
    /// Scalar Gauss–Seidel after 10 000 sweeps is still 15 % off it and
    /// 15 % asymmetric (measured), the seed of a held grain's turn: the test
    /// fails if the exact pass falls back to it. Tolerances: the Signorini
    /// conditions to 1e-12, the round-off of v's O(1) terms, which also tells
    /// the enumeration's one solution from active sets that miss it by
    /// 1e-7 in v; the forces to 1e-6, round-off times W's condition, 2e8.
    #[test]
    fn the_exact_pass_solves_a_nearly_singular_pair() {
        let (w, v0) = patch();
        let n = v0.len();
        let normals = || (0..n).map(|c| (c, false)).collect();
        let (mut pair, sides) = wall_pair(&w, &v0, normals());
        pair.exact_sweep(&sides, &[]).expect("a positive definite W");
        let exact = pair.f.clone();
        assert!(signorini_violation(&w, &v0, &exact) < 1e-12, "{exact:?}");

        let (mut scalar, sides) = wall_pair(&w, &v0, normals());
        (0..MAX_SWEEPS).for_each(|_| drop(scalar.sweep(&sides, &[])));
        assert!(difference(&scalar.f, &exact) > 1e-2, "Gauss–Seidel converged: {:?}", scalar.f);

        let enumerated = (0..1usize << n)
            .filter_map(|set| {
                let free: Vec<usize> = (0..n).filter(|i| set >> i & 1 == 1).collect();
                let a = DMatrix::from_fn(free.len(), free.len(), |r, c| w[free[r] * n + free[c]]);
                let solved = if free.is_empty() {
                    Some(DVector::zeros(0))
                } else {
                    a.lu().solve(&DVector::from_fn(free.len(), |r, _| -v0[free[r]]))
                }?;
                let mut f = vec![0.0; n];
                free.iter().zip(solved.iter()).for_each(|(&i, &x)| f[i] = x);
                (signorini_violation(&w, &v0, &f) < 1e-12).then_some(f)
            })
            .next()
            .expect("an active set solves it");
        assert!(difference(&exact, &enumerated) < 1e-6, "{exact:?} against {enumerated:?}");
        let mirrored: Vec<f64> = exact.iter().rev().copied().collect();
        assert!(difference(&mirrored, &exact) < 1e-6, "asymmetric: {exact:?}");
    }

    /// Three frictional contacts (μ_f = 0.3) of a patch, each loading the
    /// grid through its B-spline weights along the wall's normal (y) and
    /// tangent (x), with node compliances that couple the two; the grain
    /// approaches (v0_n < 0) and slides (v0_t > 0).
    fn frictional_patch() -> (Vec<f64>, Vec<f64>, Vec<(usize, bool)>) {
        let weight = |t: f64| match t.abs() {
            t if t < 0.5 => 0.75 - t * t,
            t if t < 1.5 => 0.5 * (1.5 - t).powi(2),
            _ => 0.0,
        };
        let x = [1.25, 1.75, 2.3];
        let dofs: Vec<(usize, bool)> = (0..3).flat_map(|c| [(c, false), (c, true)]).collect();
        // The load of unknown i on node a's (x, y) components, through a node
        // compliance [[1, 0.3], [0.3, 1]] (its square root's rows).
        let load = |(c, tangential): (usize, bool), a: usize| {
            let w = weight(x[c] - a as f64);
            if tangential {
                [0.98 * w, 0.2 * w]
            } else {
                [0.2 * w, 0.98 * w]
            }
        };
        let n = dofs.len();
        let w = (0..n * n)
            .map(|k| {
                let (i, j) = (dofs[k / n], dofs[k % n]);
                let dot: f64 = (0..4).map(|a| load(i, a)[0] * load(j, a)[0] + load(i, a)[1] * load(j, a)[1]).sum();
                dot + if k / n == k % n { 1e-6 } else { 0.0 }
            })
            .collect();
        let v0 = vec![-1.0, 0.4, -0.8, 0.5, -0.2, 0.3];
        (w, v0, dofs)
    }

    /// Repeated exact passes, as `solve` makes them, reach the Coulomb
    /// solution of the frictional patch found independently by trying, for
    /// each contact, every state (apart, stuck, sliding either way) and
    /// keeping the one assignment that meets all of the law's conditions.
    /// Tolerance: the passes stop at 1e-14 of the largest force, and W's
    /// condition (about 1e6) takes the forces' round-off to about 1e-10.
    #[test]
    fn exact_passes_reach_the_coulomb_solution() {
        let (w, v0, dofs) = frictional_patch();
        let (n, mu) = (v0.len(), 0.3);
        let contact = ContactNode { friction: mu, ..crate::contact::sample_contact(Body::Wall(0), None) };
        let mine = vec![contact.clone(), contact.clone(), contact];
        let (mut pair, sides) = wall_pair(&w, &v0, dofs);
        for pass in 0.. {
            let changes = pair.exact_sweep(&sides, &mine).expect("a positive definite W");
            let largest = pair.f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            if changes.iter().all(|&(_, d)| d.abs() <= 1e-14 * largest) {
                break;
            }
            assert!(pass < 100, "the passes do not settle: {:?}", pair.f);
        }
        let velocity = |f: &[f64], i: usize| v0[i] + (0..n).map(|j| w[i * n + j] * f[j]).sum::<f64>();
        let solutions: Vec<Vec<f64>> = (0..4usize.pow(3))
            .filter_map(|code| {
                let states: Vec<usize> = (0..3).map(|c| code / 4usize.pow(c) % 4).collect();
                // Rows of the linear conditions of each state: 0 apart (f = 0), 1 stuck
                // (v = 0), 2 and 3 sliding (v_n = 0, f_t = ∓μ f_n).
                let mut a = DMatrix::zeros(n, n);
                let mut b = DVector::zeros(n);
                for (c, &state) in states.iter().enumerate() {
                    let (i, t) = (2 * c, 2 * c + 1);
                    match state {
                        0 => (a[(i, i)], a[(t, t)]) = (1.0, 1.0),
                        _ => {
                            (0..n).for_each(|j| a[(i, j)] = w[i * n + j]);
                            b[i] = -v0[i];
                            if state == 1 {
                                (0..n).for_each(|j| a[(t, j)] = w[t * n + j]);
                                b[t] = -v0[t];
                            } else {
                                (a[(t, t)], a[(t, i)]) = (1.0, if state == 2 { mu } else { -mu });
                            }
                        }
                    }
                }
                let f: Vec<f64> = a.lu().solve(&b)?.iter().copied().collect();
                let meets = (0..3).all(|c| {
                    let (i, t) = (2 * c, 2 * c + 1);
                    let (v_n, v_t) = (velocity(&f, i), velocity(&f, t));
                    match states[c] {
                        0 => v_n >= 0.0,
                        1 => f[i] >= 0.0 && f[t].abs() <= mu * f[i],
                        2 => f[i] >= 0.0 && v_t >= 0.0,
                        _ => f[i] >= 0.0 && v_t <= 0.0,
                    }
                });
                meets.then_some(f)
            })
            .collect();
        assert_eq!(solutions.len(), 1, "{solutions:?}");
        assert!(difference(&pair.f, &solutions[0]) < 1e-9, "{:?} against {:?}", pair.f, solutions[0]);
    }
}
