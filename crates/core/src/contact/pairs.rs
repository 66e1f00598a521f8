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

use rustc_hash::FxHashMap;

use super::{Body, ContactNode, ContactSide, Detection};
use crate::grid::Vec2;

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

/// The potential contact nodes of the pair (α, β) = (`sa.grain`, `sb.grain`),
/// α < β, in α's node order; `friction` is the pair's Coulomb coefficient.
pub fn pair_contacts(
    sa: &ContactSide,
    sb: &ContactSide,
    (detection, normal): (Detection, ContactNormal),
    friction: f64,
) -> Vec<ContactNode> {
    let in_b: FxHashMap<_, usize> = sb.nodes.iter().enumerate().map(|(k, n)| (n.node, k)).collect();
    let shared: Vec<(usize, usize)> =
        sa.nodes.iter().enumerate().filter_map(|(ia, n)| in_b.get(&n.node).map(|&ib| (ia, ib))).collect();
    if shared.is_empty() {
        return Vec::new();
    }
    // Where the gradients cancel (a node, or a whole pair, equally deep in
    // both grains: only a gross overlap) the centre line stands in.
    let centre_line = (sa.center - sb.center).normalize();
    let unit = |d: Vec2, size: f64| if d.norm() > 1e-12 * size { d.normalize() } else { centre_line };
    let (ga, gb) = (|ia: usize| sa.nodes[ia].mass_gradient, |ib: usize| sb.nodes[ib].mass_gradient);
    let d: Vec<Vec2> = shared.iter().map(|&(ia, ib)| gb(ib) - ga(ia)).collect();
    let size = |&(ia, ib): &(usize, usize)| ga(ia).norm() + gb(ib).norm();
    let normals: Vec<Vec2> = match normal {
        ContactNormal::Node => d.iter().zip(&shared).map(|(d, pair)| unit(*d, size(pair))).collect(),
        ContactNormal::Pair => {
            let n = unit(d.iter().sum(), shared.iter().map(size).sum());
            vec![n; shared.len()]
        }
    };
    let keep = match detection {
        Detection::Node => vec![true; shared.len()],
        Detection::Gap | Detection::Point => overlapping((sa, sb), &shared, &normals),
    };
    shared
        .iter()
        .zip(&normals)
        .zip(keep)
        .filter(|(_, keep)| *keep)
        .map(|((&(ia, ib), &n), _)| {
            let (na, nb) = (&sa.nodes[ia], &sb.nodes[ib]);
            ContactNode {
                alpha: sa.grain,
                alpha_node: na.active,
                beta: Body::Grain(sb.grain),
                beta_node: Some(nb.active),
                node: na.node,
                normal: n,
                tangent: Vec2::new(-n.y, n.x),
                reduced_mass: na.mass * nb.mass / (na.mass + nb.mass),
                friction,
                f_n: 0.0,
                f_t: 0.0,
                point: None,
            }
        })
        .collect()
}

/// `Detection::Gap` for a pair: a shared node is kept when, along its normal,
/// the surface of α's points near it (those whose stencil holds it; centre
/// moved by its velocity over the step, less its half-size ½√(J V⁰)) reaches
/// the surface of β's points near it.
fn overlapping((sa, sb): (&ContactSide, &ContactSide), shared: &[(usize, usize)], normals: &[Vec2]) -> Vec<bool> {
    // Lowest α surface and highest β surface along n, per shared node.
    let mut alpha_surface = vec![f64::INFINITY; shared.len()];
    let mut beta_surface = vec![f64::NEG_INFINITY; shared.len()];
    for (side, s) in [(0, sa), (1, sb)] {
        let mut slot = vec![u32::MAX; s.nodes.len()];
        for (k, pair) in shared.iter().enumerate() {
            slot[if side == 0 { pair.0 } else { pair.1 }] = k as u32;
        }
        for p in &s.points {
            for &node in p.nodes.iter().filter(|&&n| n != u32::MAX) {
                let k = slot[node as usize];
                if k == u32::MAX {
                    continue;
                }
                let k = k as usize;
                let along = p.end.dot(&normals[k]);
                if side == 0 {
                    alpha_surface[k] = alpha_surface[k].min(along - p.half_size);
                } else {
                    beta_surface[k] = beta_surface[k].max(along + p.half_size);
                }
            }
        }
    }
    alpha_surface.iter().zip(&beta_surface).map(|(lo, hi)| lo - hi <= 0.0).collect()
}
