//! Contacts held at material points (`Detection::Point`) on the §6.1
//! grain at test size: a Neo-Hookean disk (D = 20 mm, h = D/10, 2×2 points
//! per cell, λ = 100 MPa, μ = 1.5 MPa) between a fixed bottom wall and a top
//! wall moving down at 0.5 m/s, Δt = 10 µs, 200 steps (2 mm of travel); and
//! two such disks stacked between the walls, 400 steps (4 mm).
//!
//! References: (a) the Signorini condition on each point's own gap: a point
//! is held at the material on its surface that faces the wall, which moves
//! with the point's affine motion, so that material at t_{n+1} — the
//! point's new centre plus F_{n+1} X, X the rim point of the disk inscribed
//! in its initial square that F_n turned towards the wall — is not beyond a
//! wall by more than what the contact iteration's tolerance leaves; the node rule
//! (`Detection::Gap`) holds nodes, not points, and lets the plate into the
//! material; between two grains the partner's velocity is taken at the
//! point, Σ_j w_j v_j with its weights there, where the partner's surface
//! point it faces moves with its own: the two differ by the velocity
//! gradient across half a cell, so the points' surfaces keep apart up to
//! Δt |∇v| h/2 a step; (b) momentum balance: a point's force is shared to
//! its stencil with weights that sum to one, and between grains β gets the
//! opposite through its own weights, so p_{n+1} − p_n = Δt Σ (−F_wall) to
//! round-off; (c) a contact pushes, never pulls.

mod common;

use common::*;
use softgrain_core::contact::{pair_contacts, ContactNormal, ContactSide, Detection, Wall, Weights};
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, Vec2, MAX_STENCIL};
use softgrain_core::implicit::GrainSystem;
use softgrain_core::step::{Model, StepParams};

const D: f64 = 0.02;
const H: f64 = 2e-3;
const DT: f64 = 1e-5;
const STEPS: usize = 200;

/// The initial-disk offset X of the material of point p that faces the wall
/// of normal n: the rim point of the disk of diameter √V⁰ that F_n takes
/// furthest along −n, X = −½√V⁰ Fᵀn/|Fᵀn|, written out independently of the core's.
fn facing_material(grain: &Grain, p: usize, n: Vec2) -> Vec2 {
    let f = &grain.points.f[p];
    let ftn = Vec2::new(f[(0, 0)] * n.x + f[(1, 0)] * n.y, f[(0, 1)] * n.x + f[(1, 1)] * n.y);
    -ftn * (0.5 * grain.points.vol0[p].sqrt() / ftn.norm())
}

/// Where F takes the initial-disk offset X of point p, relative to its centre.
fn deformed(grain: &Grain, p: usize, x: Vec2) -> Vec2 {
    let f = &grain.points.f[p];
    Vec2::new(f[(0, 0)] * x.x + f[(0, 1)] * x.y, f[(1, 0)] * x.x + f[(1, 1)] * x.y)
}

/// The deepest the material any point holds against a wall (`facing_material`,
/// chosen with each step's starting F) goes into it over the run (m); asserts
/// (b) and (c) on the way.
fn deepest_surface(detection: Detection) -> f64 {
    let mut model: Model = compression(D, H, 2, neo_hookean(100e6, 1.5e6), 0.5);
    let params = StepParams { detection, ..params(DT) };
    let (mut cache, mut deepest) = (Vec::new(), 0.0f64);
    for n in 1..=STEPS {
        let grain = &model.grains[0];
        let facing: Vec<Vec<Vec2>> = model
            .walls
            .iter()
            .map(|w| (0..grain.points.len()).map(|p| facing_material(grain, p, w.normal)).collect())
            .collect();
        let p_before = grain.momentum();
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {n}: {e}"));
        let grain = &model.grains[0];
        for (wall, facing) in model.walls.iter().zip(&facing) {
            for (p, (x, rim)) in grain.points.x.iter().zip(facing).enumerate() {
                deepest = deepest.max(-wall.distance(&(x + deformed(grain, p, *rim)), model.time));
            }
        }
        // (b) as in `single_grain_compression`: 1e-9 of the impulse plus 1e-12
        // of Σ m|v| is decades above round-off and below any lost share.
        let (bottom, top) = (report.wall_forces[0], report.wall_forces[1]);
        let dp = grain.momentum() - p_before;
        let scale = 1e-9 * DT * (top.norm() + bottom.norm())
            + 1e-12 * grain.points.v.iter().zip(&grain.points.mass).map(|(v, m)| m * v.norm()).sum::<f64>();
        assert!((dp + (top + bottom) * DT).norm() <= scale, "step {n}: Δp = {dp:?}, forces {top:?}, {bottom:?}");
        // (c)
        let tiny = 1e-12 * (top.norm() + bottom.norm());
        assert!(top.y >= -tiny && bottom.y <= tiny, "step {n}: pulling contact: top {top:?}, bottom {bottom:?}");
    }
    deepest
}

/// `run` with point contacts and with the gap rule, side by side on two threads.
fn point_and_gap(run: fn(Detection) -> f64) -> (f64, f64) {
    std::thread::scope(|s| {
        let point = s.spawn(|| run(Detection::Point));
        let gap = s.spawn(|| run(Detection::Gap));
        (point.join().expect("the point run"), gap.join().expect("the gap run"))
    })
}

/// (a) With the contact at points no surface goes into a wall by more than
/// 1e-6 h. The bound: the contact iteration stops when the forces change
/// by less than 1e-6 of their size, which leaves a normal velocity of about
/// that share of what the forces impose on a step, well under a micrometre
/// per second here, times Δt: 1e-6 h = 2 nm is far above it and far below
/// the node rule's depth, which the same run measures at over 1 % of h.
#[test]
fn point_contacts_keep_every_point_out_of_the_walls() {
    let (point, gap) = point_and_gap(deepest_surface);
    println!("deepest surface inside a wall: {point:.3e} m at points, {gap:.3e} m with the node rule (h = {H} m)");
    assert!(point <= 1e-6 * H, "a point's surface is {point:.3e} m inside a wall");
    assert!(gap > 1e-2 * H, "the node rule no longer lets the wall in ({gap:.3e} m): revisit this test");
}

/// Half the extent along n of the ellipse F maps the disk inscribed in point
/// p's initial square to, ½√V⁰ |Fᵀn|: a pair's points' extent.
fn ellipse_half_extent(grain: &Grain, p: usize, n: Vec2) -> f64 {
    let f = &grain.points.f[p];
    let ftn = Vec2::new(f[(0, 0)] * n.x + f[(1, 0)] * n.y, f[(0, 1)] * n.x + f[(1, 1)] * n.y);
    0.5 * grain.points.vol0[p].sqrt() * ftn.norm()
}

/// Two disks of the wall test's stacked between its walls (the top one at
/// 2D), one on the other, touching at y = D.
fn stack() -> Model {
    let mut model = compression(D, H, 2, neo_hookean(100e6, 1.5e6), 0.5);
    let upper = Grain::disk(Vec2::new(0.0, 1.5 * D), D, H, 2, RHO, Vec2::zeros(), neo_hookean(100e6, 1.5e6));
    model.grains.push(upper);
    model.walls[1] = Wall { point: Vec2::new(0.0, 2.0 * D), ..model.walls[1].clone() };
    Model::new(Grid::new(Vec2::zeros(), H), model.grains, model.walls)
}

/// The deepest the two disks' surfaces overlap over the run (m): over the
/// pairs of points (p of the lower disk, q of the upper) one of whose centres
/// lies within the other's half-extent across (along x), the overlap of their
/// extents (`ellipse_half_extent`) along y at the step's end, with each step's starting F (the pair's
/// normal is y by the symmetry of the set-up); asserts (b) and (c).
fn deepest_pair_overlap(detection: Detection) -> f64 {
    let mut model = stack();
    let params = StepParams { detection, ..params(DT) };
    let (mut cache, mut deepest) = (Vec::new(), 0.0f64);
    let (across, along) = (Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0));
    let momentum = |m: &Model| -> Vec2 { m.grains.iter().map(Grain::momentum).sum() };
    for n in 1..=2 * STEPS {
        let extents: Vec<Vec<(f64, f64)>> = model
            .grains
            .iter()
            .map(|g| {
                (0..g.points.len())
                    .map(|p| (ellipse_half_extent(g, p, across), ellipse_half_extent(g, p, along)))
                    .collect()
            })
            .collect();
        let p_before = momentum(&model);
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {n}: {e}"));
        let (lower, upper) = (&model.grains[0].points.x, &model.grains[1].points.x);
        for (xp, ep) in lower.iter().zip(&extents[0]) {
            for (xq, eq) in upper.iter().zip(&extents[1]) {
                if (xp.x - xq.x).abs() <= ep.0.max(eq.0) {
                    deepest = deepest.max(ep.1 + eq.1 - (xq.y - xp.y));
                }
            }
        }
        // (b), with the bound of `deepest_surface`; the pair's forces cancel.
        let (bottom, top) = (report.wall_forces[0], report.wall_forces[1]);
        let dp = momentum(&model) - p_before;
        let scale = 1e-9 * DT * (top.norm() + bottom.norm())
            + 1e-12
                * model
                    .grains
                    .iter()
                    .flat_map(|g| g.points.v.iter().zip(&g.points.mass))
                    .map(|(v, m)| m * v.norm())
                    .sum::<f64>();
        assert!((dp + (top + bottom) * DT).norm() <= scale, "step {n}: Δp = {dp:?}, forces {top:?}, {bottom:?}");
        // (c)
        assert!(model.contacts.iter().all(|c| c.f_n >= 0.0), "step {n}: a pulling contact");
    }
    deepest
}

/// (a) between grains: with point contacts the two disks' surfaces overlap
/// by at most 3e-3 h, and by a fifth of what the node rule lets them at most.
/// The bound: the lag of (a), Δt |∇v| h/2, is about 1e-6 m at the strain
/// rates under the contact (tens per second), and the partner's point a
/// point faces changes as they slide across each other; measured 1.0e-3 h at
/// points, 1.4e-2 h (14 times more) with the node rule.
#[test]
fn point_contacts_keep_two_grains_apart() {
    let (point, gap) = point_and_gap(deepest_pair_overlap);
    println!("deepest overlap of two grains: {point:.3e} m at points, {gap:.3e} m with the node rule (h = {H} m)");
    assert!(point <= 3e-3 * H, "the grains' surfaces overlap by {point:.3e} m");
    assert!(point <= 0.2 * gap, "points {point:.3e} m, node rule {gap:.3e} m");
}

/// The gap of a pair's point contacts is the material's: two blocks of
/// 4 × 2 cells (2 × 2 points per cell), one on the other with their faces
/// 0.1 h apart, make a contact at each pair of facing points (8, each made
/// once, from the side of the lower point index: the upper block's, whose
/// face is its first row of points), each with gap 0.1 h to round-off (the
/// points' extents tile the blocks, so the faces are at a quarter cell from
/// the outer points' centres), the normal from the upper block to the lower
/// (−y), both grains' weights summing to one and acting at one point, midway
/// between the faces above the two points (Σ_i w_i x_i, which the bilinear
/// shape functions make the rims' midpoint), and 1/m* = Σ w²/m over both
/// grains' nodes. Faces 0.3 h apart, more than a point's half-extent (h/4),
/// make none.
#[test]
fn a_pair_of_flat_faces_is_held_at_the_gap_between_them() {
    let h = 1e-3;
    let grid = Grid::new(Vec2::zeros(), h);
    let contacts = |gap: f64| {
        let lower = block([0, 0], 4, 2, h, 2, RHO, neo_hookean(3e6, 1.5e6));
        let mut upper = block([0, 2], 4, 2, h, 2, RHO, neo_hookean(3e6, 1.5e6));
        upper.points.x.iter_mut().for_each(|x| x.y += gap);
        let (sa, sb) = (
            GrainSystem::<2, MAX_STENCIL>::new(0, &lower, &grid, None).unwrap(),
            GrainSystem::<2, MAX_STENCIL>::new(1, &upper, &grid, None).unwrap(),
        );
        let side_a = ContactSide::new(&lower, &sa, &sb.window, DT);
        let side_b = ContactSide::new(&upper, &sb, &sa.window, DT);
        (pair_contacts(&side_a, &side_b, (Detection::Point, ContactNormal::Pair), 0.0), sa, sb)
    };
    let (held, sa, sb) = contacts(0.1 * h);
    let of = |g: usize| held.iter().filter(|c| c.point.expect("a point contact").grain == g).count();
    assert_eq!((of(0), of(1)), (0, 8));
    let at = |w: &Weights, s: &GrainSystem| -> Vec2 { w.iter().map(|(a, w)| grid.node_position(s.nodes[a]) * w).sum() };
    for c in &held {
        let p = c.point.expect("a point contact");
        assert!((p.gap - 0.1 * h).abs() < 1e-12 * h, "gap {:.6e} h", p.gap / h);
        assert!((c.normal - Vec2::new(0.0, -1.0)).norm() < 1e-12, "normal {:?}", c.normal);
        for w in [&p.alpha, &p.beta] {
            assert!((w.iter().map(|(_, w)| w).sum::<f64>() - 1.0).abs() < 1e-14);
        }
        let (ya, yb) = (at(&p.alpha, &sa), at(&p.beta, &sb));
        assert!((ya - yb).norm() < 1e-12 * h && (ya.y - 2.05 * h).abs() < 1e-12 * h, "forces at {ya:?} and {yb:?}");
        assert!((ya.x - p.x.x).abs() < 1e-12 * h, "force at {ya:?}, the point at {:?}", p.x);
        let mobility = |w: &Weights, s: &GrainSystem| w.iter().map(|(a, w)| w * w / s.mass[a]).sum::<f64>();
        let expected = 1.0 / (mobility(&p.alpha, &sa) + mobility(&p.beta, &sb));
        assert!((c.reduced_mass - expected).abs() <= 1e-14 * expected);
    }
    assert!(contacts(0.3 * h).0.is_empty(), "faces 0.3 h apart are held");
}
