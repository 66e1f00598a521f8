//! One grain's side of a candidate pair: what the pair's contact detection
//! needs from that grain, and so all that crosses ranks for it (the grain's
//! nodes inside its partner's window and the surface of the points there;
//! its byte layout is in `parallel::wire`, its exchange
//! `parallel::phases::send_sides_to_alpha_owners`).

use super::detect::in_plane;
use super::{Weights, CONTACT_WEIGHT};
use crate::grain::{Grain, SurfaceArc};
use crate::grid::{stencil_node, Mat2, NodeIndex, Vec2, Window, MAX_STENCIL};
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
    /// The point's index in its grain.
    pub point: usize,
    /// Centre at t_n, and moved by its velocity over the step, x + v Δt.
    pub x: Vec2,
    pub end: Vec2,
    /// Half-size ½√(J V⁰).
    pub half_size: f64,
    /// V⁰ and the in-plane F at t_n: the point's extent
    /// (`SidePoint::half_extent`).
    pub vol0: f64,
    pub f: Mat2,
    /// The boundary arc the point stands for, if it is on its grain's
    /// boundary (`SurfaceArc`).
    pub arc: Option<SurfaceArc>,
    /// The stencil's lowest common-grid node (`Stencil`) and its weights
    /// N_k(x); the first `len` entries are the stencil's.
    pub lowest: NodeIndex,
    pub weights: [f64; MAX_STENCIL],
    /// The grain's active node of each stencil entry (`u32::MAX`: no mass).
    pub active: [u32; MAX_STENCIL],
    /// ∇N_k(x) and the grain's nodal mass m_k of each stencil entry (0
    /// where it has none).
    pub grad: [Vec2; MAX_STENCIL],
    pub mass: [f64; MAX_STENCIL],
    /// Index into the side's nodes of each stencil node (`u32::MAX`: none, or
    /// a node carrying less than `CONTACT_WEIGHT` of the point).
    pub nodes: [u32; MAX_STENCIL],
    pub len: usize,
}

impl SidePoint {
    /// Half the extent along the unit vector u of the point's ellipse
    /// (`contact::half_extent`).
    pub fn half_extent(&self, u: Vec2) -> f64 {
        super::half_extent(self.vol0, &self.f, u)
    }

    /// The offset from the point's centre to its material that a surface of
    /// normal n touches (`contact::surface_offset`).
    pub fn surface_offset(&self, n: Vec2) -> Vec2 {
        super::surface_offset(self.arc.as_ref(), self.vol0, &self.f, n)
    }

    /// How far the point's surface reaches from its centre along −n: that of
    /// `surface_offset(n)`, ½√V⁰ |Fᵀn| for its ellipse.
    pub fn reach(&self, n: Vec2) -> f64 {
        -self.surface_offset(n).dot(&n)
    }

    /// The common-grid node of stencil entry k.
    pub fn node(&self, k: usize) -> NodeIndex {
        stencil_node(self.lowest, self.len, k)
    }

    /// (active node, w_k) for the material at offset r from the point's
    /// centre, carried by its affine motion (`GrainSystem::offset_weights`),
    /// over the stencil's nodes where the grain has mass, and Σ_k w_k²/m_k.
    pub fn offset_weights(&self, r: Vec2) -> (Weights, f64) {
        let own = || (0..self.len).filter(|&k| self.active[k] != u32::MAX);
        let w = |k: usize| self.offset_weight(k, r);
        let mobility = own().map(|k| w(k) * w(k) / self.mass[k]).sum();
        (Weights::new(own().map(|k| (self.active[k] as usize, w(k)))), mobility)
    }

    /// Stencil entry k's weight N_k + ∇N_k·r for the material at offset r.
    pub fn offset_weight(&self, k: usize, r: Vec2) -> f64 {
        self.weights[k] + self.grad[k].dot(&r)
    }

    /// The stencil entry of the largest weight where the grain has mass
    /// (the first of equals).
    pub fn heaviest(&self) -> usize {
        (0..self.len)
            .filter(|&k| self.active[k] != u32::MAX)
            .fold(None, |m: Option<usize>, k| match m {
                Some(best) if self.weights[best] >= self.weights[k] => m,
                _ => Some(k),
            })
            .expect("a point's stencil has a node with mass")
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ContactSide {
    pub grain: usize,
    pub center: Vec2,
    /// The grain's P-wave speed (`Grain::wave_speed`), for its contacts'
    /// recovery time (`contact::recovery_time`).
    pub wave_speed: f64,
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
            .filter(|&p| partner.meets(system.point_shape(p)))
            .filter_map(|p| {
                let (nodes, weights) = (system.point_nodes(p), system.point_weights(p));
                let stencil: [u32; MAX_STENCIL] = std::array::from_fn(|k| match nodes.get(k) {
                    Some(&a) if a != u32::MAX && weights[k] >= CONTACT_WEIGHT => index[a as usize],
                    _ => u32::MAX,
                });
                let shape = system.point_shape(p);
                stencil.iter().any(|&k| k != u32::MAX).then(|| SidePoint {
                    point: p,
                    x: pts.x[p],
                    end: pts.x[p] + pts.v[p] * dt,
                    half_size: 0.5 * (pts.vol0[p] * pts.f[p].determinant()).sqrt(),
                    vol0: pts.vol0[p],
                    f: in_plane(&pts.f[p]),
                    arc: grain.surface_arc(p).copied(),
                    lowest: shape.lowest,
                    weights: shape.n,
                    active: std::array::from_fn(|k| nodes.get(k).copied().unwrap_or(u32::MAX)),
                    grad: shape.grad,
                    mass: std::array::from_fn(|k| match nodes.get(k) {
                        Some(&a) if a != u32::MAX => system.mass[a as usize],
                        _ => 0.0,
                    }),
                    nodes: stencil,
                    len: nodes.len(),
                })
            })
            .collect();
        ContactSide { grain: system.grain_id, center: grain.center(), wave_speed: grain.wave_speed(), nodes, points }
    }
}
