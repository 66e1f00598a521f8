//! Contact update with each grain's condensed compliance (Delassus operator,
//! as LMGC90 does for meshed deformable bodies): the contact problem of the
//! linearised grains, v = v⁰ + W (f − f⁰), is solved with projected
//! Gauss–Seidel on the Signorini and Coulomb graphs. Where the paper's local
//! relation (eqs. 6–7) sees only the nodal mass, W also sees the grain's
//! stiffness and the coupling between contact nodes, so the coupled iteration
//! converges in a few passes even at nodes holding a sliver of mass.

use super::{Body, ContactNode};
use crate::error::SolverError;
use crate::grid::Vec2;
use crate::implicit::GrainSystem;
use rayon::prelude::*;

/// PGS sweeps are stopped when the largest force change of a sweep is below
/// this fraction of the largest force (or after `MAX_SWEEPS`).
const SWEEP_TOL: f64 = 1e-12;
const MAX_SWEEPS: usize = 10_000;

/// One contact unknown (normal or tangential force of a contact node).
struct Dof {
    contact: usize,
    tangential: bool,
}

/// The contact forces that solve the linearised contact problem, starting
/// from the current forces and relative velocities `v_rel` (per contact).
pub fn solve(
    systems: &mut [GrainSystem],
    contacts: &[ContactNode],
    v_rel: &[Vec2],
    dt: f64,
) -> Result<Vec<(f64, f64)>, SolverError> {
    let dofs: Vec<Dof> = contacts
        .iter()
        .enumerate()
        .flat_map(|(c, cn)| {
            let t = (cn.friction > 0.0).then_some(Dof { contact: c, tangential: true });
            std::iter::once(Dof { contact: c, tangential: false }).chain(t)
        })
        .collect();
    let blocks = grain_blocks(systems, contacts, &dofs, dt)?;
    // The (block, local row) of each dof: its grain α and, for a grain pair, β.
    let mut owners: Vec<Vec<(usize, usize)>> = vec![Vec::new(); dofs.len()];
    for (k, b) in blocks.iter().enumerate() {
        for (row, &i) in b.dofs.iter().enumerate() {
            owners[i].push((k, row));
        }
    }
    let dir = |d: &Dof| if d.tangential { contacts[d.contact].tangent } else { contacts[d.contact].normal };
    let mut v: Vec<f64> = dofs.iter().map(|d| v_rel[d.contact].dot(&dir(d))).collect();
    let mut f: Vec<f64> =
        dofs.iter().map(|d| if d.tangential { contacts[d.contact].f_t } else { contacts[d.contact].f_n }).collect();
    let diag: Vec<f64> = owners.iter().map(|o| o.iter().map(|&(k, r)| blocks[k].entry(r, r)).sum()).collect();
    for _ in 0..MAX_SWEEPS {
        let mut largest_change: f64 = 0.0;
        for i in 0..dofs.len() {
            let trial = f[i] - v[i] / diag[i];
            let new = if dofs[i].tangential {
                let bound = contacts[dofs[i].contact].friction * f[i - 1];
                trial.clamp(-bound, bound)
            } else {
                trial.max(0.0)
            };
            let delta = new - f[i];
            if delta != 0.0 {
                for &(k, row) in &owners[i] {
                    blocks[k].propagate(row, delta, &mut v);
                }
                f[i] = new;
                largest_change = largest_change.max(delta.abs());
            }
        }
        let largest = f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if largest_change <= SWEEP_TOL * largest {
            break;
        }
    }
    let mut out: Vec<(f64, f64)> = contacts.iter().map(|c| (c.f_n, c.f_t)).collect();
    for (d, value) in dofs.iter().zip(f) {
        if d.tangential {
            out[d.contact].1 = value;
        } else {
            out[d.contact].0 = value;
        }
    }
    Ok(out)
}

/// One grain's dense compliance over the contact dofs that touch it.
struct GrainBlock {
    /// Global dof of each local row.
    dofs: Vec<usize>,
    w: Vec<f64>,
}

impl GrainBlock {
    fn entry(&self, a: usize, b: usize) -> f64 {
        self.w[a * self.dofs.len() + b]
    }

    /// v += W[:, b] δ for the dofs of this grain (b a local row).
    fn propagate(&self, b: usize, delta: f64, v: &mut [f64]) {
        let m = self.dofs.len();
        for (a, &g) in self.dofs.iter().enumerate() {
            v[g] += self.w[a * m + b] * delta;
        }
    }
}

/// W_g for every grain with contacts. A force +f on α is −f on β, and v is
/// v_α − v_β, so both grains add their compliance with the same sign.
fn grain_blocks(
    systems: &mut [GrainSystem],
    contacts: &[ContactNode],
    dofs: &[Dof],
    dt: f64,
) -> Result<Vec<GrainBlock>, SolverError> {
    let mut per_grain: Vec<Vec<(usize, usize, Vec2)>> = vec![Vec::new(); systems.len()];
    for (i, d) in dofs.iter().enumerate() {
        let c = &contacts[d.contact];
        let dir = if d.tangential { c.tangent } else { c.normal };
        per_grain[c.alpha].push((i, c.alpha_node, dir));
        if let (Body::Grain(b), Some(nb)) = (c.beta, c.beta_node) {
            per_grain[b].push((i, nb, -dir));
        }
    }
    systems
        .par_iter_mut()
        .zip(per_grain.into_par_iter())
        .filter(|(_, list)| !list.is_empty())
        .map(|(system, list)| {
            let dirs: Vec<(usize, Vec2)> = list.iter().map(|&(_, node, dir)| (node, dir)).collect();
            let w = system.compliance(&dirs, dt)?;
            Ok(GrainBlock { dofs: list.iter().map(|&(i, _, _)| i).collect(), w })
        })
        .collect()
}
