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

use super::recovery_time;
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
    /// between two convex grains. With `Detection::Point` the face itself
    /// where it is one (`facet_normal`). A pair touching at two separate
    /// places (non-convex grains) would need `Node`.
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
    let pair = unit(d.iter().sum(), shared.iter().map(size).sum());
    let normals: Vec<Vec2> = match normal {
        ContactNormal::Node => d.iter().zip(&shared).map(|(d, nodes)| unit(*d, size(nodes))).collect(),
        ContactNormal::Pair => vec![pair; shared.len()],
    };
    let keep = match detection {
        Detection::Node => vec![true; shared.len()],
        Detection::Gap => overlapping((sa, sb), &shared, &normals),
        Detection::Point => {
            // With per-node normals, a point's is d interpolated with its
            // weights over the shared nodes of its stencil, unless that faces
            // away from the pair's Σ d: where the stencil's shared nodes lie
            // deep in both grains it can point from α to β, and a row along it
            // holds the grains together (`small.toml` with point contacts and
            // node normals stalled from 0.12 ms on with a quarter of its pair
            // rows reversed; tests/regression/test_point_contact_normals.py).
            let at: FxHashMap<NodeIndex, usize> =
                shared.iter().enumerate().map(|(k, &(ia, _))| (sa.nodes[ia].node, k)).collect();
            let normal_at = |p: &SidePoint| match normal {
                ContactNormal::Pair => pair,
                ContactNormal::Node => {
                    let near = || (0..p.len).filter_map(|k| at.get(&p.node(k)).map(|&s| (s, p.weights[k])));
                    let n = unit(near().map(|(s, w)| d[s] * w).sum(), near().map(|(s, w)| w * size(&shared[s])).sum());
                    if n.dot(&pair) > 0.0 {
                        n
                    } else {
                        pair
                    }
                }
            };
            let found = point_contacts((sa, sb), &normal_at, friction);
            let sites: Vec<Vec2> = found.iter().map(|(_, y)| *y).collect();
            let found = match normal {
                ContactNormal::Pair => match facet_normal(&sites, pair) {
                    Some(n) => point_contacts((sa, sb), &|_| n, friction),
                    None => found,
                },
                ContactNormal::Node => found,
            };
            return found.into_iter().map(|(c, _)| c).collect();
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

/// The normal of the face on which the contact sites `y` lie, oriented like
/// `n`: the normal of their total-least-squares line, where there are at least
/// three and their spread across it is under a tenth of their spread along it
/// (in variance: a flat or gently curved face; None otherwise).
///
/// The mass gradients' normal drives the spin of a compressed grain whose
/// material streams through its contact faces: it follows the nodal masses
/// of the material there, not the face, and the force along it turns the
/// grain the way it already spins (docs/method.md, "Spin in packings").
fn facet_normal(y: &[Vec2], n: Vec2) -> Option<Vec2> {
    if y.len() < 3 {
        return None;
    }
    let mean = y.iter().sum::<Vec2>() / y.len() as f64;
    let (xx, xy, yy) = y.iter().fold((0.0, 0.0, 0.0), |(xx, xy, yy), y| {
        let d = y - mean;
        (xx + d.x * d.x, xy + d.x * d.y, yy + d.y * d.y)
    });
    // The scatter's principal axes: along at angle φ, 2φ = atan2(2 xy, xx − yy).
    let (half_sum, radius) = (0.5 * (xx + yy), (0.25 * (xx - yy).powi(2) + xy * xy).sqrt());
    if half_sum - radius >= 0.1 * (half_sum + radius) {
        return None;
    }
    let phi = 0.5 * (2.0 * xy).atan2(xx - yy);
    let normal = Vec2::new(-phi.sin(), phi.cos());
    Some(if normal.dot(&n) < 0.0 { -normal } else { normal })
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
/// stands for the arc of its grain's outline it lies on (`SurfaceArc`), else
/// for its ellipse (`contact::half_extent`), and its gap is measured along
/// its own centre line: to the partner's points whose ellipse's extent across
/// covers that line, |(x_p − x_q)·t| ≤ h_q(t),
/// g = min_q [±(x_p − x_q)·n − r_p − r_q] (+ for a point of α), r_p and r_q
/// how far each surface reaches towards the other (`SidePoint::reach`; the
/// half-extents h(n) of ellipses), q* the nearest. The centre line, not the
/// points' whole widths: towards a contact patch's rim the surfaces slope
/// against n, and two points side by side whose widths just overlap would
/// count their extents' overlap along n as a penetration (measured: 5e-5 m, h/40, on the two pressed disks of
/// `tests/point_contacts.rs`, where the material was apart).
///
/// The contact holds the two surfaces' materials that face each other
/// (`contact::surface_offset`; the rims, for ellipses), p's and q*'s, each
/// moving with its point's affine motion (`SidePoint::offset_weights`), both
/// at y, their midpoint:
/// the force acts at y on both grains (no couple), and g + Δt v_n is the gap
/// of the same materials after the step, to first order. Where p and q* face
/// each other, q*'s own contact would hold the same two materials again (a second
/// row of the Delassus operator, along which the force could split any way):
/// the pair is held once, from the side of the lower point index. Each
/// contact comes with its site y. Held at x_p
/// with both grains' weights there instead, the gap lagged the deformation by
/// a step (as the wall's did, `detect::point_contacts`) and a frictionless
/// stack of two disks slid apart from d/D ≈ 0.035
/// (`tests/verification/test_pair_fe.py`).
fn point_contacts(
    (sa, sb): (&ContactSide, &ContactSide),
    normal_at: &dyn Fn(&SidePoint) -> Vec2,
    friction: f64,
) -> Vec<(ContactNode, Vec2)> {
    let facing = |own: &ContactSide, partner: &ContactSide, sign: f64| -> Vec<Option<Facing>> {
        let index: FxHashMap<usize, usize> = own.points.iter().enumerate().map(|(k, p)| (p.point, k)).collect();
        // The partner's points' half extents across and reaches along the last
        // normal, each computed when first needed: with the pair's normal (the
        // default) every point faces along the same n, and a partner point's are
        // computed once rather than once for each point it is tried against or
        // whose line it covers (the arcs' atan2 and sin/cos fell from 6 to 4 %
        // of a profile of `small.toml`).
        let mut seen = Seen::new(Vec2::repeat(f64::NAN), partner.points.len());
        own.points
            .iter()
            .map(|p| {
                let n = normal_at(p);
                if seen.n != n {
                    seen = Seen::new(n, partner.points.len());
                }
                let next = p.arc.and_then(|arc| index.get(&arc.next)).map(|&k| &own.points[k]);
                if let (Some(arc), Some(q)) = (&p.arc, next) {
                    let next_arc = q.arc.as_ref().expect("the next point of a surface has an arc");
                    if arc.hands_over(&p.f, next_arc, &q.f, sign * n) {
                        return None;
                    }
                }
                facing_gap(p, (&partner.points, &mut seen), sign).filter(|f| f.gap_end <= p.half_extent(n))
            })
            .collect()
    };
    let (of_a, of_b) = (facing(sa, sb, 1.0), facing(sb, sa, -1.0));
    let mut contacts = Vec::new();
    for (own, partner, facings, back, sign) in [(sa, sb, &of_a, &of_b, 1.0), (sb, sa, &of_b, &of_a, -1.0)] {
        for (k, (p, f)) in own.points.iter().zip(facings).enumerate() {
            let Some(f) = f else { continue };
            let q = &partner.points[f.q];
            let mutual = back[f.q].as_ref().is_some_and(|b| b.q == k);
            // A mutual pair is held from the side of the lower point index (α's
            // on a tie): either holds the same rims, and so both grains' points
            // key contacts whichever grain is α.
            if mutual && (q.point, sign > 0.0) < (p.point, sign < 0.0) {
                continue;
            }
            let n = normal_at(p);
            let (held_p, held_q) = (p.surface_offset(sign * n), q.surface_offset(-sign * n));
            let y = 0.5 * ((p.x + held_p) + (q.x + held_q));
            let (own_weights, own_mobility) = p.offset_weights(y - p.x);
            let (partner_weights, partner_mobility) = q.offset_weights(y - q.x);
            let (alpha, beta) =
                if sign > 0.0 { (own_weights, partner_weights) } else { (partner_weights, own_weights) };
            let heaviest = |w: &Weights| w.heaviest().expect("a grain with mass at the point");
            let node = ContactNode {
                alpha: sa.grain,
                alpha_node: heaviest(&alpha),
                beta: Body::Grain(sb.grain),
                beta_node: Some(heaviest(&beta)),
                node: p.node(p.heaviest()),
                normal: n,
                tangent: Vec2::new(-n.y, n.x),
                // 1/m* = Σ_i w_i²/m_i over both grains' nodes: eqs. (6–7)'s
                // m^α m^β/(m^α + m^β) at a single node.
                reduced_mass: 1.0 / (own_mobility + partner_mobility),
                friction,
                f_n: 0.0,
                f_t: 0.0,
                point: Some(PointContact {
                    grain: own.grain,
                    point: p.point,
                    gap: f.gap,
                    // the slower of the two points that face each other
                    recovery: recovery_time(p.vol0, own.wave_speed).max(recovery_time(q.vol0, partner.wave_speed)),
                    x: p.x,
                    alpha,
                    beta,
                }),
            };
            contacts.push((node, y));
        }
    }
    contacts
}

/// What a point faces of the partner (`facing_gap`).
struct Facing {
    /// The smallest gap at t_n and with the centres moved over the step.
    gap: f64,
    gap_end: f64,
    /// The partner's point of the smallest gap at t_n (its index in the side).
    q: usize,
}

/// The partner's points as seen along one normal n (`facing_gap`): each
/// one's half extent across, h_q(t), and reach along −sign n, computed when
/// first needed (NaN: not yet).
struct Seen {
    n: Vec2,
    across: Vec<f64>,
    reaches: Vec<f64>,
}

impl Seen {
    fn new(n: Vec2, count: usize) -> Seen {
        Seen { n, across: vec![f64::NAN; count], reaches: vec![f64::NAN; count] }
    }
}

/// The gap along n of point p to the nearest of the partner's points whose
/// extent across covers p's centre line, t = (−n_y, n_x) (`point_contacts`),
/// at t_n and with the centres moved over the step; `sign` is +1 for a point
/// of α, −1 for one of β, and n is `seen`'s. None: no partner point faces p.
fn facing_gap(p: &SidePoint, (partner, seen): (&[SidePoint], &mut Seen), sign: f64) -> Option<Facing> {
    let n = seen.n;
    let t = Vec2::new(-n.y, n.x);
    let along = p.reach(sign * n);
    let mut nearest: Option<Facing> = None;
    for (k, q) in partner.iter().enumerate() {
        if seen.across[k].is_nan() {
            seen.across[k] = q.half_extent(t);
        }
        if (p.x - q.x).dot(&t).abs() > seen.across[k] {
            continue;
        }
        if seen.reaches[k].is_nan() {
            seen.reaches[k] = q.reach(-sign * n);
        }
        let extents = along + seen.reaches[k];
        let (now, end) = (sign * (p.x - q.x).dot(&n) - extents, sign * (p.end - q.end).dot(&n) - extents);
        nearest = Some(match nearest {
            Some(f) if f.gap <= now => Facing { gap_end: f.gap_end.min(end), ..f },
            Some(f) => Facing { gap: now, gap_end: f.gap_end.min(end), q: k },
            None => Facing { gap: now, gap_end: end, q: k },
        });
    }
    nearest
}
