//! Every exchange of a step, by name, in the order a step makes them
//! (`step.rs`, paper Fig. 3): each takes and returns typed data, and says who
//! sends what to whom and in what order. The order is what keeps results
//! independent of the split: a receiver reads each sender's items in the
//! sender's order, and what it does with them follows a global order (grain,
//! pair or key order) that no rank's share of the grains changes.
//!
//! Point-to-point exchanges go along the plan's lists (`Plan::to_alpha_owners`,
//! `Plan::from_beta_owners`, `Plan::phases`): every rank of a list gets a
//! message, empty if it has nothing for it, so that the ranks' calls match.
//! The byte layout of each type is its `Wire` implementation.

use std::collections::HashMap;

use super::codec::Writer;
use super::wire::{decode, Wire};
use super::{Comm, Plan};
use crate::contact::delassus::{BlockRows, PairKey};
use crate::contact::{Body, ContactNode, ContactSide};
use crate::error::SolverError;
use crate::grid::{Vec2, Window};

/// A pair with contact nodes, as `gather_active_pairs` carries it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActivePair {
    /// The candidate pair of this index (`Plan::pairs`).
    Candidate(usize),
    /// A pair of this grain with a wall.
    Wall(usize),
}

/// One force increment of the compliance update: (pair, unknown within the
/// pair, δ).
pub type Increment = (PairKey, usize, f64);

/// Messages to ranks, each item appended to its destination's message in
/// the order given.
#[derive(Default)]
struct Outbox(HashMap<usize, Writer>);

impl Outbox {
    fn put(&mut self, to: usize, item: &impl Wire) {
        item.write(self.0.entry(to).or_default());
    }

    /// Sends each rank of `send_to` its message (possibly empty) and returns
    /// what each rank of `recv_from` sent, in that order, item by item.
    fn send<T: Wire>(
        mut self,
        comm: &mut dyn Comm,
        send_to: &[usize],
        recv_from: &[usize],
    ) -> Result<Vec<Vec<T>>, SolverError> {
        let payloads = send_to.iter().map(|r| self.0.remove(r).map_or(Vec::new(), Writer::into_bytes)).collect();
        debug_assert!(self.0.is_empty(), "data for a rank outside the plan");
        Ok(comm.exchange(send_to, payloads, recv_from)?.iter().map(|bytes| decode(bytes)).collect())
    }
}

/// Every grain's window this step (empty for the grains no rank steps, as
/// for a grain without points). Allgather: each rank sends (grain, window)
/// of the grains it owns, in the order of `owned` (grain order); every rank
/// receives all of them, rank by rank.
pub fn gather_windows(
    comm: &mut dyn Comm,
    owned: impl IntoIterator<Item = (usize, Window)>,
    grains: usize,
) -> Result<Vec<Window>, SolverError> {
    let mut w = Writer::default();
    owned.into_iter().for_each(|item| item.write(&mut w));
    let mut windows = vec![Window { lower: [0, 0], shape: [0, 0] }; grains];
    for bytes in comm.allgather(w.into_bytes())? {
        for (g, window) in decode::<(usize, Window)>(&bytes) {
            windows[g] = window;
        }
    }
    Ok(windows)
}

/// β's side of each candidate pair (α, β) whose β this rank owns and whose α
/// another rank owns, to α's owner, and the sides of this rank's pairs from
/// their β's owners, by candidate pair index. `sides`: (pair index, β's side
/// towards α), in pair order; each goes to α's owner as (index, side), in that
/// order. Along `Plan::to_alpha_owners` / `Plan::from_beta_owners`.
pub fn send_sides_to_alpha_owners(
    comm: &mut dyn Comm,
    plan: &Plan,
    sides: Vec<(usize, ContactSide)>,
) -> Result<HashMap<usize, ContactSide>, SolverError> {
    let mut out = Outbox::default();
    for item in &sides {
        out.put(plan.owner[plan.pairs[item.0].0], item);
    }
    let received = out.send::<(usize, ContactSide)>(comm, &plan.to_alpha_owners, &plan.from_beta_owners)?;
    Ok(received.into_iter().flatten().collect())
}

/// Which pairs have contact nodes, from every rank: allgather of each rank's
/// `local` (its pairs, in key order, one entry per pair); returns the
/// candidate pair indices and the grains of the wall pairs, rank by rank and
/// in each rank's order (a grain appears once per wall it touches).
pub fn gather_active_pairs(comm: &mut dyn Comm, local: &[ActivePair]) -> Result<(Vec<usize>, Vec<usize>), SolverError> {
    let mut w = Writer::default();
    local.iter().for_each(|p| p.write(&mut w));
    let (mut active, mut wall_grains) = (Vec::new(), Vec::new());
    for bytes in comm.allgather(w.into_bytes())? {
        for p in decode::<ActivePair>(&bytes) {
            match p {
                ActivePair::Candidate(k) => active.push(k),
                ActivePair::Wall(g) => wall_grains.push(g),
            }
        }
    }
    Ok((active, wall_grains))
}

/// The contact nodes of other ranks' pairs whose β this rank owns, in key
/// order. Each rank sends each of its own contact nodes (`mine`, key order)
/// whose β another rank owns to β's owner, in that order; along
/// `Plan::from_beta_owners` / `Plan::to_alpha_owners`.
pub fn share_contact_nodes(
    comm: &mut dyn Comm,
    plan: &Plan,
    mine: &[ContactNode],
) -> Result<Vec<ContactNode>, SolverError> {
    let mut out = Outbox::default();
    for c in mine {
        if let Body::Grain(b) = c.beta {
            if !plan.owns(b) {
                out.put(plan.owner[b], c);
            }
        }
    }
    let mut foreign: Vec<ContactNode> =
        out.send(comm, &plan.from_beta_owners, &plan.to_alpha_owners)?.into_iter().flatten().collect();
    foreign.sort_by_key(ContactNode::key);
    Ok(foreign)
}

/// The forces (f_n, f_t) of `foreign` (the contact nodes of other ranks'
/// pairs whose β this rank owns, key order, from `share_contact_nodes`), from
/// α's owners. Each rank sends (f_n, f_t) of each of its contact nodes
/// (`mine`, key order) whose β another rank owns to β's owner, in that order;
/// the receiver takes them in the order of `foreign`, each from its α's owner.
/// Along `Plan::from_beta_owners` / `Plan::to_alpha_owners`.
pub fn share_forces(
    comm: &mut dyn Comm,
    plan: &Plan,
    mine: &[ContactNode],
    foreign: &[ContactNode],
) -> Result<Vec<(f64, f64)>, SolverError> {
    let mut out = Outbox::default();
    for c in mine {
        if let Body::Grain(b) = c.beta {
            if !plan.owns(b) {
                out.put(plan.owner[b], &(c.f_n, c.f_t));
            }
        }
    }
    let received = out.send::<(f64, f64)>(comm, &plan.from_beta_owners, &plan.to_alpha_owners)?;
    let mut from = in_order(&plan.to_alpha_owners, received);
    Ok(foreign.iter().map(|c| next(&mut from, plan.owner[c.alpha], "α's owner sent")).collect())
}

/// β's velocity at each contact node of this rank's pairs (`mine`, key order)
/// whose β another rank owns (None for the others), from β's owners. Each rank
/// sends `v_beta[i]`, its grain β's velocity at `foreign[i]` (the contact nodes
/// of other ranks' pairs whose β it owns, key order), to α's owner, in that
/// order; the receiver takes them in the order of `mine`, each from its β's
/// owner. Along `Plan::to_alpha_owners` / `Plan::from_beta_owners`.
pub fn send_beta_velocities(
    comm: &mut dyn Comm,
    plan: &Plan,
    (foreign, v_beta): (&[ContactNode], &[Vec2]),
    mine: &[ContactNode],
) -> Result<Vec<Option<Vec2>>, SolverError> {
    let mut out = Outbox::default();
    for (c, v) in foreign.iter().zip(v_beta) {
        out.put(plan.owner[c.alpha], v);
    }
    let received = out.send::<Vec2>(comm, &plan.to_alpha_owners, &plan.from_beta_owners)?;
    let mut from = in_order(&plan.from_beta_owners, received);
    Ok(mine
        .iter()
        .map(|c| match c.beta {
            Body::Grain(b) if !plan.owns(b) => Some(next(&mut from, plan.owner[b], "β's owner sent")),
            _ => None,
        })
        .collect())
}

/// The rows of β's compliance for the pairs (α, β) whose β this rank owns and
/// whose α another rank owns, to α's owner, and those of this rank's pairs from
/// β's owners. `outgoing`: (pair, β's rows), in (β, pair) order; each goes to
/// α's owner in that order. Returns what arrived, from each of
/// `Plan::from_beta_owners` in turn, in its sender's order.
pub(crate) fn send_compliance_rows(
    comm: &mut dyn Comm,
    plan: &Plan,
    outgoing: Vec<(PairKey, BlockRows)>,
) -> Result<Vec<(PairKey, BlockRows)>, SolverError> {
    let mut out = Outbox::default();
    for item in &outgoing {
        out.put(plan.owner[item.0 .0], item);
    }
    Ok(out.send(comm, &plan.to_alpha_owners, &plan.from_beta_owners)?.into_iter().flatten().collect())
}

/// After the pairs of Gauss–Seidel phase `phase` swept: their force
/// increments (`increments`, in the phase's pair order, each pair's in unknown
/// order) to every rank of `Plan::phases[phase].0`, each the increments of the
/// pairs with a grain it holds rows of (`Plan::holders`), in that order; returns
/// those from each rank of `Plan::phases[phase].1` in turn, in its order. A phase
/// without exchanges makes no call.
pub fn share_increments(
    comm: &mut dyn Comm,
    plan: &Plan,
    phase: usize,
    increments: &[Increment],
) -> Result<Vec<Increment>, SolverError> {
    let (send_to, recv_from) = &plan.phases[phase];
    if send_to.is_empty() && recv_from.is_empty() {
        return Ok(Vec::new());
    }
    let holds = |to: usize, key: &PairKey| {
        let beta = match key.1 {
            Body::Grain(b) => plan.holders[b].contains(&to),
            Body::Wall(_) => false,
        };
        plan.holders[key.0].contains(&to) || beta
    };
    let payloads = send_to
        .iter()
        .map(|&to| {
            let mut w = Writer::default();
            increments.iter().filter(|d| holds(to, &d.0)).for_each(|d| d.write(&mut w));
            w.into_bytes()
        })
        .collect();
    Ok(comm.exchange(send_to, payloads, recv_from)?.iter().flat_map(|bytes| decode(bytes)).collect())
}

/// Each sender's items, by rank, to be taken in order.
fn in_order<T>(ranks: &[usize], received: Vec<Vec<T>>) -> HashMap<usize, std::vec::IntoIter<T>> {
    ranks.iter().copied().zip(received.into_iter().map(Vec::into_iter)).collect()
}

fn next<T>(from: &mut HashMap<usize, std::vec::IntoIter<T>>, rank: usize, what: &str) -> T {
    from.get_mut(&rank).and_then(Iterator::next).expect(what)
}
