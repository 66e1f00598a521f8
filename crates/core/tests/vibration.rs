//! Free vibration: the period of a bar's fundamental mode and of a disk's
//! breathing mode, each converging at the order its discretisation has.
//!
//! ## The bar
//!
//! Reference: a free–free bar of length L in plane strain with λ = 0 has no
//! Poisson coupling (σ_yy = 2μ ε_yy = 0 with ε_yy = 0 on the free lateral
//! faces), so a motion u_x(x, t) uniform over the width is an exact 1D
//! solution with P-wave modulus λ + 2μ = 2μ: c = sqrt(2μ/ρ), and the
//! fundamental mode u = U cos(πx/L) sin(ωt) has the period T = 2L/c.
//!
//! The discrete error is known a priori, which sets the tolerance. With
//! k = π/L and N cells of size h:
//! - the 2×2 points per cell sit at the sub-cell centres (h/4, 3h/4), a
//!   midpoint rule that is exact for the element stiffness of this motion
//!   (∂N/∂x is constant along x), and the lumped masses make the grid a
//!   free–free lumped-mass chain, whose mode cos(k x_i) is exact with
//!   ω_h = (2c/h) sin(kh/2) (period +(kh)²/24);
//! - FLIP with P2G: the grid increment is carried back to the grid next step
//!   through the point-integrated mass matrix, w_{n+1} = w_n + S (v_{n+1} − w_n)
//!   with S = M_L⁻¹ M_P, M_P = Σ_p m_p N_i N_j. With the points at h/4 and
//!   3h/4 of a cell the element's M_P is (m_e/16)[[5, 3], [3, 5]], so the
//!   eigenvalue of S on that mode is s = (5 + 3 cos kh)/8 (the same at the
//!   half-mass free ends; the exact consistent mass would give (2 + cos kh)/3).
//!   The nodal momentum w thus receives only s of each force impulse:
//!   ω_eff ≈ √s ω_h (period +3(kh)²/32);
//! - backward Euler on the nodes: x_{n+1} = x_n + Δt v_{n+1},
//!   v_{n+1} = w_n − Δt ω_h² x_{n+1}, w_{n+1} = w_n − s Δt ω_h² x_{n+1}.
//!   The phase φ per step of this 2×2 map gives the discrete period 2πΔt/φ,
//!   which contains all three effects (+0.37 % for N = 20, 200 steps per
//!   period; the amplitude decays by 1/sqrt(1 + ω²Δt²) per step, which does not
//!   move zero crossings).
//!
//! The measured period must agree with that discrete prediction to 0.01 %
//! (zero crossings interpolated linearly between steps, exact at the
//! inflection up to O((ωΔt)³) ≈ 3e-5 T; higher modes excited by the P2G of
//! the initial field are O((kh)²) smaller), and with the continuum T to 1 %
//! (the 0.37 % above plus margin; 5 % would already be met with N = 10; N = 20
//! cells along the bar, 2 across). Refined at a fixed Courant number, every error
//! above is O(h²): the error against the continuum must fall at order ≥ 1.8.
//!
//! ## The disk
//!
//! The single grain's own convergence order (the §6.1 tests compare with
//! solutions the grain does not converge to: tests/verification/
//! test_single_grain.py says why). Reference: a free disk of radius R in plane
//! strain has the axisymmetric mode u_r = U J1(kr) sin(ωt), ω = k c_p,
//! c_p = sqrt((λ + 2μ)/ρ), whose traction-free rim,
//! σ_rr = (λ + 2μ) ∂u_r/∂r + λ u_r/r = 0 at r = R, fixes kR as the first root of
//! (λ + 2μ) x J0(x) = 2μ J1(x) (for λ = 0, J1'(x) = 0: x = 1.841 183 781,
//! Abramowitz & Stegun table 9.5, which the test checks its Bessel series
//! against). The Bessel functions are summed here from their power series.
//!
//! Quadratic B-splines, the rings layout (the default, its points exactly
//! tiling the disk), λ = 3 MPa, μ = 1.5 MPa, linear elastic at strain
//! amplitude 1e-3, the disk off the grid's nodes by (0.3, 0.2) h, refined at a
//! fixed Courant number (10 D/h steps a period). Every error is O(h²): the
//! B-spline interpolation and the point quadrature of an integrand whose ∇N is
//! continuous across cell edges (Steffen, Kirby & Berzins, IJNME 76, 2008),
//! the FLIP round trip, and
//! backward Euler's period error (ωΔt)²/3 at fixed Courant. Measured
//! T/T_exact − 1 = 3.66, 0.902, 0.237 % at D/h = 10, 20, 40, orders 2.02 and
//! 1.93 (λ = 0 and 100 MPa, other offsets, and the lattice layout read 1.86–1.96
//! from D/h = 20 to 40). The test asserts order ≥ 1.8 at both refinements, as
//! for the bar: 0.13 below this case's 1.93, and far above a first-order
//! error, which would read about 1. Bilinear shape functions have one: on the
//! rings layout they read 1.20 and 0.43 here (2.79, 1.22, 0.90 %), the
//! quadrature error of points whose ∇N jumps at the cell edges between them.
//! It also asserts the error at D/h = 40 below 0.5 %, twice the measured.

mod common;

use common::*;
use softgrain_core::grain::Grain;
use softgrain_core::grid::{Grid, ShapeFunctions, Vec2};
use softgrain_core::step::{Model, StepParams};

/// Period and amplitude decay per period of the nodal map (x, w) ↦ (x', w')
/// of the θ-method (`GrainSystem::theta`; θ = 1 is backward Euler) with the
/// FLIP round-trip factor s (module docs), for the mode's ω² and a = ω²Δt²:
/// x' = x + Δt (θ v' + (1 − θ) w), v' = w − Δt ω² (θ x' + (1 − θ) x),
/// w' = w + s (v' − w), solved for x' = ((1 − θ(1 − θ)a) x + Δt w)/(1 + θ²a).
/// Its eigenvalues have the modulus √det and the phase φ below; the period
/// is 2πΔt/φ, and an amplitude falls by det^(π/φ) over it.
fn discrete_map(omega: f64, s: f64, dt: f64, theta: f64) -> (f64, f64) {
    let a = (omega * dt).powi(2);
    let (c1, c2) = ((1.0 - theta * (1.0 - theta) * a) / (1.0 + theta * theta * a), dt / (1.0 + theta * theta * a));
    let (w1, w2) = (-s * omega * omega * dt * (theta * c1 + 1.0 - theta), 1.0 - s * a * theta * c2 / dt);
    let (trace, det) = (c1 + w2, c1 * w2 - c2 * w1);
    let phase = (4.0 * det - trace * trace).sqrt().atan2(trace);
    (2.0 * std::f64::consts::PI * dt / phase, det.powf(std::f64::consts::PI / phase))
}

/// The times at which `signal` of the model's grain changes sign over 1.6
/// periods of `steps_per_period` steps of `dt` with θ = `theta`
/// (interpolated linearly between steps), each with the signal's slope across
/// the step there and the middle of that step; solved with tight Newton
/// tolerances.
fn zero_crossings(
    model: &mut Model,
    (dt, theta): (f64, f64),
    steps_per_period: f64,
    signal: impl Fn(&Grain) -> f64,
) -> Vec<(f64, f64, f64)> {
    let p = StepParams { newton: tight_newton(), theta, ..params(dt) };
    let mut cache = Vec::new();
    let (mut prev, mut crossings) = (0.0, Vec::new());
    for n in 1..=(1.6 * steps_per_period) as usize {
        model.step(&p, &mut cache).expect("vibration step");
        let e = signal(&model.grains[0]);
        if n > 1 && prev * e < 0.0 {
            crossings.push((dt * ((n - 1) as f64 + prev / (prev - e)), (e - prev) / dt, dt * (n as f64 - 0.5)));
        }
        prev = e;
    }
    crossings
}

struct Measured {
    /// Period from the zero crossings of ℓ(t) − ℓ₀, the discrete prediction
    /// and the continuum 2L/c (s).
    measured: f64,
    discrete: f64,
    continuum: f64,
    /// The amplitude's decay over that period, from the ratio of ℓ's slopes
    /// across the steps of the first and third crossings (over the time
    /// between those steps), and the discrete prediction.
    decay: f64,
    discrete_decay: f64,
}

/// A bar of `n_cells` × 2 cells (h = 2 mm, L = N h), λ = 0, μ = 1.5 MPa,
/// started in its fundamental mode and run for 1.6 periods with θ = `theta`.
fn bar(n_cells: usize, steps_per_period: f64, theta: f64) -> Measured {
    let (h, width_cells, mu) = (2e-3, 2, 1.5e6);
    let l = n_cells as f64 * h;
    let c = (2.0 * mu / RHO).sqrt();
    let period = 2.0 * l / c;
    let dt = period / steps_per_period;
    let mut grain = block([0, 0], n_cells, width_cells, h, 2, RHO, linear_elastic(0.0, mu));
    // Strain amplitude v0/c = 1e-3: linear, and points move ~1e-5 m ≪ h.
    let v0 = 1e-3 * c;
    for (x, v) in grain.points.x.iter().zip(grain.points.v.iter_mut()) {
        *v = Vec2::new(v0 * (std::f64::consts::PI * x.x / l).cos(), 0.0);
    }
    // ℓ: mean x of the last column of points minus that of the first.
    let x0 = grain.points.x.clone();
    let length = |g: &Grain| {
        let dx = 0.5 * h;
        let (mut left, mut right, mut nl, mut nr) = (0.0, 0.0, 0.0, 0.0);
        for (x0, x) in x0.iter().zip(&g.points.x) {
            if x0.x < dx {
                left += x.x;
                nl += 1.0;
            } else if x0.x > l - dx {
                right += x.x;
                nr += 1.0;
            }
        }
        right / nr - left / nl
    };
    let length0 = length(&grain);
    let mut model = Model::new(Grid::new(Vec2::zeros(), h), vec![grain], vec![]);
    // The ends first move inwards: ℓ − ℓ₀ ∝ −sin(ωt), zero at T/2, T, 3T/2.
    let crossings = zero_crossings(&mut model, (dt, theta), steps_per_period, |g| length(g) - length0);
    assert_eq!(crossings.len(), 3, "N = {n_cells}: zero crossings of ℓ − ℓ₀: {crossings:?}");
    let kh = std::f64::consts::PI / n_cells as f64;
    let omega = 2.0 * c / h * (0.5 * kh).sin();
    let (discrete, discrete_decay) = discrete_map(omega, (5.0 + 3.0 * kh.cos()) / 8.0, dt, theta);
    let measured = crossings[2].0 - crossings[0].0;
    let decay = (crossings[2].1 / crossings[0].1).powf(measured / (crossings[2].2 - crossings[0].2));
    Measured { measured, discrete, continuum: period, decay, discrete_decay }
}

/// N = 10, 20, 40 cells along the bar at 10 N steps per period (fixed
/// Courant number c Δt/h = 0.2).
#[test]
fn free_free_bar_fundamental_period_converges_at_second_order() {
    let t0 = std::time::Instant::now();
    let mut errors = Vec::new();
    for n in [10, 20, 40] {
        let m = bar(n, 10.0 * n as f64, 1.0);
        let err = m.measured / m.continuum - 1.0;
        let err_discrete = m.measured / m.discrete - 1.0;
        println!(
            "bar {n} × 2 cells, Δt = T/{}: T = {:.6e} s; 2L/c = {:.6e} s (error {:+.3} %); \
             discrete prediction {:.6e} s (error {:+.4} %)",
            10 * n,
            m.measured,
            m.continuum,
            100.0 * err,
            m.discrete,
            100.0 * err_discrete
        );
        assert!(
            err_discrete.abs() < 1e-4,
            "N = {n}: period {:.6e} vs discrete prediction {:.6e}",
            m.measured,
            m.discrete
        );
        if n == 20 {
            assert!(err.abs() < 1e-2, "N = 20: period {:.6e} vs 2L/c = {:.6e}", m.measured, m.continuum);
        }
        errors.push(err.abs());
    }
    let order = (errors[1] / errors[2]).log2();
    println!("observed order (N = 20 → 40): {order:.2} ({:?})", t0.elapsed());
    assert!(order >= 1.8, "period error converges at order {order:.2}: {errors:?}");
}

/// The θ-method (`GrainSystem::theta`) on the bar of N = 20 cells at 40
/// steps a period (ωΔt = 0.16), where its damping and period error are
/// large enough to tell θ = 1, 0.6 and ½ apart: a period 1.05, 0.46 and
/// 0.44 % above the continuum's and an amplitude that falls to 0.61, 0.91
/// and 0.999 of itself over a period (`discrete_map`). Each run must match
/// its own map's period to 0.02 % (linear interpolation of a crossing errs
/// by up to (ωΔt)²/6 of a step there, 1e-4 of the period, and the modes the
/// initial field excites besides add the 0.01 % of the test above) and its
/// decay to 1 % (a slope across a step is that at the step's middle to
/// (ωΔt)²/24 = 1e-3, and the two steps' errors cancel in the ratio but for
/// what their offsets from the crossings change).
#[test]
fn theta_method_bar_period_and_decay_match_its_discrete_map() {
    for theta in [1.0, 0.6, 0.5] {
        let m = bar(20, 40.0, theta);
        println!(
            "θ = {theta}: T = {:.6e} s, predicted {:.6e} s, 2L/c = {:.6e} s; decay over a period {:.4}, predicted {:.4}",
            m.measured, m.discrete, m.continuum, m.decay, m.discrete_decay
        );
        let (period_error, decay_error) = (m.measured / m.discrete - 1.0, m.decay / m.discrete_decay - 1.0);
        assert!(period_error.abs() < 2e-4, "θ = {theta}: period off its map's by {:.4} %", 100.0 * period_error);
        assert!(
            decay_error.abs() < 1e-2,
            "θ = {theta}: decay {:.4} against its map's {:.4}",
            m.decay,
            m.discrete_decay
        );
    }
}

/// J_n(x) from its power series Σ_m (−1)^m (x/2)^(2m+n) / (m! (m+n)!), to
/// round-off for the |x| < 4 used here (40 terms).
fn bessel_j(n: i32, x: f64) -> f64 {
    let mut term = (0.5 * x).powi(n) / (1..=n).map(f64::from).product::<f64>();
    let mut sum = 0.0;
    for m in 0..40 {
        sum += term;
        let m = f64::from(m);
        term *= -0.25 * x * x / ((m + 1.0) * (m + 1.0 + f64::from(n)));
    }
    sum
}

/// kR of a free disk's breathing mode: the first root of
/// (λ + 2μ) x J0(x) = 2μ J1(x) (module docs), by bisection.
fn breathing_root(lambda: f64, mu: f64) -> f64 {
    let rim_stress = |x: f64| (lambda + 2.0 * mu) * x * bessel_j(0, x) - 2.0 * mu * bessel_j(1, x);
    let (mut lo, mut hi) = (0.5, 3.8);
    assert!(rim_stress(lo) > 0.0 && rim_stress(hi) < 0.0, "no root of the rim condition in [{lo}, {hi}]");
    while hi - lo > 1e-14 {
        let mid = 0.5 * (lo + hi);
        if rim_stress(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The breathing period of a disk (D = 20 mm, rings layout, quadratic
/// B-splines, h = D / `cells`, linear elastic λ = 3 MPa, μ = 1.5 MPa) started
/// in its mode at strain amplitude 1e-3, from the zero crossings of its polar
/// moment Σ m |x − c|² about its initial value (∝ sin ωt), and the exact one.
fn disk(cells: usize) -> (f64, f64) {
    let (d, lambda, mu) = (0.02, 3e6, 1.5e6);
    let h = d / cells as f64;
    let k = breathing_root(lambda, mu) / (0.5 * d);
    let c = ((lambda + 2.0 * mu) / RHO).sqrt();
    let period = 2.0 * std::f64::consts::PI / (k * c);
    let steps_per_period = 10.0 * cells as f64;
    let center = Vec2::new(0.5 * d + 0.3 * h, 0.5 * d + 0.2 * h);
    let mut grain = Grain::disk_rings(center, d, h, 2, RHO, Vec2::zeros(), linear_elastic(lambda, mu));
    let v0 = 1e-3 * c;
    for (x, v) in grain.points.x.iter().zip(grain.points.v.iter_mut()) {
        let r = x - center;
        *v = r * (v0 * bessel_j(1, k * r.norm()) / r.norm());
    }
    let moment = |g: &Grain| {
        let c = g.center();
        g.points.x.iter().zip(&g.points.mass).map(|(x, m)| m * (x - c).norm_squared()).sum::<f64>()
    };
    let moment0 = moment(&grain);
    let mut grid = Grid::new(Vec2::zeros(), h);
    grid.shape = ShapeFunctions::QuadraticBSpline;
    let mut model = Model::new(grid, vec![grain], vec![]);
    let dt = period / steps_per_period;
    let crossings = zero_crossings(&mut model, (dt, 1.0), steps_per_period, |g| moment(g) - moment0);
    assert_eq!(crossings.len(), 3, "D/h = {cells}: zero crossings of the polar moment: {crossings:?}");
    (crossings[2].0 - crossings[0].0, period)
}

/// D/h = 10, 20, 40 at 10 D/h steps a period; the module docs give the bounds' reasons.
#[test]
fn free_disk_breathing_period_converges_at_second_order_with_b_splines() {
    let x = breathing_root(0.0, 1.5e6);
    assert!((x - 1.841_183_781).abs() < 1e-9, "J1'(x) = 0 at x = {x}, tabulated 1.841183781");
    let t0 = std::time::Instant::now();
    let mut errors = Vec::new();
    for cells in [10, 20, 40] {
        let (measured, exact) = disk(cells);
        let err = measured / exact - 1.0;
        println!("disk, D/h = {cells}: T = {measured:.6e} s, exact {exact:.6e} s (error {:+.3} %)", 100.0 * err);
        errors.push(err.abs());
    }
    let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    println!("observed orders (D/h = 10 → 20 → 40): {orders:.2?} ({:?})", t0.elapsed());
    assert!(orders.iter().all(|&p| p >= 1.8), "breathing period error converges at orders {orders:.2?}: {errors:?}");
    assert!(errors[2] < 5e-3, "D/h = 40: breathing period off by {:.3} %", 100.0 * errors[2]);
}
