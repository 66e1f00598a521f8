//! Contact Dynamics on the common grid (paper §2, eqs. 6–7, Fig. 2): potential
//! contact nodes, the local law intersected with the Signorini and Coulomb
//! graphs, and the walls (rigid bodies of infinite mass).

pub mod delassus;
mod detect;
mod law;
mod pairs;
mod side;
mod wall;

pub use detect::{wall_contacts, Detection};
pub use law::project;
pub use pairs::{pair_contacts, ContactNormal};
pub use side::ContactSide;
pub(crate) use side::{SideNode, SidePoint};
pub use wall::Wall;

use crate::grain::{Grain, SurfaceArc};
use crate::grid::{Grid, Mat2, NodeIndex, Vec2, MAX_STENCIL};

/// With `Detection::Gap`, a material point that reaches its partner makes
/// contact nodes only of the nodes of its stencil that carry at least this
/// share N_i(x_p) of it. A point a hair beyond a grid line weighs on the far
/// row of nodes with a sliver (0.1–0.3 % of a full node's mass on the §6.1
/// grain once it is pressed onto a wall that lies on a grid line): holding
/// the point there takes forces of thousands of N/m on nearly massless nodes,
/// and the coupled iteration cycles between active sets from Δt ≈ 25 µs on.
/// The nearer row, which carries the point, stays a contact node (against a
/// wall, the nodes less than the point's half-size behind its centre count as
/// on its wall side). 2 % lies well above those slivers and below the smallest
/// weight of a point at its initial place with 2 points per cell (1/16; with
/// more points per cell a point near a cell's edge may drop a far corner,
/// which its neighbours still hold). Measured: the §6.1 force stays within
/// 3.2 % of the classical solution at h = D/10 and D/20, and that grain steps
/// at Δt = 100 µs without a retry (`benchmarks/time_step.py`).
pub const CONTACT_WEIGHT: f64 = 0.02;

/// A material point's surface with `Detection::Point`: the ellipse F maps
/// the disk inscribed in its initial square (diameter √V⁰) to, with F its
/// in-plane part at t_n. Its half-extent along the unit vector n is
/// ½√V⁰ |Fᵀn|. A disk, not the square: a rotated square shows its corners
/// (½√V⁰ (|cos θ| + |sin θ|) along an edge's normal at θ), so the extent
/// would turn with the material, and a grain's rigid turn, which costs it no
/// energy, would change its points' gaps; the ellipse's extent depends on the
/// stretch F Fᵀ alone.
pub fn half_extent(vol0: f64, f: &Mat2, n: Vec2) -> f64 {
    0.5 * vol0.sqrt() * (f.transpose() * n).norm()
}

/// The offset from a point's centre to the material on the rim of its
/// ellipse (`half_extent`) that lies furthest along −n, where a surface of
/// normal n touches it: F X for X = −½√V⁰ Fᵀn / |Fᵀn| on the initial disk's
/// rim, so n · offset = −`half_extent`.
pub fn rim_offset(vol0: f64, f: &Mat2, n: Vec2) -> Vec2 {
    let ftn = f.transpose() * n;
    -(f * ftn) * (0.5 * vol0.sqrt() / ftn.norm())
}

/// The offset from a point's centre to its material that a surface of
/// normal n touches: on its boundary arc if it has one
/// (`SurfaceArc::lowest`), else on its ellipse's rim (`rim_offset`); `f` is
/// its in-plane F at t_n.
pub fn surface_offset(arc: Option<&SurfaceArc>, vol0: f64, f: &Mat2, n: Vec2) -> Vec2 {
    match arc {
        Some(arc) => arc.offset(f, arc.lowest(f, n)),
        None => rim_offset(vol0, f, n),
    }
}

/// The time an elastic wave takes to cross a material point of reference
/// volume V⁰ in a grain of P-wave speed c (`Grain::wave_speed`): √V⁰/c, the
/// shortest over which a point contact recovers a penetration g. Pushed out
/// faster, in Δt, the point's material (mass ~ ρV⁰) would leave at −g/Δt
/// with a kinetic energy ρV⁰g²/(2Δt²), more than the elastic energy ~M_p g²/2
/// a penetration of the point stores once Δt < √V⁰/c; and since a gap
/// measured from the points' ellipses jumps by a fraction of a point when the
/// points facing each other change (`pairs::point_contacts`), a step that
/// small keeps injecting energy: at Δt = 0.1 µs the 30 grains of
/// `examples/compaction/small.toml` with point contacts carried 3–4 times the
/// kinetic energy of their 1 µs run by 0.6 ms (0.73 against 0.24 J/m with
/// quadratic B-splines) and a point left at 0.64 cells a step by 1.26 ms. With
/// Δt ≥ √V⁰/c nothing changes.
pub fn recovery_time(vol0: f64, wave_speed: f64) -> f64 {
    vol0.sqrt() / wave_speed
}

/// The body on the β side of a contact (α is always a grain).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    Grain(usize),
    Wall(usize),
}

/// A potential contact of the pair (α, β): at a node of the common grid, or
/// at a material point of α (`point`).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactNode {
    /// Grain α and its active node at this common-grid node.
    pub alpha: usize,
    pub alpha_node: usize,
    /// Body β (and its active node when β is a grain).
    pub beta: Body,
    pub beta_node: Option<usize>,
    pub node: NodeIndex,
    /// Unit normal from β to α and the tangent t = (−n_y, n_x).
    pub normal: Vec2,
    pub tangent: Vec2,
    /// m* = m^α m^β / (m^α + m^β); m^α for a wall (eqs. 6–7).
    pub reduced_mass: f64,
    /// Friction coefficient μ_f of the pair.
    pub friction: f64,
    /// Normal and tangential force on α (N per unit thickness).
    pub f_n: f64,
    pub f_t: f64,
    /// With `Detection::Point`, the material point whose surface this contact
    /// holds; `node` and `alpha_node` (and `beta_node` for a grain β) are then
    /// the heaviest nodes of the point's own grain and of each grain at it.
    pub point: Option<PointContact>,
}

/// A contact held at a material point p (`Detection::Point`), of α or, between
/// grains, of β: its force acts on each grain's nodes through that grain's
/// weights at p, f_i = w_i f on α and −w_j f on β, and its velocity is the
/// difference of the velocities the two grains have at p, Σ_i w_i v_i, so
/// the Signorini condition is on p's own gap at t_{n+1}, g + Δt v_n ≥ 0
/// (`ContactNode::velocity_shift`), which recovers a penetration (g < 0) no
/// faster than over the contact's `recovery` time. p's own grain weighs with its shape
/// functions N_i(x_p) over its active nodes; the other grain with the same
/// N_i renormalised over the nodes where it has mass; a wall has none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointContact {
    /// The grain whose material point p is (α for a wall contact).
    pub grain: usize,
    pub point: usize,
    /// Gap of p's surface to β along the normal at t_n (m; < 0: p is in β).
    pub gap: f64,
    /// The shortest time over which a penetration is recovered (s,
    /// `recovery_time`).
    pub recovery: f64,
    /// p's position at t_n (m): the contact's site in the outputs.
    pub x: Vec2,
    /// α's nodes and their weights where the contact acts (the rim it
    /// holds, `detect::point_contacts`, `pairs::point_contacts`).
    pub alpha: Weights,
    /// β's nodes and their weights there (empty for a wall).
    pub beta: Weights,
}

/// One grain's active nodes at a point contact and their weights w_i, in
/// the order of the point's stencil.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    len: usize,
    node: [u32; MAX_STENCIL],
    w: [f64; MAX_STENCIL],
}

impl Weights {
    /// No node (a wall's side).
    pub const NONE: Weights = Weights { len: 0, node: [u32::MAX; MAX_STENCIL], w: [0.0; MAX_STENCIL] };

    /// (active node, weight) pairs, at most `MAX_STENCIL`, in order.
    pub fn new(entries: impl IntoIterator<Item = (usize, f64)>) -> Weights {
        let mut weights = Weights::NONE;
        for (a, w) in entries {
            weights.node[weights.len] = a as u32;
            weights.w[weights.len] = w;
            weights.len += 1;
        }
        weights
    }

    /// (active node, weight), in order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.node[..self.len].iter().zip(&self.w[..self.len]).map(|(&a, &w)| (a as usize, w))
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The node of the largest weight (the first of equals), if any.
    pub fn heaviest(&self) -> Option<usize> {
        self.iter()
            .fold(None, |m: Option<(usize, f64)>, (a, w)| match m {
                Some((_, best)) if best >= w => m,
                _ => Some((a, w)),
            })
            .map(|(a, _)| a)
    }
}

/// Where a contact acts: a common-grid node, or a material point of a grain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Site {
    Node(NodeIndex),
    Point { grain: usize, point: usize },
}

impl ContactNode {
    /// Contact force on α: f_n n + f_t t (β receives the opposite).
    pub fn force(&self) -> Vec2 {
        self.normal * self.f_n + self.tangent * self.f_t
    }

    /// Key under which the force is warm-started in the next step.
    pub fn key(&self) -> (usize, Body, Site) {
        let site = self.point.map_or(Site::Node(self.node), |p| Site::Point { grain: p.grain, point: p.point });
        (self.alpha, self.beta, site)
    }

    /// What the contact conditions add to the relative normal velocity: g/Δt
    /// at a point contact, whose condition g + Δt v_n ≥ 0 is the velocity
    /// Signorini condition on v_n + g/Δt; none at a node contact. A
    /// penetration, g < 0, is recovered over no less than the contact's
    /// recovery time T (`recovery_time`): g/max(Δt, T).
    pub fn velocity_shift(&self, dt: f64) -> f64 {
        self.point.map_or(0.0, |p| if p.gap < 0.0 { p.gap / dt.max(p.recovery) } else { p.gap / dt })
    }

    /// Unknowns of the contact problem at this node: f_n, and f_t with friction.
    pub fn dofs(&self) -> usize {
        1 + usize::from(self.friction > 0.0)
    }

    /// Where the outputs place the contact (m), given its grain α: its
    /// common-grid node; held at a material point, that point, against a wall
    /// where it is now (the point is α's, on α's rank), between grains where it
    /// was at the start of the step (`PointContact::x`), since the point may be
    /// β's, which another rank moves.
    pub fn position(&self, alpha: &Grain, grid: &Grid) -> Vec2 {
        match (&self.point, self.beta) {
            (Some(p), Body::Wall(_)) => alpha.points.x[p.point],
            (Some(p), Body::Grain(_)) => p.x,
            (None, _) => grid.node_position(self.node),
        }
    }
}

/// A contact of α = 0 at node 17 with every field set, for the record and
/// message tests.
#[cfg(test)]
pub(crate) fn sample_contact(beta: Body, beta_node: Option<usize>) -> ContactNode {
    ContactNode {
        alpha: 0,
        alpha_node: 17,
        beta,
        beta_node,
        node: [-3, 40],
        normal: Vec2::new(0.6, -0.8),
        tangent: Vec2::new(0.8, 0.6),
        reduced_mass: 1.5e-3,
        friction: 0.3,
        f_n: 12.25,
        f_t: -0.125,
        point: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Lame, Material, NeoHookean};

    /// A node contact is placed at its node; a wall's point contact at α's
    /// point now; a pair's point contact at the point's start-of-step position.
    #[test]
    fn the_reported_position_of_a_contact() {
        let grid = Grid::new(Vec2::new(0.5, -0.25), 1e-3);
        let material = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let mut alpha = Grain::disk(Vec2::zeros(), 0.01, 1e-3, 2, 990.0, Vec2::zeros(), material);
        alpha.points.x[7] = Vec2::new(2.0, 3.0);
        let start = Vec2::new(-1.0, 4.0);
        let point = |grain| PointContact {
            grain,
            point: 7,
            gap: 0.0,
            recovery: 0.0,
            x: start,
            alpha: Weights::NONE,
            beta: Weights::NONE,
        };
        let at_node = sample_contact(Body::Wall(0), None);
        assert_eq!(at_node.position(&alpha, &grid), Vec2::new(0.5 - 3e-3, -0.25 + 40e-3));
        let on_wall = ContactNode { point: Some(point(0)), ..sample_contact(Body::Wall(0), None) };
        assert_eq!(on_wall.position(&alpha, &grid), Vec2::new(2.0, 3.0));
        let of_beta = ContactNode { point: Some(point(1)), ..sample_contact(Body::Grain(1), Some(9)) };
        assert_eq!(of_beta.position(&alpha, &grid), start);
    }

    /// The velocity shift of a point contact: the gap closed in the step
    /// (g/Δt) when open, a penetration recovered over max(Δt, T), with T the
    /// wave's crossing of the point: for the tests' λ = 3 MPa, μ = 1.5 MPa,
    /// ρ = 990 kg/m³ grain (c = √(6 MPa/ρ) = 77.8 m/s) with points of
    /// 0.5 mm, T = 6.4 µs.
    #[test]
    fn a_penetration_is_recovered_no_faster_than_a_wave_crosses_the_point() {
        let material = Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }));
        let grain = Grain::disk(Vec2::zeros(), 0.01, 1e-3, 2, 990.0, Vec2::zeros(), material);
        let c = grain.wave_speed();
        assert!((c / (6e6f64 / 990.0).sqrt() - 1.0).abs() < 1e-12, "wave speed {c}");
        let t = recovery_time(grain.points.vol0[0], c);
        assert!((t / (0.5e-3 / c) - 1.0).abs() < 1e-12, "recovery time {t:e}");
        let contact = |gap| ContactNode {
            point: Some(PointContact {
                grain: 0,
                point: 0,
                gap,
                recovery: t,
                x: Vec2::zeros(),
                alpha: Weights::NONE,
                beta: Weights::NONE,
            }),
            ..sample_contact(Body::Wall(0), None)
        };
        let (open, penetrated) = (contact(2e-6), contact(-2e-6));
        for dt in [1e-7, 1e-6, 1e-5] {
            assert_eq!(open.velocity_shift(dt), 2e-6 / dt);
            assert_eq!(penetrated.velocity_shift(dt), -2e-6 / dt.max(t));
        }
        assert_eq!(sample_contact(Body::Wall(0), None).velocity_shift(1e-7), 0.0);
    }
}
