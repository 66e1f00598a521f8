//! Contact Dynamics on the common grid (paper §2, eqs. 6–7, Fig. 2): potential
//! contact nodes, the local law intersected with the Signorini and Coulomb
//! graphs, and the walls (rigid bodies of infinite mass).

pub mod delassus;
mod detect;
mod law;
mod pairs;
mod wall;

pub use detect::{detect_wall_contacts, Detection};
pub use law::project;
pub use pairs::{detect_grain_contacts, ContactNormal};
pub use wall::Wall;

use crate::grid::{NodeIndex, Vec2};

/// The body on the β side of a contact (α is always a grain).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    Grain(usize),
    Wall(usize),
}

/// A potential contact node of the pair (α, β) on the common grid.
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
}

impl ContactNode {
    /// Contact force on α: f_n n + f_t t (β receives the opposite).
    pub fn force(&self) -> Vec2 {
        self.normal * self.f_n + self.tangent * self.f_t
    }

    /// Key under which the force is warm-started in the next step.
    pub fn key(&self) -> (usize, Body, NodeIndex) {
        (self.alpha, self.beta, self.node)
    }
}
