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

use crate::grid::{NodeIndex, Vec2};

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
    /// With `Detection::Point`, the material point of α whose surface this
    /// contact holds; `node` is then the point's heaviest stencil node.
    pub point: Option<PointContact>,
}

/// A contact held at a material point p of α (`Detection::Point`): its force
/// acts on α's nodes through p's stencil, f_i = N_i(x_p) f, and its velocity
/// is the one p moves with, v = Σ_i N_i(x_p) v_i, so the Signorini condition
/// is on p's own gap at t_{n+1}, g + Δt v_n ≥ 0 (`ContactNode::velocity_shift`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointContact {
    pub point: usize,
    /// Gap of p's surface to β along the normal at t_n (m; < 0: p is in β).
    pub gap: f64,
}

/// Where a contact acts: a common-grid node, or a material point of α.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Site {
    Node(NodeIndex),
    Point(usize),
}

impl ContactNode {
    /// Contact force on α: f_n n + f_t t (β receives the opposite).
    pub fn force(&self) -> Vec2 {
        self.normal * self.f_n + self.tangent * self.f_t
    }

    /// Key under which the force is warm-started in the next step.
    pub fn key(&self) -> (usize, Body, Site) {
        let site = self.point.map_or(Site::Node(self.node), |p| Site::Point(p.point));
        (self.alpha, self.beta, site)
    }

    /// What the contact conditions add to the relative normal velocity: g/Δt
    /// at a point contact, whose condition g + Δt v_n ≥ 0 is the velocity
    /// Signorini condition on v_n + g/Δt; none at a node contact.
    pub fn velocity_shift(&self, dt: f64) -> f64 {
        self.point.map_or(0.0, |p| p.gap / dt)
    }

    /// Unknowns of the contact problem at this node: f_n, and f_t with friction.
    pub fn dofs(&self) -> usize {
        1 + usize::from(self.friction > 0.0)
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
