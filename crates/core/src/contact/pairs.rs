//! Potential contact nodes between grains (paper §2, Fig. 1): nodes of the
//! common grid where two grains both have mass, found pair by pair, so a node
//! shared by three grains is a contact node of each of the three pairs; with
//! `Detection::Point`, contacts at the material points of both grains near
//! each other instead (`point_contacts`).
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

use super::{Body, ContactNode, ContactSide, Detection, PointContact, SidePoint, Weights};
use crate::grid::{NodeIndex, Vec2};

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
/// α < β, in α's node order (with `Detection::Point`, its point contacts in
/// α's then β's point order); `friction` is the pair's Coulomb coefficient.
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
        Detection::Gap => overlapping((sa, sb), &shared, &normals),
        Detection::Point => {
            // With per-node normals, a point's is d interpolated with its
            // weights over the shared nodes of its stencil.
            let at: FxHashMap<NodeIndex, usize> =
                shared.iter().enumerate().map(|(k, &(ia, _))| (sa.nodes[ia].node, k)).collect();
            let normal_at = |p: &SidePoint| match normal {
                ContactNormal::Pair => normals[0],
                ContactNormal::Node => {
                    let near = || (0..p.len).filter_map(|k| at.get(&p.node(k)).map(|&s| (s, p.weights[k])));
                    unit(near().map(|(s, w)| d[s] * w).sum(), near().map(|(s, w)| w * size(&shared[s])).sum())
                }
            };
            return point_contacts((sa, sb), &normal_at, friction);
        }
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

/// `Detection::Point` for a pair: a contact at each material point of either
/// grain whose surface comes within its half-extent of the partner's surface
/// along the normal at t_{n+1}, when both are moved by their velocities over
/// the step (as a wall's, `detect::point_contacts`), in α's then β's point
/// order; each grain's points hold the other's surface, so neither goes into
/// the other.
///
/// The surface is the material's, not a level set of the nodal mass, which
/// lies up to a cell beyond it (the error point contacts remove). A point
/// stands for the ellipse F maps the disk inscribed in its initial square
/// to, half-extent h(u) along u (`SidePoint::half_extent`; not the wall's
/// parallelogram, whose corners stand out along a normal at θ to its edges
/// by ½√V⁰ (|cos θ| + |sin θ| − 1): a pair's normal takes any direction, and
/// two disks at rest touching at 60° would overlap by 0.37 √V⁰), and its gap is
/// measured along its own centre line: to the partner's points whose extent
/// across covers that line, |(x_p − x_q)·t| ≤ h_q(t),
/// g = min_q [±(x_p − x_q)·n − h_p(n) − h_q(n)] (+ for a point of α). The
/// centre line, not the points' whole widths: towards a contact patch's rim
/// the surfaces slope against n, and two points side by side whose widths
/// just overlap would count their extents' overlap along n as a penetration
/// (measured: 5e-5 m, h/40, on the two pressed disks of
/// `tests/point_contacts.rs`, where the material was apart). The contact
/// holds g + Δt v_n ≥ 0 with the partner's velocity at p, Σ_j w_j v_j, where
/// the point q it faces moves with its own, so the gap at t_{n+1} is left to
/// Δt (v_β(x_p) − v_β(x_q))·n, the velocity gradient over half a cell. The
/// partner's weights at q would make that exact, but would put its force at
/// x_q, across the normal from α's by up to half a cell: a couple in every
/// contact. At p the partner's force acts at the centroid of its weights,
/// which differs from x_p only along n where the partner has mass at a
/// whole row of p's stencil, so a normal force makes no couple there.
fn point_contacts(
    (sa, sb): (&ContactSide, &ContactSide),
    normal_at: &dyn Fn(&SidePoint) -> Vec2,
    friction: f64,
) -> Vec<ContactNode> {
    let index = |s: &ContactSide| -> FxHashMap<NodeIndex, usize> {
        s.nodes.iter().enumerate().map(|(k, n)| (n.node, k)).collect()
    };
    let (in_a, in_b) = (index(sa), index(sb));
    let mut contacts = Vec::new();
    for (own, partner, partner_index, sign) in [(sa, sb, &in_b, 1.0), (sb, sa, &in_a, -1.0)] {
        for p in &own.points {
            let n = normal_at(p);
            let Some((gap, gap_end)) = facing_gap(p, &partner.points, n, sign) else { continue };
            if gap_end > p.half_extent(n) {
                continue;
            }
            let Some((partner_weights, partner_mobility)) = weights_at(p, partner, partner_index) else { continue };
            let own_weights = p.own_weights();
            let (alpha, beta) =
                if sign > 0.0 { (own_weights, partner_weights) } else { (partner_weights, own_weights) };
            let heaviest = |w: &Weights| w.heaviest().expect("a grain with mass at the point");
            contacts.push(ContactNode {
                alpha: sa.grain,
                alpha_node: heaviest(&alpha),
                beta: Body::Grain(sb.grain),
                beta_node: Some(heaviest(&beta)),
                node: p.node(p.heaviest()),
                normal: n,
                tangent: Vec2::new(-n.y, n.x),
                // 1/m* = Σ_i w_i²/m_i over both grains' nodes: eqs. (6–7)'s
                // m^α m^β/(m^α + m^β) at a single node.
                reduced_mass: 1.0 / (p.mobility + partner_mobility),
                friction,
                f_n: 0.0,
                f_t: 0.0,
                point: Some(PointContact { grain: own.grain, point: p.point, gap, x: p.x, alpha, beta }),
            });
        }
    }
    contacts
}

/// The gap along n of point p to the nearest of the partner's points whose
/// extent across covers p's centre line, t = (−n_y, n_x) (`point_contacts`),
/// at t_n and with the centres moved over the step; `sign` is +1 for a point
/// of α, −1 for one of β. None: no partner point faces p.
fn facing_gap(p: &SidePoint, partner: &[SidePoint], n: Vec2, sign: f64) -> Option<(f64, f64)> {
    let t = Vec2::new(-n.y, n.x);
    let along = p.half_extent(n);
    let mut gaps: Option<(f64, f64)> = None;
    for q in partner {
        if (p.x - q.x).dot(&t).abs() > q.half_extent(t) {
            continue;
        }
        let extents = along + q.half_extent(n);
        let (now, end) = (sign * (p.x - q.x).dot(&n) - extents, sign * (p.end - q.end).dot(&n) - extents);
        gaps = Some(gaps.map_or((now, end), |(g, e)| (g.min(now), e.min(end))));
    }
    gaps
}

/// The partner's active nodes among point p's stencil nodes, with p's
/// weights N_k(x_p) renormalised over them, and Σ w²/m over them; None where
/// the partner has no mass at p's stencil.
fn weights_at(p: &SidePoint, partner: &ContactSide, index: &FxHashMap<NodeIndex, usize>) -> Option<(Weights, f64)> {
    let found: Vec<(usize, f64)> =
        (0..p.len).filter_map(|k| index.get(&p.node(k)).map(|&i| (i, p.weights[k]))).collect();
    let total: f64 = found.iter().map(|e| e.1).sum();
    if total <= 0.0 {
        return None;
    }
    let weights = Weights::new(found.iter().map(|&(i, n)| (partner.nodes[i].active, n / total)));
    let mobility = found.iter().map(|&(i, n)| (n / total).powi(2) / partner.nodes[i].mass).sum();
    Some((weights, mobility))
}
