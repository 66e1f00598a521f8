//! Potential contact nodes.

use super::{Body, ContactNode, Wall, CONTACT_WEIGHT};
use crate::grain::Grain;
use crate::grid::{Grid, Vec2};
use crate::implicit::GrainSystem;

/// Which grid nodes are potential contact nodes: of a grain with a wall, or
/// of two grains among the nodes where both have mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detection {
    /// The paper's rule: a node where the grain has mass and that lies on or
    /// beyond the wall plane at t_{n+1}. A grain's nodal mass reaches one
    /// cell beyond its outermost material points, so contact acts up to one
    /// cell before the material touches, over every node of that row at
    /// once (paper §2, end). For two grains: every node where both have
    /// mass, which reaches up to two cells before they touch.
    Node,
    /// A node carrying a material point whose surface — its centre moved by
    /// its velocity over the step, less its half-size ½√(J V⁰) — reaches the
    /// wall plane at t_{n+1}, among that point's nodes on the wall side of its
    /// inner surface (less than its half-size behind its centre; the nodes
    /// further behind are inside the grain) that carry at least
    /// `CONTACT_WEIGHT` of it. Contact then starts when the material touches,
    /// and the contact patch grows with the indentation.
    Gap,
}

/// Every potential contact of grain `g` with the walls, in wall, node order.
pub fn wall_contacts(
    (g, grain, sys): (usize, &Grain, &GrainSystem),
    walls: &[Wall],
    grid: &Grid,
    detection: Detection,
    dt: f64,
    t_next: f64,
) -> Vec<ContactNode> {
    let mut contacts = Vec::new();
    for (w, wall) in walls.iter().enumerate() {
        let flags = match detection {
            Detection::Node => {
                sys.nodes.iter().map(|node| wall.distance(&grid.node_position(*node), t_next) <= 0.0).collect()
            }
            Detection::Gap => touched_nodes(grain, sys, grid, wall, dt, t_next),
        };
        for (a, node) in sys.nodes.iter().enumerate().filter(|(a, _)| flags[*a]) {
            contacts.push(ContactNode {
                alpha: g,
                alpha_node: a,
                beta: Body::Wall(w),
                beta_node: None,
                node: *node,
                normal: wall.normal,
                tangent: Vec2::new(-wall.normal.y, wall.normal.x),
                reduced_mass: sys.mass[a],
                friction: wall.friction,
                f_n: 0.0,
                f_t: 0.0,
            });
        }
    }
    contacts
}

/// Active nodes carrying a material point that reaches the wall (`Detection::Gap`).
fn touched_nodes(grain: &Grain, sys: &GrainSystem, grid: &Grid, wall: &Wall, dt: f64, t_next: f64) -> Vec<bool> {
    let pts = &grain.points;
    let mut flags = vec![false; sys.nodes.len()];
    for p in 0..pts.len() {
        let half_size = 0.5 * (pts.vol0[p] * pts.f[p].determinant()).sqrt();
        if wall.distance(&(pts.x[p] + pts.v[p] * dt), t_next) - half_size <= 0.0 {
            for (&a, &n) in sys.point_nodes(p).iter().zip(sys.point_weights(p)).filter(|(&a, _)| a != u32::MAX) {
                let towards_wall =
                    (grid.node_position(sys.nodes[a as usize]) - pts.x[p]).dot(&wall.normal) <= half_size;
                flags[a as usize] |= towards_wall && n >= CONTACT_WEIGHT;
            }
        }
    }
    flags
}
