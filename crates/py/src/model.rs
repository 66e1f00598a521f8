//! `softgrain._native.Model`: the core's Model, its step parameters and
//! per-grain solver cache, driven one step at a time from Python.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softgrain_core::contact::{Body, ContactNode, Wall};
use softgrain_core::grain::{Grain, PointFields};
use softgrain_core::grid::{Grid, Mat2, Vec2};
use softgrain_core::implicit::{explicit_update, GrainSystem, NewtonParams};
use softgrain_core::material::{Lame, Tensor2};
use softgrain_core::step::{Model, StepParams, REPORT_COUNTS};

use crate::comm::PyComm;
use crate::convert;
use crate::errors::{solver_error, value_error};
use crate::state;

#[pyclass(name = "Model", module = "softgrain._native", unsendable)]
pub struct PyModel {
    model: Model,
    params: StepParams,
    cache: Vec<Option<GrainSystem>>,
    pool: rayon::ThreadPool,
}

fn v2(a: (f64, f64)) -> Vec2 {
    Vec2::new(a.0, a.1)
}

fn array2<'py>(py: Python<'py>, data: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = data.len() / cols;
    Ok(PyArray1::from_vec(py, data).reshape([rows, cols])?.into_any())
}

fn array33<'py>(py: Python<'py>, t: impl Iterator<Item = Tensor2>) -> PyResult<Bound<'py, PyAny>> {
    let mut data = Vec::new();
    for m in t {
        for i in 0..3 {
            for j in 0..3 {
                data.push(m[(i, j)]);
            }
        }
    }
    let n = data.len() / 9;
    Ok(PyArray1::from_vec(py, data).reshape([n, 3, 3])?.into_any())
}

fn mat2_row_major(m: &Mat2) -> [f64; 4] {
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
}

/// How often the thread that started a step runs Python's signal handlers while
/// the step runs: Python runs them only in its main thread, between bytecodes, so
/// without this a signal would wait for the step's end.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// Runs `step` on a thread of `pool` while this one runs Python's signal
/// handlers every `SIGNAL_POLL`. A handler that raises (the run's second
/// signal, `simulation.stop_on_signals`) interrupts the step
/// (`step::interrupt`), which then returns `SolverError::Interrupted` with the
/// model unchanged; its exception comes back beside the step's result. The
/// step is queued on the pool's idle workers rather than on a thread spawned
/// for it: a step of a small grain takes a few hundred µs, of the order of
/// starting a thread.
fn watching_signals<T: Send>(pool: &rayon::ThreadPool, step: impl FnOnce() -> T + Send) -> (T, Option<PyErr>) {
    use std::sync::mpsc::RecvTimeoutError;
    let watched = pool.in_place_scope(|scope| {
        let (done, finished) = std::sync::mpsc::channel();
        scope.spawn(move |_| done.send(step()).expect("the watching thread waits"));
        let mut raised = None;
        loop {
            match finished.recv_timeout(SIGNAL_POLL) {
                Ok(result) => return Some((result, raised)),
                // The step panicked: the scope passes its panic on.
                Err(RecvTimeoutError::Disconnected) => return None,
                Err(RecvTimeoutError::Timeout) if raised.is_none() => {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        softgrain_core::step::interrupt();
                        raised = Some(e);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
            }
        }
    });
    watched.expect("a step that panicked has panicked the scope")
}

/// The integer entries of `Model.step()`'s report, in order: the core's `REPORT_COUNTS`.
#[pyfunction]
pub fn report_counts() -> Vec<&'static str> {
    REPORT_COUNTS.to_vec()
}

#[pymethods]
impl PyModel {
    /// A model on the common grid of spacing `cell_size` (m), origin (0, 0),
    /// solved with `threads` threads (0: all cores).
    #[new]
    #[pyo3(signature = (cell_size, threads=0))]
    fn new(cell_size: f64, threads: usize) -> PyResult<Self> {
        if !(cell_size > 0.0 && cell_size.is_finite()) {
            return Err(value_error("cell_size must be a positive finite number"));
        }
        let pool =
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| value_error(e.to_string()))?;
        Ok(PyModel {
            model: Model::new(Grid::new(Vec2::zeros(), cell_size), Vec::new(), Vec::new()),
            params: StepParams::with_dt(1e-7),
            cache: Vec::new(),
            pool,
        })
    }

    /// Adds a disk grain, its points laid out in `layout` ("rings" or
    /// "lattice"), of material number `material_id` (for the pair
    /// friction), moving at `velocity` and spinning at `angular_velocity`
    /// (rad/s, about its centre of mass, carried as `configure`'s transfer
    /// carries it: call that first); returns its index.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (center, diameter, layout, points_per_cell, density, velocity, model, lam, mu, material_id=0, angular_velocity=0.0))]
    fn add_disk(
        &mut self,
        center: (f64, f64),
        diameter: f64,
        layout: &str,
        points_per_cell: usize,
        density: f64,
        velocity: (f64, f64),
        model: &str,
        lam: f64,
        mu: f64,
        material_id: usize,
        angular_velocity: f64,
    ) -> PyResult<usize> {
        let m = convert::MATERIAL_MODEL.parse(model)?(Lame { lambda: lam, mu });
        let (c, v, h) = (v2(center), v2(velocity), self.model.grid.h);
        let mut grain = convert::POINT_LAYOUT.parse(layout)?(c, diameter, h, points_per_cell, density, v, m);
        grain.material_id = material_id;
        if angular_velocity != 0.0 {
            grain.spin(angular_velocity, &self.model.grid, self.params.transfer);
        }
        self.model.add_grain(grain).map_err(|e| value_error(e.to_string()))
    }

    fn add_wall(&mut self, name: String, point: (f64, f64), normal: (f64, f64), velocity: (f64, f64), friction: f64) {
        // A unit normal: the schema has normalised it (`config.schema._normalised`).
        let n = v2(normal);
        debug_assert!((n.norm() - 1.0).abs() < 1e-12, "wall {name}'s normal {n:?} is not a unit vector");
        self.model.walls.push(Wall { name, point: v2(point), normal: n, velocity: v2(velocity), friction });
    }

    /// Coulomb coefficients between grains by material number: a symmetric
    /// square table (missing entries are 0).
    fn set_friction(&mut self, table: Vec<Vec<f64>>) -> PyResult<()> {
        self.model.set_friction(table).map_err(|e| value_error(e.to_string()))
    }

    /// Sets the step parameters (see the scenario's [solver] and [time]).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (dt, coupling, detection, anti_locking, tol_displacement, tol_energy, tol_residual, max_iterations, reuse_contraction, contact_tol, contact_max_iterations, pic_fraction, gravity, max_cell_fraction, normal="pair", integrator="dynamic", theta=1.0, transfer="flip", shape_functions="bilinear"))]
    fn configure(
        &mut self,
        dt: f64,
        coupling: &str,
        detection: &str,
        anti_locking: &str,
        tol_displacement: f64,
        tol_energy: f64,
        tol_residual: f64,
        max_iterations: usize,
        reuse_contraction: f64,
        contact_tol: f64,
        contact_max_iterations: usize,
        pic_fraction: f64,
        gravity: (f64, f64),
        max_cell_fraction: f64,
        normal: &str,
        integrator: &str,
        theta: f64,
        transfer: &str,
        shape_functions: &str,
    ) -> PyResult<()> {
        if !(0.5..=1.0).contains(&theta) {
            return Err(value_error(format!("time.theta = {theta} is not in [0.5, 1]")));
        }
        let shape = convert::SHAPE_FUNCTIONS.parse(shape_functions)?;
        if shape != self.model.grid.shape && !self.model.grains.is_empty() {
            return Err(value_error("the shape functions are set before the grains are added".to_string()));
        }
        self.model.grid.shape = shape;
        self.params = StepParams {
            dt,
            newton: NewtonParams { tol_displacement, tol_energy, tol_residual, max_iterations, reuse_contraction },
            contact_tol,
            contact_max_iterations,
            coupling: convert::COUPLING.parse(coupling)?,
            detection: convert::DETECTION.parse(detection)?,
            normal: convert::NORMAL.parse(normal)?,
            kinematics: convert::ANTI_LOCKING.parse(anti_locking)?,
            integrator: convert::INTEGRATOR.parse(integrator)?,
            theta,
            transfer: convert::TRANSFER.parse(transfer)?(pic_fraction),
            gravity: v2(gravity),
            max_cell_fraction,
            ..StepParams::with_dt(dt)
        };
        Ok(())
    }

    /// Sets Δt of the next steps (s; the adaptive step of the Python loop);
    /// `give_up_on_stall`: a failed step will be retried at a smaller Δt, so a
    /// stalling contact iteration fails at once.
    #[pyo3(signature = (dt, give_up_on_stall=false))]
    fn set_dt(&mut self, dt: f64, give_up_on_stall: bool) -> PyResult<()> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(value_error(format!("dt must be finite and > 0, got {dt}")));
        }
        self.params.dt = dt;
        self.params.give_up_on_stall = give_up_on_stall;
        Ok(())
    }

    /// Makes this model rank `rank`'s part of a run distributed by `owner`
    /// (the rank of each grain): the other ranks' grains drop their points.
    /// Call it after building the model and after `restore`.
    fn set_partition(&mut self, owner: Vec<usize>, rank: usize) -> PyResult<()> {
        self.model.set_partition(owner, rank).map_err(value_error)?;
        self.cache.clear();
        Ok(())
    }

    /// One step; returns its report as a dict (identical on every rank but
    /// for `timings`, this rank's). With `comm` (softgrain.parallel.MpiComm:
    /// `rank`, `size`, `exchange`, `allgather`) it is a collective step of
    /// every rank. Raises softgrain.errors.SolverError; on the ranks where
    /// the step did not fail, the message starts "another rank failed".
    #[pyo3(signature = (comm=None))]
    fn step<'py>(&mut self, py: Python<'py>, comm: Option<Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let mut comm = match comm {
            Some(c) => Some(PyComm {
                rank: c.getattr("rank")?.extract()?,
                size: c.getattr("size")?.extract()?,
                object: c.unbind(),
            }),
            None => None,
        };
        if let Some(c) = &comm {
            if self.model.rank() != c.rank {
                return Err(value_error(format!("rank {} has no partition: call set_partition first", c.rank)));
            }
        }
        let (model, params, cache, pool) = (&mut self.model, &self.params, &mut self.cache, &self.pool);
        let (result, signal) = py.detach(|| {
            watching_signals(pool, || match comm.as_mut() {
                Some(c) => model.step_on(params, cache, c),
                None => model.step(params, cache),
            })
        });
        // A signal handler that raised (a second SIGINT, or Python's default
        // KeyboardInterrupt) stops the run at once, whether or not the step got to its end.
        if let Some(e) = signal {
            return Err(e);
        }
        let report = result.map_err(|e| solver_error(py, e))?;
        let d = PyDict::new(py);
        for (name, count) in REPORT_COUNTS.iter().zip(report.counts()) {
            d.set_item(name, count)?;
        }
        d.set_item("largest_move", report.largest_move)?;
        d.set_item("stable_dt", report.stable_dt)?;
        let t = PyDict::new(py);
        t.set_item("transfers", report.timings.transfers)?;
        t.set_item("assembly", report.timings.assembly)?;
        t.set_item("factorisation", report.timings.factorisation)?;
        t.set_item("solve", report.timings.solve)?;
        t.set_item("contact", report.contact_seconds)?;
        t.set_item("communication", report.comm_seconds)?;
        d.set_item("timings", t)?;
        let forces: Vec<f64> = report.wall_forces.iter().flat_map(|f| [f.x, f.y]).collect();
        d.set_item("wall_forces", array2(py, forces, 2)?)?;
        Ok(d)
    }

    /// Wall time (s) of `repeats` explicit updates (stress, P2G, G2P) of a
    /// copy of grain `grain` with the same kernels: the benchmark's yardstick.
    fn time_explicit_update(&self, py: Python<'_>, grain: usize, dt: f64, repeats: usize) -> PyResult<f64> {
        let mut g = self.model.grains.get(grain).ok_or_else(|| value_error("no such grain"))?.clone();
        let grid = self.model.grid;
        Ok(py.detach(|| {
            let start = std::time::Instant::now();
            for _ in 0..repeats {
                explicit_update(&mut g, &grid, dt);
            }
            start.elapsed().as_secs_f64()
        }))
    }

    #[getter]
    fn time(&self) -> f64 {
        self.model.time
    }

    #[getter]
    fn step_count(&self) -> u64 {
        self.model.step
    }

    #[getter]
    fn n_grains(&self) -> usize {
        self.model.grains.len()
    }

    /// Current volume of all grains, Σ J V⁰ over every point (m² per unit
    /// thickness): cheap, for stop conditions checked every step.
    fn grain_volume(&self) -> f64 {
        self.model.grains.iter().map(Grain::volume).sum()
    }

    /// Each grain's current volume Σ J V⁰ (0 for other ranks' grains).
    fn grain_volumes(&self) -> Vec<f64> {
        self.model.grains.iter().map(Grain::volume).collect()
    }

    /// Each grain's centre of mass (n, 2) m, `Grain::center` (NaN for another
    /// rank's grains, whose points are not here).
    fn grain_centers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let xs: Vec<f64> = self.model.grains.iter().flat_map(|g| <[f64; 2]>::from(g.center())).collect();
        array2(py, xs, 2)
    }

    /// Displacement of each wall along its inward normal since t = 0 (m).
    fn wall_displacements(&self) -> Vec<f64> {
        self.model.walls.iter().map(|w| w.displacement(self.model.time)).collect()
    }

    /// Each wall's point at time `t` (s), (W, 2) m: `Wall::point_at`.
    fn wall_points<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyAny>> {
        let xy: Vec<f64> = self.model.walls.iter().map(|w| w.point_at(t)).flat_map(|p| [p.x, p.y]).collect();
        array2(py, xy, 2)
    }

    /// Everything a checkpoint needs beyond the scenario: the core's `State`
    /// (`crates/py/src/state.rs` says its arrays), this rank's part under MPI;
    /// `restore` takes it back.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state::to_dict(py, &self.model.state())
    }

    /// Restores `state()` onto a model built from the same scenario; a
    /// mismatch (grain or point counts, array sizes, a corrupt contact) is a
    /// ValueError and leaves the model as it was.
    fn restore(&mut self, state: &Bound<'_, PyDict>) -> PyResult<()> {
        self.model.restore(&state::from_dict(state)?).map_err(|e| value_error(e.to_string()))?;
        self.cache.clear();
        Ok(())
    }

    /// The contact nodes of the last step that carry f_n > 0, ordered by
    /// (α, β, node): `alpha`; `beta_grain` (−1 for a wall) and `beta_wall`
    /// (−1 for a grain); `node` (common-grid position, m; a wall's point
    /// contact's material point's position, and a pair's at the start of the
    /// step, since the point may be β's, which another rank moves); `normal` (from β
    /// to α); `f_n`, `f_t` and `force` = f_n n + f_t t, all on α (N/m).
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (cs, grid): (Vec<&ContactNode>, _) = (self.model.own_contacts().collect(), &self.model.grid);
        let d = PyDict::new(py);
        d.set_item("alpha", PyArray1::from_vec(py, cs.iter().map(|c| c.alpha as i64).collect()))?;
        let beta = |grain: bool| -> Vec<i64> {
            cs.iter()
                .map(|c| match (c.beta, grain) {
                    (Body::Grain(b), true) | (Body::Wall(b), false) => b as i64,
                    _ => -1,
                })
                .collect()
        };
        d.set_item("beta_grain", PyArray1::from_vec(py, beta(true)))?;
        d.set_item("beta_wall", PyArray1::from_vec(py, beta(false)))?;
        let vec2 = |f: &dyn Fn(&softgrain_core::contact::ContactNode) -> Vec2| -> Vec<f64> {
            cs.iter()
                .flat_map(|c| {
                    let v = f(c);
                    [v.x, v.y]
                })
                .collect()
        };
        let site = |c: &ContactNode| c.position(&self.model.grains[c.alpha], grid);
        d.set_item("node", array2(py, vec2(&site), 2)?)?;
        d.set_item("normal", array2(py, vec2(&|c| c.normal), 2)?)?;
        d.set_item("force", array2(py, vec2(&|c| c.force()), 2)?)?;
        d.set_item("f_n", PyArray1::from_vec(py, cs.iter().map(|c| c.f_n).collect()))?;
        d.set_item("f_t", PyArray1::from_vec(py, cs.iter().map(|c| c.f_t).collect()))?;
        Ok(d)
    }

    /// Every material point of every grain, concatenated grain by grain;
    /// `contact_force` is the last step's contact force shared out to the
    /// points by mass (it sums to each grain's contact force); `B` the
    /// affine velocity (zero under FLIP); `angular_velocity` the mean
    /// angular velocity of the point's grain (`Grain::angular_velocity`).
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let grains = &self.model.grains;
        let each = |f: &dyn Fn(&Grain, usize) -> f64| -> Vec<f64> {
            grains.iter().flat_map(|g| (0..g.points.len()).map(move |p| f(g, p))).collect()
        };
        let d = PyDict::new(py);
        let ids: Vec<i64> =
            grains.iter().enumerate().flat_map(|(i, g)| std::iter::repeat_n(i as i64, g.points.len())).collect();
        d.set_item("grain_id", PyArray1::from_vec(py, ids))?;
        let xs: Vec<f64> = grains.iter().flat_map(|g| g.points.x.iter().flat_map(|x| [x.x, x.y])).collect();
        d.set_item("x", array2(py, xs, 2)?)?;
        let vs: Vec<f64> = grains.iter().flat_map(|g| g.points.v.iter().flat_map(|v| [v.x, v.y])).collect();
        d.set_item("v", array2(py, vs, 2)?)?;
        let bs: Vec<f64> = grains.iter().flat_map(|g| g.points.b.iter().flat_map(mat2_row_major)).collect();
        let n = bs.len() / 4;
        d.set_item("B", PyArray1::from_vec(py, bs).reshape([n, 2, 2])?)?;
        // A grain of another rank has no points, so its NaN ω is repeated for none.
        let spins: Vec<f64> =
            grains.iter().flat_map(|g| std::iter::repeat_n(g.angular_velocity(), g.points.len())).collect();
        d.set_item("angular_velocity", PyArray1::from_vec(py, spins))?;
        d.set_item("F", array33(py, grains.iter().flat_map(|g| g.points.f.iter().copied()))?)?;
        let fields: Vec<PointFields> =
            grains.iter().flat_map(|g| (0..g.points.len()).map(move |p| g.point_fields(p))).collect();
        let field = |f: fn(&PointFields) -> f64| PyArray1::from_vec(py, fields.iter().map(f).collect());
        d.set_item("cauchy_stress", array33(py, fields.iter().map(|f| f.cauchy))?)?;
        d.set_item("second_piola", array33(py, fields.iter().map(|f| f.second_piola))?)?;
        d.set_item("green_lagrange", array33(py, fields.iter().map(|f| f.green_lagrange))?)?;
        d.set_item("J", field(|f| f.jacobian))?;
        d.set_item("gamma_eq", field(|f| f.equivalent_strain))?;
        d.set_item("vol0", PyArray1::from_vec(py, each(&|g, p| g.points.vol0[p])))?;
        d.set_item("mass", PyArray1::from_vec(py, each(&|g, p| g.points.mass[p])))?;
        let fc: Vec<f64> = self
            .model
            .point_contact_forces(&self.cache)
            .into_iter()
            .flat_map(|g| g.into_iter().flat_map(|f| [f.x, f.y]))
            .collect();
        d.set_item("contact_force", array2(py, fc, 2)?)?;
        d.set_item("energy_density", field(|f| f.energy_density))?;
        Ok(d)
    }
}
