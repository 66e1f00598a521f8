//! The core's one error type: every failure carries what a user needs to act.

use std::fmt;

/// One Newton iteration of a grain: ‖R^k‖, ‖Δu^k‖ and the criteria of eq. (16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonRecord {
    pub residual_norm: f64,
    pub increment_norm: f64,
    pub c1: f64,
    pub c2: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SolverError {
    /// Newton did not meet eq. (16) and the residual guard within the cap.
    NewtonNotConverged { grain: usize, history: Vec<NewtonRecord> },
    /// J = det F ≤ 0 at a material point even after backtracking the increment.
    NonPositiveJacobian { grain: usize, point: usize, jacobian: f64 },
    /// A NaN or infinity appeared in the named quantity.
    NotFinite { grain: usize, quantity: &'static str },
    /// The sparse factorisation failed (Cholesky and LU).
    Factorisation { grain: usize, message: String },
    /// The coupled contact iteration did not converge; history of the contact
    /// residual (the larger of the relative force change and violation).
    ContactNotConverged { history: Vec<f64> },
    /// The damped contact update found no rise of the dual function along
    /// an ascent direction at its shortest step (`Model::coupled_iteration`):
    /// the grains' incremental problems under fixed contact forces are not
    /// convex at this Δt.
    NoDualAscent { updates: usize },
    /// The damped contact update with friction found no decrease of the
    /// natural residual along its update at its shortest step: the stick,
    /// slip and separation of the contact nodes change too much within one
    /// update at this Δt.
    NoResidualDecrease { updates: usize },
    /// A material point would move more than `limit` cells in the step (the
    /// MPM CFL rule); the step is not committed.
    StepTooLarge { largest_move: f64, limit: f64 },
    /// The step failed on these other ranks (they report why).
    OtherRank { ranks: Vec<usize> },
    /// Moving data between ranks failed.
    Communication { message: String },
    /// The caller asked the step to stop at once (`step::interrupt`); the
    /// model is as it was before the step.
    Interrupted,
}

/// Passes of a contact iteration's history shown at its start and at its end.
const CONTACT_HISTORY_SHOWN: usize = 5;

impl fmt::Display for SolverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolverError::NewtonNotConverged { grain, history } => {
                write!(f, "Newton did not converge for grain {grain} in {} iterations (‖R‖, C1, C2):", history.len())?;
                for (k, r) in history.iter().enumerate() {
                    write!(f, "\n  {:>3}: {:.3e} {:.3e} {:.3e}", k + 1, r.residual_norm, r.c1, r.c2)?;
                }
                write!(f, "\nreduce time.dt, or raise solver.newton_max_iterations")
            }
            SolverError::NonPositiveJacobian { grain, point, jacobian } => write!(
                f,
                "J = det F = {jacobian:.3e} <= 0 at material point {point} of grain {grain}: \
                 the grain is inverted; reduce time.dt or refine discretisation.cell_size"
            ),
            SolverError::NotFinite { grain, quantity } => {
                write!(f, "{quantity} of grain {grain} is not finite (NaN or inf); reduce time.dt")
            }
            SolverError::Factorisation { grain, message } => {
                write!(f, "the tangent of grain {grain} could not be factorised: {message}")
            }
            SolverError::ContactNotConverged { history } => {
                write!(
                    f,
                    "contact iteration did not converge in {} iterations (contact residual per pass",
                    history.len()
                )?;
                // A long history is a stall: its start and end say how it got there.
                let shown: Vec<usize> = if history.len() <= 2 * CONTACT_HISTORY_SHOWN {
                    (0..history.len()).collect()
                } else {
                    (0..CONTACT_HISTORY_SHOWN).chain(history.len() - CONTACT_HISTORY_SHOWN..history.len()).collect()
                };
                if shown.len() < history.len() {
                    write!(f, ", the first and last {CONTACT_HISTORY_SHOWN}")?;
                }
                write!(f, "):")?;
                for (n, &k) in shown.iter().enumerate() {
                    if n > 0 && k != shown[n - 1] + 1 {
                        write!(f, "\n  ...")?;
                    }
                    write!(f, "\n  {:>3}: {:.3e}", k + 1, history[k])?;
                }
                write!(f, "\nreduce time.dt or raise solver.contact_max_iterations")
            }
            SolverError::NoDualAscent { updates } => write!(
                f,
                "the contact update could not raise the dual function after {updates} updates, \
                 though its gradient says it must: at this Δt the grains' incremental problems \
                 under fixed contact forces are not convex; reduce time.dt"
            ),
            SolverError::NoResidualDecrease { updates } => write!(
                f,
                "the contact update could not lower the frictional contact residual after {updates} \
                 updates: at this Δt the contact nodes change between sticking, slipping and \
                 separating within one update; reduce time.dt"
            ),
            SolverError::StepTooLarge { largest_move, limit } => write!(
                f,
                "a material point would move {largest_move:.4e} cells in this step, more than \
                 time.max_cell_fraction = {limit}; reduce time.dt (or time.dt_min, so that the step \
                 can be retried at half), or allow more with time.max_cell_fraction"
            ),
            SolverError::OtherRank { ranks } => write!(f, "another rank failed: the step failed on rank(s) {ranks:?}"),
            SolverError::Communication { message } => write!(f, "communication between ranks failed: {message}"),
            SolverError::Interrupted => write!(f, "interrupted: the step was stopped before its end"),
        }
    }
}

impl std::error::Error for SolverError {}
