//! Potential contacts with the walls: grid nodes, or material points
//! (`Detection::Point`).

use super::{Body, ContactNode, PointContact, Wall, Weights, CONTACT_WEIGHT};
use crate::grain::Grain;
use crate::grid::{Grid, Mat2, Vec2};
use crate::implicit::GrainSystem;
use crate::material::Tensor2;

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
    /// Against a wall, a contact at each material point whose surface — its
    /// centre less its half-extent along the normal, ½√V⁰ (|(Fᵀn)_x| + |(Fᵀn)_y|),
    /// that of the parallelogram F maps its initial square to — comes within
    /// that half-extent of the wall plane at t_{n+1} when moved by its velocity
    /// over the step (`PointContact`): the condition holds the point's own
    /// gap, so the wall neither goes into the material nor holds it early,
    /// and the force acts where the material touches. Between grains, the
    /// same at each point of either grain against the other's surface
    /// (`pairs::point_contacts`), the other grain weighing at the point with
    /// its nodes there (`PointContact`).
    Point,
}

/// Every potential contact of grain `g` with the walls, in wall, then node
/// (or point) order.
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
            Detection::Point => {
                contacts.extend(point_contacts((g, grain, sys), (w, wall), dt, t_next));
                continue;
            }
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
                point: None,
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

/// The point contacts of grain `g` with wall `w` (`Detection::Point`), in point order.
fn point_contacts<'a>(
    (g, grain, sys): (usize, &'a Grain, &'a GrainSystem),
    (w, wall): (usize, &'a Wall),
    dt: f64,
    t_next: f64,
) -> impl Iterator<Item = ContactNode> + 'a {
    let pts = &grain.points;
    (0..pts.len()).filter_map(move |p| {
        let half = half_extent(pts.vol0[p], &in_plane(&pts.f[p]), wall.normal);
        if wall.distance(&(pts.x[p] + pts.v[p] * dt), t_next) - half > half {
            return None;
        }
        let alpha = Weights::new(sys.point_stencil(p));
        let heaviest = alpha.heaviest().expect("a point's stencil has a node with mass");
        Some(ContactNode {
            alpha: g,
            alpha_node: heaviest,
            beta: Body::Wall(w),
            beta_node: None,
            node: sys.nodes[heaviest],
            normal: wall.normal,
            tangent: Vec2::new(-wall.normal.y, wall.normal.x),
            reduced_mass: sys.point_contact_mass(p),
            friction: wall.friction,
            f_n: 0.0,
            f_t: 0.0,
            point: Some(PointContact {
                grain: g,
                point: p,
                gap: wall.distance(&pts.x[p], t_next - dt) - half,
                x: pts.x[p],
                alpha,
                beta: Weights::NONE,
            }),
        })
    })
}

/// Half the extent along the unit vector n of the parallelogram F maps a
/// point's initial square of area V⁰ to: ½√V⁰ (|(Fᵀn)_x| + |(Fᵀn)_y|), with
/// F its in-plane part.
fn half_extent(vol0: f64, f: &Mat2, n: Vec2) -> f64 {
    let (x, y) = (f[(0, 0)] * n.x + f[(1, 0)] * n.y, f[(0, 1)] * n.x + f[(1, 1)] * n.y);
    0.5 * vol0.sqrt() * (x.abs() + y.abs())
}

/// The in-plane part of a plane-strain F.
pub(crate) fn in_plane(f: &Tensor2) -> Mat2 {
    f.fixed_view::<2, 2>(0, 0).into_owned()
}

#[cfg(test)]
mod tests {
    use super::{half_extent, in_plane};
    use crate::grid::Vec2;
    use crate::material::Tensor2;

    /// The parallelogram's half-extent: half the side of the square at rest;
    /// a rotation by θ shows its corner, ½ s (|cos θ| + |sin θ|); a stretch
    /// along n scales it; a shear along the wall does not change it.
    #[test]
    fn half_extent_of_a_deformed_square() {
        let (vol0, side) = (4e-6, 2e-3);
        let up = Vec2::new(0.0, 1.0);
        assert_eq!(half_extent(vol0, &in_plane(&Tensor2::identity()), up), 0.5 * side);
        let t: f64 = 0.3;
        let rotation = Tensor2::new(t.cos(), -t.sin(), 0.0, t.sin(), t.cos(), 0.0, 0.0, 0.0, 1.0);
        let rotated = half_extent(vol0, &in_plane(&rotation), up);
        assert!((rotated - 0.5 * side * (t.cos() + t.sin())).abs() < 1e-18);
        let squeezed = Tensor2::new(1.2, 0.0, 0.0, 0.0, 0.7, 0.0, 0.0, 0.0, 1.0);
        assert!((half_extent(vol0, &in_plane(&squeezed), up) - 0.35 * side).abs() < 1e-18);
        let sheared = Tensor2::new(1.0, 0.4, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(half_extent(vol0, &in_plane(&sheared), up), 0.5 * side);
    }
}
