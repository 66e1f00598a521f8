//! Potential contact nodes between grains (paper §2, Fig. 1): nodes of the
//! common grid where two grains both have mass, found pair by pair, so a node
//! shared by three grains is a contact node of each of the three pairs.
//!
//! Normals come from the nodal mass gradients ∇m_i = Σ_p m_p ∇N_i(x_p)
//! (Bardenhagen et al. 2000). ∇N_i(x_p) points from the point towards the
//! node, so ∇m^α points out of α and ∇m^β out of β: −∇m^α and ∇m^β both
//! point from β to α, and their difference d_i = ∇m^β_i − ∇m^α_i uses both
//! surfaces; swapping α and β flips it exactly, so a pair's forces are
//! action–reaction whatever its order. `ContactNormal` says where d is
//! normalised: at each node (the paper's n_i), or summed over the pair's
//! shared nodes (one normal per pair of grains). Other choices in the
//! literature: one grain's gradient alone (biased towards that grain, poor
//! where its mass is a sliver), the larger of the two, or the line between
//! the grain centres (exact only for rigid disks).

use rayon::prelude::*;

use super::{Body, ContactNode, Detection};
use crate::grain::Grain;
use crate::grid::Vec2;
use crate::implicit::GrainSystem;

/// Where the contact normal of a pair of grains is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactNormal {
    /// Each potential contact node its own n_i = d_i/‖d_i‖ (paper §2). At
    /// the rim of a contact patch d_i tilts towards the patch's edge, so a
    /// sliding contact ploughs into its own rim: a block sliding on a block
    /// decelerates at 1.21 μg instead of μg (tests/friction.rs).
    Node,
    /// One normal per pair, n = Σ_i d_i / ‖Σ_i d_i‖ over the pair's shared
    /// nodes: the rim tilts cancel, as for the flat or gently curved face
    /// between two convex grains. A pair touching at two separate places
    /// (non-convex grains) would need `Node`.
    Pair,
}

/// Every grain–grain potential contact node, in (α, β, node) order, α < β.
/// `friction(α, β)` is the Coulomb coefficient of the pair.
pub fn detect_grain_contacts(
    grains: &[Grain],
    systems: &[GrainSystem],
    (detection, normal): (Detection, ContactNormal),
    dt: f64,
    friction: &(dyn Fn(usize, usize) -> f64 + Sync),
) -> Vec<ContactNode> {
    candidate_pairs(systems)
        .into_par_iter()
        .flat_map_iter(|(a, b)| pair_contacts(grains, systems, (a, b), (detection, normal), dt, friction(a, b)))
        .collect()
}

/// Pairs (α, β), α < β, whose windows overlap (sort and sweep along x), sorted.
fn candidate_pairs(systems: &[GrainSystem]) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> = (0..systems.len()).filter(|&g| !systems[g].window.is_empty()).collect();
    order.sort_by_key(|&g| (systems[g].window.lower[0], g));
    let mut pairs = Vec::new();
    for (k, &a) in order.iter().enumerate() {
        let wa = systems[a].window;
        let a_end = wa.lower[0] + wa.shape[0] as i64;
        for &b in &order[k + 1..] {
            let wb = systems[b].window;
            if wb.lower[0] >= a_end {
                break;
            }
            let overlap_y =
                wa.lower[1] < wb.lower[1] + wb.shape[1] as i64 && wb.lower[1] < wa.lower[1] + wa.shape[1] as i64;
            if overlap_y {
                pairs.push((a.min(b), a.max(b)));
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// The potential contact nodes of one pair.
fn pair_contacts(
    grains: &[Grain],
    systems: &[GrainSystem],
    (a, b): (usize, usize),
    (detection, normal): (Detection, ContactNormal),
    dt: f64,
    friction: f64,
) -> Vec<ContactNode> {
    let (sa, sb) = (&systems[a], &systems[b]);
    let shared: Vec<(usize, usize)> =
        sa.nodes.iter().enumerate().filter_map(|(ia, node)| sb.active_node(*node).map(|ib| (ia, ib))).collect();
    if shared.is_empty() {
        return Vec::new();
    }
    // Where the gradients cancel (a node, or a whole pair, equally deep in
    // both grains: only a gross overlap) the centre line stands in.
    let centre_line = (grains[a].center() - grains[b].center()).normalize();
    let unit = |d: Vec2, size: f64| if d.norm() > 1e-12 * size { d.normalize() } else { centre_line };
    let d: Vec<Vec2> = shared.iter().map(|&(ia, ib)| sb.mass_gradient[ib] - sa.mass_gradient[ia]).collect();
    let size = |&(ia, ib): &(usize, usize)| sa.mass_gradient[ia].norm() + sb.mass_gradient[ib].norm();
    let normals: Vec<Vec2> = match normal {
        ContactNormal::Node => d.iter().zip(&shared).map(|(d, pair)| unit(*d, size(pair))).collect(),
        ContactNormal::Pair => {
            let n = unit(d.iter().sum(), shared.iter().map(size).sum());
            vec![n; shared.len()]
        }
    };
    let keep = match detection {
        Detection::Node => vec![true; shared.len()],
        Detection::Gap => overlapping(grains, systems, (a, b), &shared, &normals, dt),
    };
    shared
        .iter()
        .zip(&normals)
        .zip(keep)
        .filter(|(_, keep)| *keep)
        .map(|((&(ia, ib), &n), _)| {
            let (ma, mb) = (sa.mass[ia], sb.mass[ib]);
            ContactNode {
                alpha: a,
                alpha_node: ia,
                beta: Body::Grain(b),
                beta_node: Some(ib),
                node: sa.nodes[ia],
                normal: n,
                tangent: Vec2::new(-n.y, n.x),
                reduced_mass: ma * mb / (ma + mb),
                friction,
                f_n: 0.0,
                f_t: 0.0,
            }
        })
        .collect()
}

/// `Detection::Gap` for a pair: a shared node is kept when, along its normal,
/// the surface of α's points near it (those whose stencil holds it; centre
/// moved by its velocity over the step, less its half-size ½√(J V⁰)) reaches
/// the surface of β's points near it.
fn overlapping(
    grains: &[Grain],
    systems: &[GrainSystem],
    (a, b): (usize, usize),
    shared: &[(usize, usize)],
    normals: &[Vec2],
    dt: f64,
) -> Vec<bool> {
    // Lowest α surface and highest β surface along n, per shared node.
    let mut alpha_surface = vec![f64::INFINITY; shared.len()];
    let mut beta_surface = vec![f64::NEG_INFINITY; shared.len()];
    for (side, g) in [(0, a), (1, b)] {
        let sys = &systems[g];
        let mut slot = vec![u32::MAX; sys.nodes.len()];
        for (k, pair) in shared.iter().enumerate() {
            slot[if side == 0 { pair.0 } else { pair.1 }] = k as u32;
        }
        let pts = &grains[g].points;
        for p in 0..pts.len() {
            let half_size = 0.5 * (pts.vol0[p] * pts.f[p].determinant()).sqrt();
            let x = pts.x[p] + pts.v[p] * dt;
            for &node in sys.point_nodes(p).iter().filter(|&&n| n != u32::MAX) {
                let k = slot[node as usize];
                if k == u32::MAX {
                    continue;
                }
                let k = k as usize;
                let along = x.dot(&normals[k]);
                if side == 0 {
                    alpha_surface[k] = alpha_surface[k].min(along - half_size);
                } else {
                    beta_surface[k] = beta_surface[k].max(along + half_size);
                }
            }
        }
    }
    alpha_surface.iter().zip(&beta_surface).map(|(lo, hi)| lo - hi <= 0.0).collect()
}
