//! One grain's side of a candidate pair: what the pair's contact detection
//! needs from that grain, and so all that crosses ranks for it (the grain's
//! nodes inside its partner's window and the surface of the points there).

use super::CONTACT_WEIGHT;
use crate::grain::Grain;
use crate::grid::{NodeIndex, Vec2, Window, MAX_STENCIL};
use crate::implicit::GrainSystem;
use crate::parallel::{Reader, Writer};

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

    pub fn write(&self, w: &mut Writer) {
        w.usize(self.grain);
        w.vec2(self.center);
        w.usize(self.nodes.len());
        for n in &self.nodes {
            w.usize(n.active);
            w.i64(n.node[0]);
            w.i64(n.node[1]);
            w.f64(n.mass);
            w.vec2(n.mass_gradient);
        }
        w.usize(self.points.len());
        for p in &self.points {
            w.vec2(p.end);
            w.f64(p.half_size);
            w.usize(p.len);
            p.nodes[..p.len].iter().for_each(|&k| w.u64(k as u64));
        }
    }

    pub fn read(r: &mut Reader) -> ContactSide {
        let grain = r.usize();
        let center = r.vec2();
        let nodes = (0..r.usize())
            .map(|_| SideNode { active: r.usize(), node: [r.i64(), r.i64()], mass: r.f64(), mass_gradient: r.vec2() })
            .collect();
        let points = (0..r.usize())
            .map(|_| {
                let (end, half_size, len) = (r.vec2(), r.f64(), r.usize());
                let nodes = std::array::from_fn(|k| if k < len { r.u64() as u32 } else { u32::MAX });
                SidePoint { end, half_size, nodes, len }
            })
            .collect();
        ContactSide { grain, center, nodes, points }
    }
}
