//! The damped contact update of the compliance coupling
//! (`Model::coupled_iteration`): without friction the dual function of the
//! contact forces rises at every accepted update, with friction the natural
//! residual falls, the properties its convergence rests on.

mod common;

use common::*;
use softgrain_core::contact::Detection;
use softgrain_core::grid::Vec2;
use softgrain_core::step::{Model, StepParams, StepReport};

/// The nine-disk compression of these tests with Coulomb coefficient
/// `friction` and Newton capped at `cap` iterations, from Δt = 20 µs to
/// 1.2 ms, each failed step retried at half its Δt: `check` sees the model
/// before each committed step, the step's report and its parameters.
fn capped_compression(friction: f64, cap: usize, mut check: impl FnMut(&Model, &StepReport, &StepParams)) {
    let mut model = hex_stack(3, 3, 3e-3, 6.0, friction, 5e-5);
    let (mut cache, mut dt) = (Vec::new(), 2e-5);
    while model.time < 1.2e-3 - 1e-12 {
        let mut params = StepParams { give_up_on_stall: true, detection: Detection::Gap, ..StepParams::with_dt(dt) };
        params.newton.max_iterations = cap;
        let before = model.clone();
        match model.step(&params, &mut cache) {
            Ok(report) => check(&before, &report, &params),
            Err(_) if dt > 2e-5 / 16.0 => {
                dt *= 0.5;
                continue;
            }
            Err(e) => panic!("cap {cap}: t = {:.4e} s at Δt = {dt:.1e} s: {e}", model.time),
        }
        dt = 2e-5;
    }
}

/// Nine frictionless disks (D = 3 mm, h = D/6, λ = 3 MPa) in a box whose top
/// wall comes down at 2 m/s, stepped from Δt = 20 µs (the compaction study's
/// largest step) for 1.2 ms, into compression; a step that fails is retried
/// from the unchanged model at half its Δt, as a run does.
///
/// Reference: the Armijo condition the damping enforces at every accepted
/// update, g(f_{k+1}) ≥ g(f_k) + c θ ∇g·(f̂ − f_k) with ∇g·(f̂ − f_k) > 0, so g
/// never falls by more than its own rounding, 1e3 ε of the size of its terms
/// (which the step reports beside g); where the damping cannot raise g the
/// step fails (`NoDualAscent`) and is retried. The test only says something if the
/// iteration takes several updates in some steps: it asserts that too.
#[test]
fn the_dual_function_rises_at_every_accepted_contact_update() {
    let mut model = hex_stack(3, 3, 3e-3, 6.0, 0.0, 5e-5);
    let mut cache = Vec::new();
    let (mut updates, mut retries, mut worst) = (0, 0, f64::INFINITY);
    let mut dt = 2e-5;
    while model.time < 1.2e-3 - 1e-12 {
        let params = StepParams { give_up_on_stall: true, detection: Detection::Gap, ..StepParams::with_dt(dt) };
        let report = match model.step(&params, &mut cache) {
            Ok(report) => report,
            Err(e) if dt > 2e-5 / 16.0 => {
                println!("t = {:.4e} s: retried at Δt = {:.1e} s: {e}", model.time, 0.5 * dt);
                (dt, retries) = (0.5 * dt, retries + 1);
                continue;
            }
            Err(e) => panic!("t = {:.4e} s at Δt = {dt:.1e} s: {e}", model.time),
        };
        for w in report.dual.windows(2) {
            let ((g0, s0), (g1, s1)) = (w[0], w[1]);
            let rise = (g1 - g0) / (1e3 * f64::EPSILON * (s0 + s1));
            worst = worst.min(rise);
            assert!(rise >= -1.0, "t = {:.4e} s: g fell from {g0:e} to {g1:e} (scales {s0:e}, {s1:e})", model.time);
        }
        updates = updates.max(report.dual.len());
        dt = 2e-5;
    }
    println!("most updates in a step: {updates}; retries: {retries}; smallest rise: {worst:.3e} × g's rounding");
    assert!(updates >= 3, "no step needed more than {updates} contact updates: the test checks nothing");
}

/// The same compression with Newton capped at 6 to 12 iterations, so that
/// grains fail to solve under some trial forces of the damped update: each
/// such trial is backtracked like one that does not raise g (g is unknown
/// where a grain has no solution), and the steps still converge at
/// Δt = 20 µs or a retry below it, with g rising along every step's accepted
/// updates. Reference: the same Armijo bound as above. Which trials fail
/// depends on the cap and on the trajectory, so the test sums the backtracked
/// trials over four caps and asserts that the path was taken at all (else it
/// checks nothing).
#[test]
fn a_trial_under_which_a_grain_cannot_solve_is_backtracked() {
    let mut backtracked = 0;
    for cap in [6, 8, 10, 12] {
        let mut here = 0;
        capped_compression(0.0, cap, |model, report, _| {
            for w in report.dual.windows(2) {
                let ((g0, s0), (g1, s1)) = (w[0], w[1]);
                let floor = -1e3 * f64::EPSILON * (s0 + s1);
                assert!(g1 - g0 >= floor, "cap {cap}: t = {:.4e} s: g fell from {g0:e} to {g1:e}", model.time);
            }
            here += report.unsolvable_trials;
        });
        println!("Newton capped at {cap}: {here} trials backtracked because a grain could not solve");
        backtracked += here;
    }
    assert!(backtracked > 0, "no grain failed under a trial: the test checks nothing");
}

/// The same compression with Newton capped at 6 and 8 iterations, so that
/// some steps' first solve fails under the last step's forces: the warm
/// start is then halved until every grain solves (`WarmStart`), instead of
/// the step failing. Reference: the contact forces maximise g, which is
/// strictly concave here, so where the iteration starts does not change
/// where it ends; each such step's wall forces are those of the same step
/// from the same state with Newton allowed 200 iterations (whose first
/// solve holds under the whole warm start), to 1e-5 of the largest wall
/// force: each of the two iterations stops once an update changes the
/// forces by less than the contact tolerance (1e-6), which leaves them
/// within 1e-6/(1 − q) of the solution for a contraction q, ten times the
/// tolerance for q up to 0.9. Where the uncapped step itself fails from
/// the same state (at t = 1.06 ms with Newton capped at 8 it does, with the
/// sweeps stopped early or not: Newton on grain 3 does not converge in 200
/// iterations), there is no reference; such states are counted and
/// printed. Asserts that the path was taken and compared
/// (else it checks nothing).
#[test]
fn a_warm_start_a_grain_cannot_solve_under_is_weakened() {
    let (mut compared, mut worst, mut unsolved) = (0, 0.0f64, 0);
    for cap in [6, 8] {
        capped_compression(0.0, cap, |before, report, params| {
            if report.weakened_warm_starts == 0 {
                return;
            }
            let (mut reference, mut uncapped) = (before.clone(), params.clone());
            uncapped.newton.max_iterations = 200;
            let expected = match reference.step(&uncapped, &mut Vec::new()) {
                Ok(expected) => expected,
                Err(e) => {
                    println!("cap {cap}: t = {:.4e} s: no reference, the uncapped step fails: {e}", before.time);
                    unsolved += 1;
                    return;
                }
            };
            assert_eq!(expected.weakened_warm_starts, 0, "the uncapped first solve holds");
            let largest = expected.wall_forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
            for (got, want) in report.wall_forces.iter().zip(&expected.wall_forces) {
                let off = (got - want).norm() / largest;
                worst = worst.max(off);
                assert!(off <= 1e-5, "cap {cap}: t = {:.4e} s: wall force {got} against {want}", before.time);
            }
            compared += 1;
        });
    }
    println!(
        "steps whose warm start was weakened: {compared} compared, {unsolved} without a reference; largest \
         wall-force difference: {worst:.2e} of the largest"
    );
    assert!(compared > 0, "no first solve failed under its warm start: the test checks nothing");
}

/// The same compression with friction μ_f = 0.3 at every contact (grains and
/// walls): the damped update's merit is then the natural residual ψ of the
/// contact problem, and Armijo's condition ψ_{k+1} ≤ (1 − c θ) ψ_k makes it
/// fall at every accepted update (reference: that bound, c θ > 0). The wall
/// forces are sums of node forces inside Coulomb's cone, so each wall's
/// tangential force is at most μ_f times its normal force (to round-off).
/// Asserts that some step took several updates (else it checks nothing).
#[test]
fn with_friction_the_contact_residual_falls_at_every_accepted_update() {
    let mu = 0.3;
    let mut model = hex_stack(3, 3, 3e-3, 6.0, mu, 5e-5);
    let normals: Vec<Vec2> = model.walls.iter().map(|w| w.normal).collect();
    let mut cache = Vec::new();
    let (mut updates, mut retries, mut steps, mut dt) = (0, 0, 0, 2e-5);
    while model.time < 1.2e-3 - 1e-12 {
        let params = StepParams { give_up_on_stall: true, detection: Detection::Gap, ..StepParams::with_dt(dt) };
        let report = match model.step(&params, &mut cache) {
            Ok(report) => report,
            Err(e) if dt > 2e-5 / 16.0 => {
                println!(
                    "t = {:.4e} s: retried at Δt = {:.1e} s: {}",
                    model.time,
                    0.5 * dt,
                    e.to_string().lines().next().unwrap_or("")
                );
                (dt, retries) = (0.5 * dt, retries + 1);
                continue;
            }
            Err(e) => panic!("t = {:.4e} s at Δt = {dt:.1e} s: {e}", model.time),
        };
        for w in report.contact_residuals.windows(2) {
            assert!(w[1] < w[0], "t = {:.4e} s: ψ rose from {:e} to {:e}", model.time, w[0], w[1]);
        }
        for (f, n) in report.wall_forces.iter().zip(&normals) {
            let (f_n, f_t) = (f.dot(n).abs(), (f - n * f.dot(n)).norm());
            assert!(
                f_t <= mu * f_n * (1.0 + 1e-9) + 1e-12,
                "t = {:.4e} s: wall force {f} outside the cone",
                model.time
            );
        }
        updates = updates.max(report.contact_residuals.len());
        steps += 1;
        dt = 2e-5;
    }
    println!("{steps} steps, {retries} retries; most accepted updates in a step: {updates}");
    assert!(updates >= 3, "no step needed more than {updates} contact updates: the test checks nothing");
}

/// Every grain solves under a trial even where another grain fails, so what
/// the next trial starts from does not depend on how far the thread pool had
/// got: the compression with Newton capped at 6, run twice, takes the same
/// steps with the same wall forces bit for bit. (When the solves stopped at
/// the first failure, three runs of the same binary backtracked 34, 35 and 36
/// trials at this cap.)
#[test]
fn a_trial_a_grain_cannot_solve_under_leaves_no_trace_of_the_thread_schedule() {
    let record = || {
        let mut out = Vec::new();
        capped_compression(0.0, 6, |model, report, params| {
            out.push((model.time, params.dt, report.unsolvable_trials, report.wall_forces.clone()))
        });
        out
    };
    assert_eq!(record(), record());
}

/// Without friction the compliance update's Gauss–Seidel sweeps stop once
/// they change the forces by less than 1e-2 of the last update's change
/// (`StepParams::sweep_forcing`) instead of solving each linearised problem
/// to 1e-12 of the largest force: that changes the path to the contact
/// solution, not the solution. Reference: each committed step of the
/// frictionless compression redone from the same state with every update
/// solved to 1e-12 (`sweep_forcing` = 0); their wall forces agree to 1e-5 of
/// the largest, the tolerance of
/// `a_warm_start_a_grain_cannot_solve_under_is_weakened`, for its reason:
/// both iterations stop once an update changes the forces by less than 1e-6,
/// within 1e-6/(1 − q) of the solution for a contraction q. With friction
/// (μ_f = 0.3) the merit's descent needs the exact Newton step, and the two
/// must be the same bit for bit. Asserts that the early stop changed
/// something without friction (else the test checks nothing). The two
/// coefficients are two tests, so that the harness runs them side by side.
#[test]
fn sweeps_that_stop_early_reach_the_same_contact_solution() {
    early_sweeps_against_exact(0.0);
}

/// With friction: see `sweeps_that_stop_early_reach_the_same_contact_solution`.
#[test]
fn with_friction_sweeps_that_stop_early_reach_the_same_contact_solution() {
    early_sweeps_against_exact(0.3);
}

/// The compression with Coulomb coefficient `friction`, each committed step
/// against the same step with exact sweeps (see the tests above).
fn early_sweeps_against_exact(friction: f64) {
    let (mut worst, mut changed, mut solves) = (0.0f64, 0, [0, 0]);
    capped_compression(friction, 25, |before, report, params| {
        let exact = StepParams { sweep_forcing: 0.0, ..*params };
        let expected = before.clone().step(&exact, &mut Vec::new()).expect("the step with exact sweeps");
        let largest = expected.wall_forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
        for (got, want) in report.wall_forces.iter().zip(&expected.wall_forces) {
            let off = (got - want).norm() / largest.max(f64::MIN_POSITIVE);
            worst = worst.max(off);
            assert!(off <= 1e-5, "μ_f = {friction}: t = {:.4e} s: wall force {got} against {want}", before.time);
        }
        changed += usize::from(report.wall_forces != expected.wall_forces);
        solves[0] += report.contact_iterations;
        solves[1] += expected.contact_iterations;
    });
    println!(
        "μ_f = {friction}: grain solves {} (exact sweeps: {}); steps whose wall forces moved: {changed}; \
         largest difference {worst:.2e} of the largest wall force",
        solves[0], solves[1]
    );
    if friction > 0.0 {
        assert_eq!(changed, 0, "with friction the sweeps stopped early");
    } else {
        assert!(changed > 0, "stopping the sweeps early changed nothing: the test checks nothing");
    }
}
