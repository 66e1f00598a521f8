//! One time step of the coupled MPM–CD scheme, phase by phase (paper §2, §4):
//! P2G → detect contacts → { grain Newton ⇄ contact update } → G2P.
//!
//! A step either succeeds and commits the new state, or fails and leaves the
//! model exactly as it was (the last good state can still be saved).

use std::collections::HashMap;

use rayon::prelude::*;

use crate::contact::{
    delassus, detect_grain_contacts, detect_wall_contacts, project, Body, ContactNode, ContactNormal, Detection, Wall,
};
use crate::error::SolverError;
use crate::grain::Grain;
use crate::grid::{Grid, NodeIndex, Vec2};
use crate::implicit::{GrainSystem, Kinematics, NewtonParams, Timings};
use std::time::Instant;

/// How contact forces are updated between grain solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// The paper's local relations (eqs. 6–7) with the lumped nodal masses.
    /// Converges only while Δt is far below the elastic time of the
    /// lightest contact node; slow or stalled where a node holds a sliver
    /// of mass.
    Paper,
    /// Each grain's condensed compliance (`contact::delassus`).
    Delassus,
}

/// Parameters of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Δt (s).
    pub dt: f64,
    pub newton: NewtonParams,
    /// Contact criterion: the relative change of the forces and the relative
    /// violation of the Signorini and Coulomb conditions are both below it
    /// (`Model::update_contacts`).
    pub contact_tol: f64,
    pub contact_max_iterations: usize,
    pub coupling: Coupling,
    pub detection: Detection,
    /// Normal of a grain–grain contact: per node or per pair.
    pub normal: ContactNormal,
    /// Standard or F-bar point kinematics.
    pub kinematics: Kinematics,
    /// PIC share of the velocity update (0 = FLIP).
    pub pic_fraction: f64,
    /// Body force per unit mass (m/s²).
    pub gravity: Vec2,
}

impl StepParams {
    /// The core's defaults (those of the scenario schema) with step `dt`.
    pub fn with_dt(dt: f64) -> StepParams {
        StepParams {
            dt,
            newton: NewtonParams::default(),
            contact_tol: 1e-6,
            contact_max_iterations: 500,
            coupling: Coupling::Delassus,
            detection: Detection::Gap,
            normal: ContactNormal::Pair,
            kinematics: Kinematics::FBar,
            pic_fraction: 0.0,
            gravity: Vec2::zeros(),
        }
    }
}

/// What a successful step measured.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Newton iterations of the step: per contact iteration, the largest
    /// count over grains (the critical path), summed over contact iterations.
    pub newton_iterations: usize,
    /// Grain solves in the coupled iteration (1 when the warm start holds).
    pub contact_iterations: usize,
    /// Potential contact nodes of the step (the size of the contact problem).
    pub contact_nodes: usize,
    /// Contact nodes carrying f_n > 0.
    pub active_contact_nodes: usize,
    /// Pairs of bodies (grain–grain and grain–wall) with at least one contact
    /// node carrying f_n > 0.
    pub active_contacts: usize,
    /// The grain–grain ones among them (Z = 2 × this / grains).
    pub grain_contacts: usize,
    /// Force exerted by the grains on each wall (N per unit thickness).
    pub wall_forces: Vec<Vec2>,
    /// Time of the grain-solver phases, summed over grains (s).
    pub timings: Timings,
    /// Time of contact detection and contact updates (s).
    pub contact_seconds: f64,
}

type ContactKey = (usize, Body, NodeIndex);

/// Grains, walls and the common grid: all state needed to continue a run.
#[derive(Debug, Clone)]
pub struct Model {
    pub grid: Grid,
    pub grains: Vec<Grain>,
    pub walls: Vec<Wall>,
    pub time: f64,
    pub step: u64,
    /// The contact nodes of the last step that carry f_n > 0, in key order:
    /// the contact network, and the warm start of the next step.
    pub contacts: Vec<ContactNode>,
    /// Coulomb coefficient of two grains by their materials' `material_id`
    /// (symmetric; missing entries are 0).
    pub friction: Vec<Vec<f64>>,
}

impl Model {
    pub fn new(grid: Grid, grains: Vec<Grain>, walls: Vec<Wall>) -> Model {
        Model { grid, grains, walls, time: 0.0, step: 0, contacts: Vec::new(), friction: Vec::new() }
    }

    /// Coulomb coefficient between grains `a` and `b`.
    pub fn pair_friction(&self, a: usize, b: usize) -> f64 {
        let (i, j) = (self.grains[a].material_id, self.grains[b].material_id);
        self.friction.get(i).and_then(|row| row.get(j)).copied().unwrap_or(0.0)
    }

    /// Advances the model by one step of `params.dt`.
    pub fn step(
        &mut self,
        params: &StepParams,
        cache: &mut Vec<Option<GrainSystem>>,
    ) -> Result<StepReport, SolverError> {
        let dt = params.dt;
        let mut systems = self.prepare(cache, params.kinematics);
        let start = Instant::now();
        let mut contacts = self.detect(&systems, params);
        let f_ext: Vec<Vec<Vec2>> =
            systems.iter().map(|s| s.mass.iter().map(|m| params.gravity * *m).collect()).collect();
        let mut contact_seconds = crate::implicit::since(start);
        systems.par_iter_mut().for_each(|s| s.predict(dt));
        let (newton_iterations, contact_iterations) =
            self.coupled_iteration(&mut systems, &mut contacts, &f_ext, params, &mut contact_seconds)?;
        self.grains
            .par_iter_mut()
            .zip(systems.par_iter_mut())
            .for_each(|(g, s)| s.update_points(g, dt, params.pic_fraction));
        let mut report = self.report(&contacts, newton_iterations, contact_iterations);
        report.contact_seconds = contact_seconds;
        for s in systems.iter() {
            report.timings += s.timings;
        }
        contacts.retain(|c| c.f_n > 0.0);
        self.contacts = contacts;
        self.time += dt;
        self.step += 1;
        *cache = systems.into_iter().map(Some).collect();
        Ok(report)
    }

    /// The last step's contact force on each material point of each grain
    /// (`GrainSystem::to_points`); zero before the first step or when the
    /// cache does not hold the last step's systems (after a restart).
    pub fn point_contact_forces(&self, cache: &[Option<GrainSystem>]) -> Vec<Vec<Vec2>> {
        let systems: Option<Vec<&GrainSystem>> = cache.iter().map(Option::as_ref).collect();
        match systems {
            Some(systems) if systems.len() == self.grains.len() && !self.contacts.is_empty() => {
                let nodal = nodal_contact_forces(&systems, &self.contacts);
                self.grains.iter().zip(&systems).zip(&nodal).map(|((g, s), f)| s.to_points(g, f)).collect()
            }
            _ => self.grains.iter().map(|g| vec![Vec2::zeros(); g.points.len()]).collect(),
        }
    }

    /// Every potential contact node (grain–grain and grain–wall) in key
    /// order, with the forces of the last step where it was active.
    fn detect(&self, systems: &[GrainSystem], params: &StepParams) -> Vec<ContactNode> {
        let (dt, detection) = (params.dt, params.detection);
        let friction = |a: usize, b: usize| self.pair_friction(a, b);
        let mut contacts = detect_grain_contacts(&self.grains, systems, (detection, params.normal), dt, &friction);
        contacts.extend(detect_wall_contacts(
            &self.grains,
            systems,
            &self.walls,
            &self.grid,
            detection,
            dt,
            self.time + dt,
        ));
        contacts.sort_by_key(ContactNode::key);
        let warm: HashMap<ContactKey, (f64, f64)> = self.contacts.iter().map(|c| (c.key(), (c.f_n, c.f_t))).collect();
        for c in contacts.iter_mut() {
            if let Some(&(f_n, f_t)) = warm.get(&c.key()) {
                (c.f_n, c.f_t) = (f_n, f_t);
            }
        }
        contacts
    }

    /// P2G for every grain, reusing last step's symbolic factorisations.
    fn prepare(&self, cache: &mut Vec<Option<GrainSystem>>, kinematics: Kinematics) -> Vec<GrainSystem> {
        cache.resize_with(self.grains.len(), || None);
        let previous: Vec<Option<GrainSystem>> = cache.iter_mut().map(Option::take).collect();
        self.grains
            .par_iter()
            .zip(previous.into_par_iter())
            .enumerate()
            .map(|(g, (grain, prev))| GrainSystem::new(g, grain, &self.grid, prev).with_kinematics(kinematics, grain))
            .collect()
    }

    /// The paper's scheme: grains solve with the current contact forces, then
    /// every contact force is updated from the relative velocities (eqs. 6–7),
    /// until the forces stop changing. Returns (Newton, contact) iterations.
    fn coupled_iteration(
        &self,
        systems: &mut [GrainSystem],
        contacts: &mut [ContactNode],
        f_ext: &[Vec<Vec2>],
        params: &StepParams,
        contact_seconds: &mut f64,
    ) -> Result<(usize, usize), SolverError> {
        let (mut newton, mut history) = (0, Vec::new());
        loop {
            let f_c = nodal_contact_forces(systems, contacts);
            let counts: Vec<usize> = systems
                .par_iter_mut()
                .zip(self.grains.par_iter())
                .zip(f_ext.par_iter().zip(f_c.par_iter()))
                .map(|((s, g), (fe, fc))| s.solve(g, params.dt, fe, fc, &params.newton).map(|h| h.len()))
                .collect::<Result<_, _>>()?;
            newton += counts.into_iter().max().unwrap_or(0);
            let start = Instant::now();
            let change = self.update_contacts(systems, contacts, params)?;
            *contact_seconds += crate::implicit::since(start);
            history.push(change);
            if change <= params.contact_tol {
                return Ok((newton, history.len()));
            }
            if history.len() >= params.contact_max_iterations {
                return Err(SolverError::ContactNotConverged { history });
            }
        }
    }

    /// Applies the contact update to every contact node; returns the larger
    /// of the relative change of the forces, ‖Δf‖ / max(‖f‖, f_floor), and
    /// the relative violation of the Signorini and Coulomb conditions by the
    /// current forces and velocities, ‖f − proj(f − (m*/Δt) v)‖ / max(‖f‖,
    /// f_floor): the natural residual of eqs. (6–7), zero exactly when the
    /// graphs of Fig. 2 hold (for the paper's coupling it is the change
    /// itself; for the compliance update it checks the linearised solution
    /// against the true grain solve). The floor, (ε_R/contact_tol) Σ S_g with
    /// S_g the size of grain g's Newton residual terms, makes a change that
    /// Newton's own residual guard (ε_R S_g) cannot resolve count as none: it
    /// stops the iteration on round-off forces at nodes that barely touch.
    /// Forces are only replaced when the change exceeds `contact_tol`, so the
    /// committed forces are exactly those the grains last saw and the grains'
    /// momentum balances the reported wall forces.
    fn update_contacts(
        &self,
        systems: &mut [GrainSystem],
        contacts: &mut [ContactNode],
        params: &StepParams,
    ) -> Result<f64, SolverError> {
        let (dt, tol) = (params.dt, params.contact_tol);
        let v_rel: Vec<Vec2> = contacts
            .iter()
            .map(|c| {
                let v_alpha = systems[c.alpha].end_velocity(c.alpha_node, dt);
                let v_beta = match c.beta {
                    Body::Wall(w) => self.walls[w].velocity,
                    Body::Grain(b) => systems[b].end_velocity(c.beta_node.expect("grain β has a node"), dt),
                };
                v_alpha - v_beta
            })
            .collect();
        let local: Vec<(f64, f64)> = contacts
            .iter()
            .zip(&v_rel)
            .map(|(c, v)| project(c.f_n, c.f_t, v.dot(&c.normal), v.dot(&c.tangent), c.reduced_mass, dt, c.friction))
            .collect();
        let proposed = match params.coupling {
            Coupling::Paper => local.clone(),
            Coupling::Delassus => delassus::solve(systems, contacts, &v_rel, dt)?,
        };
        let floor = params.newton.tol_residual / tol * systems.iter().map(|s| s.force_scale()).sum::<f64>();
        let relative = |forces: &[(f64, f64)]| {
            let (mut d2, mut f2) = (0.0, 0.0);
            for (c, (f_n, f_t)) in contacts.iter().zip(forces) {
                d2 += (f_n - c.f_n).powi(2) + (f_t - c.f_t).powi(2);
                f2 += f_n * f_n + f_t * f_t;
            }
            if d2 == 0.0 {
                0.0
            } else {
                d2.sqrt() / f2.sqrt().max(floor).max(f64::MIN_POSITIVE)
            }
        };
        let change = relative(&proposed).max(relative(&local));
        if change > tol {
            for (c, (f_n, f_t)) in contacts.iter_mut().zip(proposed) {
                (c.f_n, c.f_t) = (f_n, f_t);
            }
        }
        Ok(change)
    }

    fn report(&self, contacts: &[ContactNode], newton_iterations: usize, contact_iterations: usize) -> StepReport {
        let mut wall_forces = vec![Vec2::zeros(); self.walls.len()];
        for c in contacts {
            if let Body::Wall(w) = c.beta {
                wall_forces[w] -= c.force();
            }
        }
        let mut pairs: Vec<(usize, Body)> =
            contacts.iter().filter(|c| c.f_n > 0.0).map(|c| (c.alpha, c.beta)).collect();
        pairs.dedup();
        StepReport {
            newton_iterations,
            contact_iterations,
            contact_nodes: contacts.len(),
            active_contact_nodes: contacts.iter().filter(|c| c.f_n > 0.0).count(),
            active_contacts: pairs.len(),
            grain_contacts: pairs.iter().filter(|(_, b)| matches!(b, Body::Grain(_))).count(),
            wall_forces,
            timings: Timings::default(),
            contact_seconds: 0.0,
        }
    }
}

/// Contact force on each active node of each grain: +f on α, −f on β.
fn nodal_contact_forces<S: std::borrow::Borrow<GrainSystem>>(
    systems: &[S],
    contacts: &[ContactNode],
) -> Vec<Vec<Vec2>> {
    let mut f: Vec<Vec<Vec2>> = systems.iter().map(|s| vec![Vec2::zeros(); s.borrow().nodes.len()]).collect();
    for c in contacts {
        f[c.alpha][c.alpha_node] += c.force();
        if let (Body::Grain(b), Some(nb)) = (c.beta, c.beta_node) {
            f[b][nb] -= c.force();
        }
    }
    f
}
