//! Potential contacts with the walls: grid nodes, or material points
//! (`Detection::Point`).

use super::{
    half_extent, recovery_time, surface_offset, Body, ContactNode, PointContact, Wall, Weights, CONTACT_WEIGHT,
};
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
    /// Against a wall, a contact at each material point whose surface — the
    /// arc of the grain's outline it stands for (`SurfaceArc`), else the
    /// ellipse F maps the disk inscribed in its initial square to
    /// (`contact::half_extent`) — comes within its half-extent of the wall
    /// plane at t_{n+1} when moved by its velocity over the step
    /// (`PointContact`). The contact holds the material of that surface
    /// that faces the wall (`contact::surface_offset`), moving with the
    /// point's affine motion (`GrainSystem::offset_weights`), so the wall
    /// neither goes into the material nor holds it early, and the force acts
    /// where the material touches. Between grains, the same at each point of
    /// either grain against the other's surface, holding the two surfaces'
    /// materials that face each other (`pairs::point_contacts`).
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

/// The point contacts of grain `g` with wall `w` (`Detection::Point`), in
/// point order. The force acts on the point's material that touches the wall,
/// x_p + r: on the boundary arc it stands for (`SurfaceArc`), or on the rim
/// of its ellipse (`contact::surface_offset`), through the weights of the
/// point's affine motion there (`GrainSystem::offset_weights`): the gap it
/// holds at t_{n+1}, g_n + Δt Σ_i w_i v_i·n, is then that of the same
/// material after the step's F update, to first order in the step. Held at
/// x_p with the extent of F_n instead, the gap lagged the grain's
/// deformation by a step, and the §6.1 grain's force sat 9–24 % above the FE
/// reference at d/D = 0.02 (docs/method.md, "Why the rim").
fn point_contacts<'a>(
    (g, grain, sys): (usize, &'a Grain, &'a GrainSystem),
    (w, wall): (usize, &'a Wall),
    dt: f64,
    t_next: f64,
) -> impl Iterator<Item = ContactNode> + 'a {
    let (pts, wave_speed) = (&grain.points, grain.wave_speed());
    (0..pts.len()).filter_map(move |p| {
        let f = in_plane(&pts.f[p]);
        let half = half_extent(pts.vol0[p], &f, wall.normal);
        let r = surface_offset(grain.surface_arc(p), pts.vol0[p], &f, wall.normal);
        if wall.distance(&(pts.x[p] + pts.v[p] * dt + r), t_next) > half || shared_end(grain, p, wall.normal) {
            return None;
        }
        let alpha = sys.offset_weights(p, r);
        let heaviest = alpha.heaviest().expect("a point's stencil has a node with mass");
        Some(ContactNode {
            alpha: g,
            alpha_node: heaviest,
            beta: Body::Wall(w),
            beta_node: None,
            node: sys.nodes[heaviest],
            normal: wall.normal,
            tangent: Vec2::new(-wall.normal.y, wall.normal.x),
            reduced_mass: 1.0 / sys.mobility(&alpha),
            friction: wall.friction,
            f_n: 0.0,
            f_t: 0.0,
            point: Some(PointContact {
                grain: g,
                point: p,
                gap: wall.distance(&(pts.x[p] + r), t_next - dt),
                recovery: recovery_time(pts.vol0[p], wave_speed),
                x: pts.x[p],
                alpha,
                beta: Weights::NONE,
            }),
        })
    })
}

/// Whether point p's contact is held by the next point's instead
/// (`SurfaceArc::hands_over`).
fn shared_end(grain: &Grain, p: usize, n: Vec2) -> bool {
    let Some(arc) = grain.surface_arc(p) else { return false };
    let next = grain.surface_arc(arc.next).expect("the next point of a surface has an arc");
    let f = |q: usize| in_plane(&grain.points.f[q]);
    arc.hands_over(&f(p), next, &f(arc.next), n)
}

/// The in-plane part of a plane-strain F.
pub(crate) fn in_plane(f: &Tensor2) -> Mat2 {
    f.fixed_view::<2, 2>(0, 0).into_owned()
}

#[cfg(test)]
mod tests {
    use super::{half_extent, in_plane};
    use crate::contact::rim_offset;
    use crate::grid::Vec2;
    use crate::material::Tensor2;

    /// The ellipse's half-extent: half the side of the square at rest, the
    /// same after a rotation (a disk turned is the same disk), scaled by a
    /// stretch along n; and its rim point facing −n lies that far along −n,
    /// on the ellipse (F⁻¹ of it is on the initial disk's rim).
    #[test]
    fn a_points_ellipse() {
        let (vol0, side) = (4e-6, 2e-3);
        let up = Vec2::new(0.0, 1.0);
        assert_eq!(half_extent(vol0, &in_plane(&Tensor2::identity()), up), 0.5 * side);
        let t: f64 = 0.3;
        let rotation = Tensor2::new(t.cos(), -t.sin(), 0.0, t.sin(), t.cos(), 0.0, 0.0, 0.0, 1.0);
        assert!((half_extent(vol0, &in_plane(&rotation), up) - 0.5 * side).abs() < 1e-18);
        let squeezed = Tensor2::new(1.2, 0.0, 0.0, 0.0, 0.7, 0.0, 0.0, 0.0, 1.0);
        assert!((half_extent(vol0, &in_plane(&squeezed), up) - 0.35 * side).abs() < 1e-18);
        let f = in_plane(&Tensor2::new(1.1, 0.3, 0.0, -0.2, 0.8, 0.0, 0.0, 0.0, 1.0));
        let n = Vec2::new(0.6, 0.8);
        let r = rim_offset(vol0, &f, n);
        assert!((r.dot(&n) + half_extent(vol0, &f, n)).abs() < 1e-18);
        let on_disk = f.try_inverse().unwrap() * r;
        assert!((on_disk.norm() - 0.5 * side).abs() < 1e-15);
    }
}
