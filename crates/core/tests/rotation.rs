//! Rotation of grains: what the point–grid transfers carry, and disks that
//! roll. Neo-Hookean λ = 3 MPa, μ = 1.5 MPa, ρ = 990 kg/m³ (the issue's disk).
//!
//! References:
//! - the APIC transfers (Jiang et al. 2015) conserve linear and angular
//!   momentum exactly and carry an affine velocity field exactly: P2G gives
//!   Σ_i m_i v_i = Σ_p m_p v_p and Σ_i x_i × m_i v_i = Σ_p m_p (x_p × v_p +
//!   B_yx − B_xy) (`Grain::angular_momentum`), G2P gives them back from the
//!   grid's end velocities;
//! - internal forces exert no moment on a body: backward Euler's would change
//!   its angular momentum by Δt Σ_i x_i × f_int,i = −Δt Σ_i u_i × f_int,i per
//!   step (they have no moment about the moved nodes x_i + u_i), which the
//!   step takes out (`GrainSystem::internal_moment`);
//! - rigid-body mechanics of a uniform disk (I = m R²/2) on a plane of
//!   Coulomb coefficient μ_f: launched without spin at v0 it ends rolling at
//!   2 v0/3; on an incline θ it rolls with a = (2/3) g sin θ while
//!   tan θ < 3 μ_f and slides with a = g (sin θ − μ_f cos θ) beyond.

mod common;

use common::*;
use softgrain_core::contact::{Detection, Wall};
use softgrain_core::grain::{Grain, Transfer};
use softgrain_core::grid::{Grid, Mat2, ShapeFunctions, Vec2, MAX_STENCIL};
use softgrain_core::implicit::{GrainSystem, Integrator};
use softgrain_core::step::{Model, StepParams};

const D: f64 = 0.01;
const G: f64 = 9.81;
const APIC: Transfer = Transfer::Apic;
const FLIP: Transfer = Transfer::Flip { pic_fraction: 0.0 };
const GAP: Detection = Detection::Gap;
const POINT: Detection = Detection::Point;

fn disk(center: Vec2, h: f64) -> Grain {
    Grain::disk_rings(center, D, h, 2, RHO, Vec2::zeros(), neo_hookean(3e6, 1.5e6))
}

fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Linear and angular momentum (about the origin) of a grain's grid, Σ m_i v_i
/// and Σ m_i x_i × v_i, for nodal velocities `v`.
fn grid_momenta(s: &GrainSystem, grid: &Grid, v: &[Vec2]) -> (Vec2, f64) {
    let (mut p, mut l) = (Vec2::zeros(), 0.0);
    for ((node, m), v) in s.nodes.iter().zip(&s.mass).zip(v) {
        p += v * *m;
        l += m * cross(grid.node_position(*node), *v);
    }
    (p, l)
}

/// A disk translating at v and spinning at ω: APIC's P2G gives every node the
/// rigid field v + ω × (x_i − c) to round-off, boundary nodes included (FLIP
/// gives boundary nodes the field at their points' weighted centroid, up to
/// ωh off), with the points' momenta; G2P of an arbitrary end displacement
/// gives the points the grid's momenta. Tolerances: sums of ~10³ terms of
/// size m|v| and m|x||v|, 1e-12 relative (~10⁴ ε); FLIP's G2P misses the
/// angular momentum by far more, which the last assertion shows. Both kinds
/// of shape functions.
#[test]
fn apic_transfers_conserve_linear_and_angular_momentum() {
    for shape in [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline] {
        transfers_conserve_momenta(Grid::new(Vec2::new(0.37e-3, -0.21e-3), 1e-3).with_shape(shape));
    }
}

fn transfers_conserve_momenta(grid: Grid) {
    let (v, omega, dt) = (Vec2::new(0.3, -0.1), 40.0, 1e-5);
    let g2p = |transfer: Transfer| -> (f64, f64) {
        let mut grain = disk(Vec2::new(0.0123, 0.0071), grid.h);
        grain.points.v.iter_mut().for_each(|u| *u = v);
        grain.spin(omega, &grid, transfer);
        let c = grain.center();
        let s =
            GrainSystem::<2, MAX_STENCIL>::new(0, &grain, &grid, None).unwrap().with_transfer(transfer, &grain, &grid);
        // The rim's points that reach nodes beyond the surface with a sliver of
        // their weight have their B-spline shape functions restricted: the
        // assertions below hold for them too.
        if grid.shape == ShapeFunctions::QuadraticBSpline {
            assert!(s.restricted_points() > 0, "no point of the disk has restricted shape functions");
        }
        let (p, l) = grid_momenta(&s, &grid, &s.velocity);
        let scale_p: f64 = grain.points.v.iter().zip(&grain.points.mass).map(|(v, m)| m * v.norm()).sum();
        let scale_l = scale_p * grain.points.x.iter().map(|x| x.norm()).fold(0.0, f64::max);
        assert!((p - grain.momentum()).norm() < 1e-12 * scale_p, "P2G linear momentum {p} vs {}", grain.momentum());
        let lp = grain.angular_momentum(Vec2::zeros());
        assert!((l - lp).abs() < 1e-12 * scale_l, "P2G angular momentum {l:e} vs {lp:e}");
        let field = |x: Vec2| v + Vec2::new(-omega * (x - c).y, omega * (x - c).x);
        let worst = s
            .nodes
            .iter()
            .zip(&s.velocity)
            .map(|(n, vi)| (vi - field(grid.node_position(*n))).norm())
            .fold(0.0, f64::max);
        if transfer == APIC {
            assert!(worst < 1e-12 * (v.norm() + omega * D), "APIC node velocity off the rigid field by {worst:e} m/s");
        } else {
            assert!(worst > 0.05 * omega * grid.h, "FLIP's boundary nodes on the rigid field ({worst:e} m/s)");
        }
        // G2P of an end displacement that is not rigid: the field plus a shear.
        let mut s = s;
        let u: Vec<Vec2> = s
            .nodes
            .iter()
            .map(|n| {
                let x = grid.node_position(*n);
                (field(x) + Vec2::new(3.0 * (x.y - c.y), 0.0)) * dt
            })
            .collect();
        s.u.clone_from(&u);
        let end: Vec<Vec2> = u.iter().map(|u| u / dt).collect();
        let (p_end, l_end) = grid_momenta(&s, &grid, &end);
        s.update_points(&mut grain, &grid, dt);
        assert!((grain.momentum() - p_end).norm() < 1e-12 * scale_p, "G2P linear momentum");
        let l_points = grain.angular_momentum(Vec2::zeros());
        ((l_points - l_end).abs() / scale_l, l_end)
    };
    let (apic, _) = g2p(APIC);
    assert!(apic < 1e-12, "APIC's G2P changes the angular momentum by {apic:e} (relative)");
    let (flip, _) = g2p(FLIP);
    println!("{:?}: G2P angular momentum error, relative: APIC {apic:.1e}, FLIP {flip:.1e}", grid.shape);
    assert!(flip > 1e-6, "FLIP's G2P should lose angular momentum ({flip:e})");
}

/// A free disk spinning at ω over `steps` steps of Δt with θ = `theta`; the
/// relative change of its angular momentum about its centre.
fn free_spin(transfer: Transfer, omega: f64, h: f64, (dt, theta): (f64, f64), steps: usize) -> f64 {
    let grid = Grid::new(Vec2::new(0.37e-3, -0.21e-3), h);
    let mut grain = disk(Vec2::new(0.0123, 0.0071), h);
    grain.spin(omega, &grid, transfer);
    let l0 = grain.angular_momentum(grain.center());
    let mut model = Model::new(grid, vec![grain], vec![]);
    let params = StepParams { transfer, theta, newton: tight_newton(), ..params(dt) };
    let mut cache = Vec::new();
    for step in 1..=steps {
        model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
    }
    let g = &model.grains[0];
    g.angular_momentum(g.center()) / l0 - 1.0
}

/// Under APIC a free spinning disk keeps its angular momentum to round-off
/// at any step: ω = 400 rad/s, ωΔt = 0.04, 100 steps, where backward Euler's
/// internal moment alone, left in, would take −(ωΔt)² = −1.6e-3 of it a step
/// once the stress carries the centripetal force (−12.6 % over the run,
/// measured without that correction). The bound, 1e-10 (measured −2.3e-11),
/// is 100 steps of ~5 × 10³ ε: each step's sums run over ~10³ points and
/// nodes, and Newton's residual (`tight_newton`) has its own moment. The
/// same holds with the trapezoidal rule (θ = ½, `StepParams::theta`), whose
/// step weighs the internal forces at t_{n+1} by θ and those at t_n, which
/// have no moment about the start positions, by 1 − θ. FLIP's loss is printed
/// for the record.
#[test]
fn a_free_spinning_disk_keeps_its_angular_momentum() {
    let (omega, h, dt, steps) = (400.0, 1e-3, 1e-4, 100);
    for theta in [1.0, 0.5] {
        let apic = free_spin(APIC, omega, h, (dt, theta), steps);
        let flip = free_spin(FLIP, omega, h, (dt, theta), steps);
        println!(
            "free spin, θ = {theta}, {steps} steps of ωΔt = {}: ΔL/L = {apic:+.2e} (APIC), {flip:+.2e} (FLIP)",
            omega * dt
        );
        assert!(apic.abs() <= 1e-10, "APIC, θ = {theta}: ΔL/L = {apic:e}");
    }
}

/// What a disk on a floor did: per step (t, v, ω R), v the centre's velocity
/// along the floor and ω R its spin times the radius (both positive when it
/// rolls forward, +x).
struct Roll {
    samples: Vec<(f64, f64, f64)>,
    /// Whether any contact node carried a force at each step.
    touching: Vec<bool>,
}

/// Quasi-static steps of 1 ms that bring the disk to rest on the floor
/// under its weight before it is launched, as the issue's disk is: a disk
/// of `quasi_static.rs` balances its weight to 1e-4 in 20 such steps.
const SETTLING_STEPS: usize = 20;

/// The disk (h = D/`cells_per_d`) resting on a floor y = 0 of Coulomb
/// coefficient `friction`, launched at `v0` along +x without spin, under
/// gravity tilted by `theta` (the floor is then an incline going down to
/// +x), for `time` at Δt.
fn roll(
    (transfer, detection): (Transfer, Detection),
    cells_per_d: f64,
    friction: f64,
    theta: f64,
    v0: f64,
    dt: f64,
    time: f64,
) -> Roll {
    roll_on(
        Grid::new(Vec2::new(0.37, -0.21) * (D / cells_per_d), D / cells_per_d),
        (transfer, detection),
        friction,
        theta,
        v0,
        dt,
        time,
    )
}

/// `roll` on a given grid.
fn roll_on(
    grid: Grid,
    (transfer, detection): (Transfer, Detection),
    friction: f64,
    theta: f64,
    v0: f64,
    dt: f64,
    time: f64,
) -> Roll {
    let h = grid.h;
    let grain = disk(Vec2::new(0.0123, 0.5 * D), h);
    let floor = Wall {
        name: "floor".into(),
        point: Vec2::zeros(),
        normal: Vec2::new(0.0, 1.0),
        velocity: Vec2::zeros(),
        friction,
    };
    let mut model = Model::new(grid, vec![grain], vec![floor]);
    let mut cache = Vec::new();
    // Resting: pressed into the floor by the weight's normal part, in
    // quasi-static steps that leave it at rest (`quasi_static.rs`), then
    // launched.
    let resting = StepParams {
        transfer,
        detection,
        gravity: Vec2::new(0.0, -theta.cos() * G),
        integrator: Integrator::QuasiStatic,
        ..StepParams::with_dt(1e-3)
    };
    for step in 1..=SETTLING_STEPS {
        model.step(&resting, &mut cache).unwrap_or_else(|e| panic!("settling step {step}: {e}"));
    }
    let pts = &mut model.grains[0].points;
    pts.v.iter_mut().for_each(|v| *v = Vec2::new(v0, 0.0));
    pts.b.iter_mut().for_each(|b| *b = Mat2::zeros());
    let gravity = Vec2::new(theta.sin(), -theta.cos()) * G;
    let params = StepParams { transfer, gravity, detection, ..StepParams::with_dt(dt) };
    let launch = model.time;
    let (mut samples, mut touching) = (Vec::new(), Vec::new());
    for step in 1..=(time / dt).round() as usize {
        let report = model.step(&params, &mut cache).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let g = &model.grains[0];
        let v = g.momentum().x / g.mass();
        samples.push((model.time - launch, v, -g.angular_velocity() * 0.5 * D));
        touching.push(report.active_contact_nodes > 0);
    }
    Roll { samples, touching }
}

impl Roll {
    /// Mean of (v, ωR) over the samples with t in [from, to].
    fn mean(&self, from: f64, to: f64) -> (f64, f64) {
        let inside: Vec<_> = self.samples.iter().filter(|s| s.0 >= from && s.0 <= to).collect();
        let n = inside.len() as f64;
        inside.iter().fold((0.0, 0.0), |(v, w), s| (v + s.1 / n, w + s.2 / n))
    }

    /// The fraction of the steps with t in [from, to] at which the disk touched nothing.
    fn airborne(&self, from: f64, to: f64) -> f64 {
        let inside: Vec<bool> = self
            .samples
            .iter()
            .zip(&self.touching)
            .filter(|(s, _)| s.0 >= from && s.0 <= to)
            .map(|(_, t)| *t)
            .collect();
        inside.iter().filter(|t| !**t).count() as f64 / inside.len() as f64
    }

    /// Least-squares slope of v(t) over t in [from, to].
    fn acceleration(&self, from: f64, to: f64) -> f64 {
        self.slope(from, to, |s| s.1)
    }

    /// The speed at which sliding stops: where the least-squares line of v(t)
    /// over the sliding phase `sliding` meets that over the rolling phase
    /// `rolling` (each (from, to)).
    fn transition_speed(&self, sliding: (f64, f64), rolling: (f64, f64)) -> f64 {
        let [(a_s, b_s), (a_r, b_r)] = [sliding, rolling].map(|(from, to)| self.line(from, to, |s| s.1));
        let t = (b_r - b_s) / (a_s - a_r);
        a_s * t + b_s
    }

    /// Least-squares slope of ω R (t) over t in [from, to].
    fn spin_acceleration(&self, from: f64, to: f64) -> f64 {
        self.slope(from, to, |s| s.2)
    }

    fn slope(&self, from: f64, to: f64, of: impl Fn(&(f64, f64, f64)) -> f64) -> f64 {
        self.line(from, to, of).0
    }

    /// Least-squares line (slope, intercept) of a quantity against t over [from, to].
    fn line(&self, from: f64, to: f64, of: impl Fn(&(f64, f64, f64)) -> f64) -> (f64, f64) {
        let inside: Vec<(f64, f64)> =
            self.samples.iter().filter(|s| s.0 >= from && s.0 <= to).map(|s| (s.0, of(s))).collect();
        let n = inside.len() as f64;
        let (mt, mv) = inside.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + t / n, b + v / n));
        let (num, den) =
            inside.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + (t - mt) * (v - mv), b + (t - mt).powi(2)));
        (num / den, mv - num / den * mt)
    }
}

/// Resolutions of the rolling studies, cells per diameter.
const RESOLUTIONS: [f64; 3] = [10.0, 20.0, 40.0];

/// The issue's disk (D = 10 mm) launched at v0 = 0.2 m/s without spin on a
/// floor of μ_f = 0.5: friction decelerates it at μ_f g and spins it up at
/// 2 μ_f g (in ω R) until v = ω R, at t = v0 / (3 μ_f g) = 13.6 ms, and it
/// rolls on at 2 v0/3. Measured: v the centre of mass's velocity (momentum
/// over mass), ω the grain's mean angular velocity (`Grain::angular_velocity`);
/// the spin-up over the deceleration is the ratio of least-squares slopes
/// over 1–10 ms (2 for a uniform disk), the final speed the mean over
/// 20–27 ms, printed with the rolling test below for the record.
///
/// The ratio is low at first order in h, and not because of the transfers
/// (FLIP gives the same final speed within 0.3 %): the disk is held by one or
/// two nodes of the floor, and the node that stops the descending front
/// carries the normal force ahead of the centre (0.1–0.7 h ahead at D/h =
/// 20), a torque against the spin: a polygon of side h rolling (contacts at
/// material points on the disk's outline, the next test, lift it). Asserted:
/// each halving of h divides its error by at least 1.6 (first order gives
/// 2), and the Richardson extrapolation of the two finest grids is within
/// the issue's 1 % of 2.
#[test]
fn a_sliding_disk_spins_up_at_twice_its_deceleration_in_the_limit_of_fine_grids() {
    let (v0, mu) = (0.2, 0.5);
    // One thread per resolution: the coarser two run beside the finest, which takes the longest.
    let runs = std::thread::scope(|s| {
        RESOLUTIONS
            .map(|cells| s.spawn(move || roll((APIC, GAP), cells, mu, 0.0, v0, 5e-5, 27e-3)))
            .map(|run| run.join().expect("a rolling run"))
    });
    let ratio = runs.each_ref().map(|r| r.spin_acceleration(1e-3, 10e-3) / -r.acceleration(1e-3, 10e-3));
    let errors = ratio.map(|q| q / 2.0 - 1.0);
    let extrapolated = 2.0 * ratio[2] - ratio[1];
    let speed = runs.each_ref().map(|r| r.mean(20e-3, 27e-3).0 / v0);
    println!(
        "spin-up / deceleration: {:.4}, {:.4}, {:.4} at D/h = 10, 20, 40 (extrapolated {extrapolated:.4}); \
         final speed {:.4}, {:.4}, {:.4} v0 (2/3 = 0.6667)",
        ratio[0], ratio[1], ratio[2], speed[0], speed[1], speed[2]
    );
    for k in 0..2 {
        assert!(errors[k + 1].abs() * 1.6 <= errors[k].abs(), "not first order: {:?}", errors);
    }
    assert!((extrapolated / 2.0 - 1.0).abs() < 0.01, "extrapolated ratio {extrapolated}");
}

/// With the floor's contacts held at material points (`Detection::Point`)
/// the friction force acts on the material that touches, on the arc of the
/// grain's surface that each outer point stands for (`SurfaceArc`), moving
/// with the point's affine motion, instead of at the grid nodes that stop the
/// descending front, and the same disk rolls on at 2 v0/3 from the moment it
/// stops sliding. Measured: the transition speed, where the least-squares line
/// of v(t) over the sliding phase (1–10 ms) meets that over the rolling phase
/// (18–27 ms; the transition is at 13.6 ms), and the final speed, the mean
/// over 20–27 ms, are within the issue's 1 % of 2 v0/3 at every resolution at
/// Δt = 50 µs (measured: −0.72, −0.20, −0.12 % and −0.73, −0.22, −0.13 % at
/// D/h = 10, 20, 40). At the issue's own Δt = 2 µs and D/h = 10 both are
/// −0.73 % (`rolling_records`).
///
/// An elastic disk rolls on without slowing. Its deceleration over 18–27 ms is
/// asserted below 0.002 μ_f g, the scatter a least-squares slope keeps from
/// the normal force's ringing (measured 0.0003, 0.0002, 0.0005 μ_f g). Held at
/// each point's own rim instead (before `SurfaceArc`), the surface was the
/// polygon of the outer ring's N points, whose vertices the velocity-Signorini
/// law stopped one by one as they arrived on the floor, inelastic impacts: a
/// rigid N-gon loses (2/3)(1 − cos 2π/N) of its speed at each vertex, and the
/// disk decelerated at 0.027, 0.0069 and 0.0034 μ_f g (N = 60, 122, 248), hopped
/// over its vertices (in the air in 14 % of the sliding phase's steps at D/h =
/// 10; now none) and ended 1.63, 1.02 and 0.31 % slow. The spin-up over the
/// deceleration (over 1–10 ms, 2 for a uniform disk) reaches the 1 % at D/h =
/// 40 and comes nearer at each halving of h (asserted; measured −2.1, −0.61,
/// −0.43 %). Rolling down 20° with μ_f = 0.2 the disk is within 2 % of (2/3) g
/// sin θ at D/h = 20 (the tolerance of the sliding test below, for the same
/// ringing of the normal force in a least-squares slope) and nearer there than
/// at D/h = 10 (measured: −0.72 and −0.18 %).
#[test]
fn with_point_contacts_a_sliding_disk_ends_rolling_at_two_thirds_of_its_speed() {
    let (v0, mu, theta) = (0.2, 0.5, 20f64.to_radians());
    let runs = std::thread::scope(|s| {
        RESOLUTIONS
            .map(|cells| s.spawn(move || roll((APIC, POINT), cells, mu, 0.0, v0, 5e-5, 27e-3)))
            .map(|run| run.join().expect("a rolling run"))
    });
    let transition = runs.each_ref().map(|r| r.transition_speed((1e-3, 10e-3), (18e-3, 27e-3)) / v0);
    let resistance = runs.each_ref().map(|r| -r.acceleration(18e-3, 27e-3) / (mu * G));
    let speed = runs.each_ref().map(|r| r.mean(20e-3, 27e-3).0 / v0);
    let ratio = runs.each_ref().map(|r| r.spin_acceleration(1e-3, 10e-3) / -r.acceleration(1e-3, 10e-3));
    let reference = 2.0 / 3.0 * G * theta.sin();
    let rolls = [10.0, 20.0]
        .map(|cells| roll((APIC, POINT), cells, 0.2, theta, 0.0, 5e-5, 20e-3).acceleration(2e-3, 20e-3) / reference);
    println!(
        "point contacts, D/h = 10, 20, 40: transition speed {:.4}, {:.4}, {:.4} v0 (0.6667); rolling deceleration \
         {:.4}, {:.4}, {:.4} μ_f g (0); final speed {:.4}, {:.4}, {:.4} v0; spin-up / deceleration {:.4}, {:.4}, \
         {:.4} (2); 20° roll at D/h = 10, 20: {:.4}, {:.4} of (2/3) g sin θ",
        transition[0],
        transition[1],
        transition[2],
        resistance[0],
        resistance[1],
        resistance[2],
        speed[0],
        speed[1],
        speed[2],
        ratio[0],
        ratio[1],
        ratio[2],
        rolls[0],
        rolls[1]
    );
    for (k, cells) in RESOLUTIONS.iter().enumerate() {
        let (v, end) = (transition[k], speed[k]);
        assert!((v * 1.5 - 1.0).abs() < 0.01, "D/h = {cells}: stops sliding at {v} v0");
        assert!((end * 1.5 - 1.0).abs() < 0.01, "D/h = {cells}: rolls on at {end} v0");
        assert!(resistance[k].abs() < 0.002, "D/h = {cells}: rolling deceleration {} μ_f g", resistance[k]);
    }
    let errors = ratio.map(|q| q / 2.0 - 1.0);
    assert!(errors[2].abs() < 0.01, "spin-up / deceleration off 2 by {errors:?}");
    assert!(errors[2].abs() < errors[1].abs() && errors[1].abs() < errors[0].abs(), "not nearer: {errors:?}");
    let roll_errors = rolls.map(|roll| roll - 1.0);
    assert!(roll_errors[1].abs() < 0.02, "rolls at {} of (2/3) g sin θ at D/h = 20", rolls[1]);
    assert!(roll_errors[1].abs() < roll_errors[0].abs(), "not nearer at D/h = 20: {rolls:?}");
}

/// For the record (`cargo test --release --test rotation -- --ignored
/// --nocapture`): the roll down 20° of μ_f = 0.2 (tan θ = 0.36 < 3 μ_f) at
/// D/h = 10, 20, 40, which should be (2/3) g sin θ; the grid's rolling
/// resistance (above) makes it 2–12 % slower, not monotone in h. Then the same
/// spin-up, final speed and roll on quadratic B-splines: smoother shape
/// functions do not remove the rolling resistance of the grid's contact nodes.
/// Then contacts at points at D/h = 10: the issue's Δt = 2 µs beside the
/// test's 50 µs, with the share of the sliding phase spent in the air against
/// a frictionless slide, and the rolling deceleration at 10 µs and on
/// B-splines.
#[test]
#[ignore = "a record, 3 minutes: run with --ignored"]
fn rolling_records() {
    let (v0, mu, theta) = (0.2, 0.2, 20f64.to_radians());
    let reference = 2.0 / 3.0 * G * theta.sin();
    for cells in RESOLUTIONS {
        let rolling = roll((APIC, GAP), cells, mu, theta, 0.0, 5e-5, 20e-3).acceleration(2e-3, 20e-3);
        println!("bilinear, D/h = {cells}: 20° roll {:.4} of (2/3) g sin θ", rolling / reference);
    }
    let bspline = |cells: f64| {
        let h = D / cells;
        Grid::new(Vec2::new(0.37 * h, -0.21 * h), h).with_shape(ShapeFunctions::QuadraticBSpline)
    };
    for cells in RESOLUTIONS {
        let grid = bspline(cells);
        let sliding = roll_on(grid, (APIC, GAP), 0.5, 0.0, v0, 5e-5, 27e-3);
        let ratio = sliding.spin_acceleration(1e-3, 10e-3) / -sliding.acceleration(1e-3, 10e-3);
        let speed = sliding.mean(20e-3, 27e-3).0 / v0;
        let rolling = roll_on(grid, (APIC, GAP), mu, theta, 0.0, 5e-5, 20e-3).acceleration(2e-3, 20e-3);
        println!(
            "quadratic B-spline, D/h = {cells}: spin-up / deceleration {ratio:.4} (2), final speed {speed:.4} v0 \
             (0.6667), 20° roll {:.4} of (2/3) g sin θ",
            rolling / reference
        );
    }
    // The issue's own case, D/h = 10 at Δt = 2 µs, beside the test's 50 µs,
    // with the fraction of the sliding phase's steps (1–10 ms) at which the
    // disk touched nothing; and the same disk sliding on a frictionless floor,
    // which does not turn.
    for dt in [2e-6, 5e-5] {
        let issue = roll((APIC, POINT), 10.0, 0.5, 0.0, v0, dt, 27e-3);
        let frictionless = roll((APIC, POINT), 10.0, 0.0, 0.0, v0, dt, 10e-3);
        println!(
            "point contacts, D/h = 10, {:.0} µs: transition speed {:.4} v0 (0.6667), final speed {:.4} v0, sliding \
             deceleration {:.4} μ_f g (1), spin-up {:.4} × 2 μ_f g (1), in the air {:.0} % of the sliding phase \
             ({:.0} % on a frictionless floor)",
            dt * 1e6,
            issue.transition_speed((1e-3, 10e-3), (18e-3, 27e-3)) / v0,
            issue.mean(20e-3, 27e-3).0 / v0,
            -issue.acceleration(1e-3, 10e-3) / (0.5 * G),
            issue.spin_acceleration(1e-3, 10e-3) / G,
            100.0 * issue.airborne(1e-3, 10e-3),
            100.0 * frictionless.airborne(1e-3, 10e-3),
        );
    }
    // The rolling deceleration of point contacts at D/h = 10 (the test above)
    // with a shorter step and with smoother shape functions.
    for (label, run) in [
        ("bilinear, 10 µs", roll((APIC, POINT), 10.0, 0.5, 0.0, v0, 1e-5, 27e-3)),
        ("quadratic B-spline, 50 µs", roll_on(bspline(10.0), (APIC, POINT), 0.5, 0.0, v0, 5e-5, 27e-3)),
    ] {
        let deceleration = -run.acceleration(18e-3, 27e-3) / (0.5 * G);
        println!("point contacts, D/h = 10, {label}: rolling deceleration {deceleration:.4} μ_f g");
    }
}

/// The disk released at rest on an incline of μ_f = 0.2 (3 μ_f = 0.6) at
/// θ = 40° (tan θ = 0.84) slides at a = g (sin θ − μ_f cos θ), held at the
/// floor's nodes (the gap rule) and at its points: within 2 %
/// (what the normal force's ringing leaves in a least-squares slope over
/// 2–20 ms). Below tan θ = 3 μ_f it should roll; how far the grid's rolling
/// resistance keeps it from (2/3) g sin θ is recorded by `rolling_records`.
#[test]
fn a_disk_on_an_incline_steeper_than_tan_theta_3_mu_slides() {
    let mu = 0.2;
    let slides = 40f64.to_radians();
    let expected = G * (slides.sin() - mu * slides.cos());
    for detection in [GAP, POINT] {
        let a = roll((APIC, detection), 20.0, mu, slides, 0.0, 5e-5, 20e-3).acceleration(2e-3, 20e-3);
        println!("incline 40°, {detection:?}: a = {a:.4} m/s² vs {expected:.4}");
        assert!((a / expected - 1.0).abs() < 0.02, "θ = 40°, {detection:?}: a = {a} m/s², expected {expected}");
    }
}
