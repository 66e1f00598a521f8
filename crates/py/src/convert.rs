//! The scenario's named choices and the core values they select, one table
//! each: `Model` converts with them, and the schema takes its allowed values
//! from them (`choices()`, read by python/softgrain/config/schema.py), so a name is
//! written down once between the scenario and the core.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use softgrain_core::contact::{ContactNormal, Detection};
use softgrain_core::grain::{Grain, Transfer};
use softgrain_core::grid::{ShapeFunctions, Vec2};
use softgrain_core::implicit::{Integrator, Kinematics};
use softgrain_core::material::{Lame, LinearElastic, Material, NeoHookean, SaintVenantKirchhoff};
use softgrain_core::step::{Coupling, StepParams};

use crate::errors::value_error;

/// A scenario key whose value names one of `options`, in the order the
/// schema lists them.
pub struct Choice<T: 'static> {
    pub key: &'static str,
    options: &'static [(&'static str, T)],
}

impl<T: Copy> Choice<T> {
    /// The value `name` selects; a ValueError naming the key and the
    /// allowed names otherwise (validation has refused such a name before).
    pub fn parse(&self, name: &str) -> PyResult<T> {
        match self.options.iter().find(|(n, _)| *n == name) {
            Some((_, value)) => Ok(*value),
            None => Err(value_error(format!("{} = {name:?} is not one of {}", self.key, self.names().join(", ")))),
        }
    }

    fn names(&self) -> Vec<&'static str> {
        self.options.iter().map(|(n, _)| *n).collect()
    }

    /// The name of the first option `is` holds for: the core's default as the scenario names it.
    fn name_where(&self, is: impl Fn(&T) -> bool) -> &'static str {
        self.options.iter().find(|(_, value)| is(value)).map(|(n, _)| *n).expect("the core's default has a name")
    }
}

/// `Grain::disk` or `Grain::disk_rings`: a disk's material points.
pub type Layout = fn(Vec2, f64, f64, usize, f64, Vec2, Material) -> Grain;

pub const MATERIAL_MODEL: Choice<fn(Lame) -> Material> = Choice {
    key: "material.model",
    options: &[
        ("linear_elastic", |l| Material::LinearElastic(LinearElastic(l))),
        ("saint_venant_kirchhoff", |l| Material::SaintVenantKirchhoff(SaintVenantKirchhoff(l))),
        ("neo_hookean", |l| Material::NeoHookean(NeoHookean(l))),
    ],
};
pub const INTEGRATOR: Choice<Integrator> = Choice {
    key: "time.integrator",
    options: &[("dynamic", Integrator::Dynamic), ("quasi_static", Integrator::QuasiStatic)],
};
pub const COUPLING: Choice<Coupling> =
    Choice { key: "solver.coupling", options: &[("delassus", Coupling::Delassus), ("paper", Coupling::Paper)] };
pub const DETECTION: Choice<Detection> = Choice {
    key: "solver.contact_detection",
    options: &[("gap", Detection::Gap), ("node", Detection::Node), ("point", Detection::Point)],
};
pub const NORMAL: Choice<ContactNormal> =
    Choice { key: "solver.contact_normal", options: &[("pair", ContactNormal::Pair), ("node", ContactNormal::Node)] };
pub const POINT_LAYOUT: Choice<Layout> = Choice {
    key: "discretisation.point_layout",
    options: &[("rings", Grain::disk_rings as Layout), ("lattice", Grain::disk as Layout)],
};
/// FLIP carries its PIC fraction (`discretisation.pic_fraction`).
pub const TRANSFER: Choice<fn(f64) -> Transfer> = Choice {
    key: "discretisation.transfer",
    options: &[("flip", |pic_fraction| Transfer::Flip { pic_fraction }), ("apic", |_| Transfer::Apic)],
};
pub const ANTI_LOCKING: Choice<Kinematics> = Choice {
    key: "discretisation.anti_locking",
    options: &[("fbar", Kinematics::FBar), ("none", Kinematics::Standard)],
};
pub const SHAPE_FUNCTIONS: Choice<ShapeFunctions> = Choice {
    key: "discretisation.shape_functions",
    options: &[("bilinear", ShapeFunctions::Bilinear), ("quadratic_bspline", ShapeFunctions::QuadraticBSpline)],
};

/// `softgrain._native.step_defaults()`: the core's default of each scenario key
/// that `StepParams` (`StepParams::with_dt`) or the grid (`ShapeFunctions::default`) carries,
/// by key, a choice by its name: the schema's defaults are these, so that they
/// are written once.
#[pyfunction]
pub fn step_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let p = StepParams::with_dt(1.0);
    let d = PyDict::new(py);
    d.set_item(INTEGRATOR.key, INTEGRATOR.name_where(|v| *v == p.integrator))?;
    d.set_item(COUPLING.key, COUPLING.name_where(|v| *v == p.coupling))?;
    d.set_item(DETECTION.key, DETECTION.name_where(|v| *v == p.detection))?;
    d.set_item(NORMAL.key, NORMAL.name_where(|v| *v == p.normal))?;
    d.set_item(ANTI_LOCKING.key, ANTI_LOCKING.name_where(|v| *v == p.kinematics))?;
    let Transfer::Flip { pic_fraction } = p.transfer else { unreachable!("the core's default transfer is FLIP") };
    d.set_item(TRANSFER.key, TRANSFER.name_where(|make| make(pic_fraction) == p.transfer))?;
    d.set_item("discretisation.pic_fraction", pic_fraction)?;
    let shape = ShapeFunctions::default();
    d.set_item(SHAPE_FUNCTIONS.key, SHAPE_FUNCTIONS.name_where(|v| *v == shape))?;
    d.set_item("solver.newton_tol_displacement", p.newton.tol_displacement)?;
    d.set_item("solver.newton_tol_energy", p.newton.tol_energy)?;
    d.set_item("solver.newton_tol_residual", p.newton.tol_residual)?;
    d.set_item("solver.newton_max_iterations", p.newton.max_iterations)?;
    d.set_item("solver.newton_reuse_contraction", p.newton.reuse_contraction)?;
    d.set_item("solver.contact_tol", p.contact_tol)?;
    d.set_item("solver.contact_max_iterations", p.contact_max_iterations)?;
    d.set_item("time.max_cell_fraction", p.max_cell_fraction)?;
    d.set_item("time.theta", p.theta)?;
    Ok(d)
}

/// `softgrain._native.choices()`: each key's names, in order.
#[pyfunction]
pub fn choices(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(MATERIAL_MODEL.key, MATERIAL_MODEL.names())?;
    d.set_item(INTEGRATOR.key, INTEGRATOR.names())?;
    d.set_item(COUPLING.key, COUPLING.names())?;
    d.set_item(DETECTION.key, DETECTION.names())?;
    d.set_item(NORMAL.key, NORMAL.names())?;
    d.set_item(POINT_LAYOUT.key, POINT_LAYOUT.names())?;
    d.set_item(TRANSFER.key, TRANSFER.names())?;
    d.set_item(ANTI_LOCKING.key, ANTI_LOCKING.names())?;
    d.set_item(SHAPE_FUNCTIONS.key, SHAPE_FUNCTIONS.names())?;
    Ok(d)
}
