//! One grain's side of a candidate pair: what the pair's contact detection
//! needs from that grain, and so all that crosses ranks for it (the grain's
//! nodes inside its partner's window and the surface of the points there;
//! its byte layout is in `parallel::wire`, its exchange
//! `parallel::phases::send_sides_to_alpha_owners`).

use super::CONTACT_WEIGHT;
use crate::grain::Grain;
use crate::grid::{NodeIndex, Vec2, Window, MAX_STENCIL};
use crate::implicit::GrainSystem;

/// An active node of the grain inside the partner's window.
#[derive(Debug, Clone, PartialEq)]
pub struct SideNode {
    /// The node's index among the grain's active nodes.
    pub active: usize,
    pub node: NodeIndex,
    pub mass: f64,
    pub mass_gradient: Vec2,
}

/// A material point with a stencil node among the side's nodes that carries
/// at least `CONTACT_WEIGHT` of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SidePoint {
    /// Centre moved by its velocity over the step, x + v Δt.
    pub end: Vec2,
    /// Half-size ½√(J V⁰).
    pub half_size: f64,
    /// Index into the side's nodes of each stencil node (`u32::MAX`: none, or
    /// a node carrying less than `CONTACT_WEIGHT` of the point); the first
    /// `len` entries are the stencil's.
    pub nodes: [u32; MAX_STENCIL],
    pub len: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ContactSide {
    pub grain: usize,
    pub center: Vec2,
    pub nodes: Vec<SideNode>,
    pub points: Vec<SidePoint>,
}

impl ContactSide {
    /// Grain `system.grain_id`'s side towards a partner with window `partner`.
    pub fn new(grain: &Grain, system: &GrainSystem, partner: &Window, dt: f64) -> ContactSide {
        let mut index = vec![u32::MAX; system.nodes.len()];
        let mut nodes = Vec::new();
        for (a, node) in system.nodes.iter().enumerate() {
            if partner.local(*node).is_some() {
                index[a] = nodes.len() as u32;
                nodes.push(SideNode {
                    active: a,
                    node: *node,
                    mass: system.mass[a],
                    mass_gradient: system.mass_gradient[a],
                });
            }
        }
        let pts = &grain.points;
        let points = (0..pts.len())
            .filter_map(|p| {
                let (nodes, weights) = (system.point_nodes(p), system.point_weights(p));
                let stencil: [u32; MAX_STENCIL] = std::array::from_fn(|k| match nodes.get(k) {
                    Some(&a) if a != u32::MAX && weights[k] >= CONTACT_WEIGHT => index[a as usize],
                    _ => u32::MAX,
                });
                stencil.iter().any(|&k| k != u32::MAX).then(|| SidePoint {
                    end: pts.x[p] + pts.v[p] * dt,
                    half_size: 0.5 * (pts.vol0[p] * pts.f[p].determinant()).sqrt(),
                    nodes: stencil,
                    len: nodes.len(),
                })
            })
            .collect();
        ContactSide { grain: system.grain_id, center: grain.center(), nodes, points }
    }
}
