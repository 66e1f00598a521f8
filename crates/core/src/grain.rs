//! A grain: a continuum body discretised by material points (paper §2), each
//! carrying a fixed mass, its reference volume, position, velocity (and,
//! under APIC, an affine velocity) and deformation gradient with respect to
//! the initial state.

use crate::grid::{Grid, Mat2, Vec2};
use crate::implicit::PointShapes;
use crate::material::{cauchy, equivalent_strain, green_lagrange, second_piola, Hyperelastic, Material, Tensor2};

/// What a material point's velocity carries between the grid and the points
/// (P2G and G2P, `implicit::GrainSystem`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transfer {
    /// The point keeps its velocity and gains the grid's increment (FLIP),
    /// blended with the grid's velocity by `pic_fraction` ∈ [0, 1] (PIC).
    /// Conserves linear momentum; angular momentum drifts, since P2G drops the
    /// rotation of a point's neighbourhood.
    Flip { pic_fraction: f64 },
    /// The point takes the grid's velocity and its affine part B_p (APIC,
    /// Jiang et al. 2015), which P2G gives back to the nodes: conserves linear
    /// and angular momentum and moves affine velocity fields exactly.
    Apic,
}

/// Material points of one grain, stored as parallel arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialPoints {
    /// Position x_p (m).
    pub x: Vec<Vec2>,
    /// Velocity v_p (m/s).
    pub v: Vec<Vec2>,
    /// Affine velocity B_p (`Transfer::Apic`; m²/s): near the point the
    /// velocity is v_p + B_p D_p⁻¹ (y − x_p) (`Grid::affine_inertia`; with
    /// restricted shape functions, their own, `PointShapes::inertia`).
    /// Zero under FLIP.
    pub b: Vec<Mat2>,
    /// Deformation gradient F_p with respect to the initial state (F₃₃ = 1).
    pub f: Vec<Tensor2>,
    /// Reference volume V⁰_p (m² per unit thickness).
    pub vol0: Vec<f64>,
    /// Mass m_p = ρ V⁰_p (kg per unit thickness), fixed.
    pub mass: Vec<f64>,
}

impl MaterialPoints {
    /// No points (a grain stepped by another rank).
    pub fn empty() -> MaterialPoints {
        MaterialPoints {
            x: Vec::new(),
            v: Vec::new(),
            b: Vec::new(),
            f: Vec::new(),
            vol0: Vec::new(),
            mass: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// What the outputs derive from a material point's deformation gradient F
/// under its grain's material (`Grain::point_fields`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointFields {
    /// Cauchy stress σ = Π Fᵀ / J (Pa).
    pub cauchy: Tensor2,
    /// Second Piola–Kirchhoff stress S = F⁻¹ Π (Pa).
    pub second_piola: Tensor2,
    /// Green–Lagrange strain γ = ½(FᵀF − I).
    pub green_lagrange: Tensor2,
    /// J = det F.
    pub jacobian: f64,
    /// Equivalent strain γ_eq (eq. 24).
    pub equivalent_strain: f64,
    /// Strain energy W(F) per unit reference volume (J/m³).
    pub energy_density: f64,
}

/// One grain: its material and its material points.
#[derive(Debug, Clone, PartialEq)]
pub struct Grain {
    pub material: Material,
    /// Index of the material among the run's materials: selects the
    /// friction coefficient of a pair of grains (`Model::friction`).
    pub material_id: usize,
    pub points: MaterialPoints,
}

impl Grain {
    /// A disk of the given centre and diameter: every cell of the common grid
    /// (spacing `h`, origin 0) is split into `ppc × ppc` sub-cells and each
    /// sub-cell whose centre lies inside the disk becomes a material point of
    /// volume (h/ppc)². The discrete area differs from πR² by the boundary
    /// sub-cells; masses follow the discrete area, so mass is exact for the
    /// body that is simulated.
    pub fn disk(
        center: Vec2,
        diameter: f64,
        h: f64,
        ppc: usize,
        density: f64,
        velocity: Vec2,
        material: Material,
    ) -> Grain {
        let r = 0.5 * diameter;
        let dx = h / ppc as f64;
        let lo = ((center.x - r) / dx).floor() as i64;
        let hi = ((center.x + r) / dx).ceil() as i64;
        let (jlo, jhi) = (((center.y - r) / dx).floor() as i64, ((center.y + r) / dx).ceil() as i64);
        let mut x = Vec::new();
        for j in jlo..jhi {
            for i in lo..hi {
                let p = Vec2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                if (p - center).norm_squared() < r * r {
                    x.push(p);
                }
            }
        }
        let vol0 = vec![dx * dx; x.len()];
        Grain::undeformed(x, vol0, density, velocity, material)
    }

    /// An undeformed grain (F = I) of the given points and reference volumes,
    /// moving rigidly at `velocity`; m_p = ρ V⁰_p.
    fn undeformed(x: Vec<Vec2>, vol0: Vec<f64>, density: f64, velocity: Vec2, material: Material) -> Grain {
        let n = x.len();
        let points = MaterialPoints {
            x,
            v: vec![velocity; n],
            b: vec![Mat2::zeros(); n],
            f: vec![Tensor2::identity(); n],
            mass: vol0.iter().map(|v| density * v).collect(),
            vol0,
        };
        Grain { material, material_id: 0, points }
    }

    /// A disk discretised on concentric rings of width Δr ≈ h/ppc: ring k
    /// (k = 0 … n−1, Δr = R/n) holds an even number of points, about
    /// 2π r_k/Δr, evenly spaced from the top (θ = π/2), each with an equal
    /// share of the ring's area. The areas add up to πR² exactly, the layout
    /// is symmetric about both axes, and the outermost ring follows the circle
    /// (a lattice gives the disk flat facets of width ~√(R h/ppc), which make
    /// the first contact with a plate a flat punch).
    pub fn disk_rings(
        center: Vec2,
        diameter: f64,
        h: f64,
        ppc: usize,
        density: f64,
        velocity: Vec2,
        material: Material,
    ) -> Grain {
        let r = 0.5 * diameter;
        let rings = ((r / (h / ppc as f64)).round() as usize).max(1);
        let dr = r / rings as f64;
        let (mut x, mut vol0) = (Vec::new(), Vec::new());
        for k in 0..rings {
            let (r_in, r_out) = (k as f64 * dr, (k + 1) as f64 * dr);
            let r_mid = 0.5 * (r_in + r_out);
            let n = 2 * ((std::f64::consts::PI * r_mid / dr).round() as usize).max(1);
            let area = std::f64::consts::PI * (r_out * r_out - r_in * r_in) / n as f64;
            for j in 0..n {
                let theta = std::f64::consts::FRAC_PI_2 + 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                x.push(center + Vec2::new(theta.cos(), theta.sin()) * r_mid);
                vol0.push(area);
            }
        }
        Grain::undeformed(x, vol0, density, velocity, material)
    }

    /// Adds a rigid rotation at `omega` (rad/s, counter-clockwise) about the
    /// centre of mass c: v_p += ω ẑ × (x_p − c), and under APIC B_p += W D_p
    /// with W the spin of ω, the affine part that APIC transfers exactly.
    pub fn spin(&mut self, omega: f64, grid: &Grid, transfer: Transfer) {
        let shapes = self.affine_shapes(grid, transfer);
        self.rotate(omega, grid, shapes.as_ref());
    }

    /// Adds the angular momentum `l` about the centre of mass (kg m²/s per
    /// unit thickness) as a rigid rotation (`spin`), at ω = l / Σ_p m_p
    /// (|x_p − c|² + tr D_p), D_p APIC's inertia of the point (zero under FLIP).
    pub fn add_angular_momentum(&mut self, l: f64, grid: &Grid, transfer: Transfer) {
        let shapes = self.affine_shapes(grid, transfer);
        let (c, pts) = (self.center(), &self.points);
        let inertia: f64 = (0..pts.len())
            .map(|p| {
                let affine = shapes.as_ref().map_or(0.0, |s| s.inertia(grid, p, &pts.x[p]).trace());
                pts.mass[p] * ((pts.x[p] - c).norm_squared() + affine)
            })
            .sum();
        self.rotate(l / inertia, grid, shapes.as_ref());
    }

    /// The points' shape functions where the transfer carries an affine part.
    fn affine_shapes(&self, grid: &Grid, transfer: Transfer) -> Option<PointShapes> {
        (transfer == Transfer::Apic).then(|| PointShapes::new(grid, &self.points.x, &self.points.mass))
    }

    fn rotate(&mut self, omega: f64, grid: &Grid, shapes: Option<&PointShapes>) {
        let c = self.center();
        let w = Mat2::new(0.0, -omega, omega, 0.0);
        let pts = &mut self.points;
        for p in 0..pts.len() {
            pts.v[p] += w * (pts.x[p] - c);
            if let Some(shapes) = shapes {
                pts.b[p] += w * shapes.inertia(grid, p, &pts.x[p]);
            }
        }
    }

    /// Angular momentum about `origin` (kg m²/s per unit thickness):
    /// Σ_p m_p ((x_p − o) × v_p + B_p,yx − B_p,xy), what P2G gives the grid
    /// (B_p is zero under FLIP).
    pub fn angular_momentum(&self, origin: Vec2) -> f64 {
        let pts = &self.points;
        (0..pts.len())
            .map(|p| {
                let (d, v, b) = (pts.x[p] - origin, pts.v[p], pts.b[p]);
                pts.mass[p] * (d.x * v.y - d.y * v.x + b[(1, 0)] - b[(0, 1)])
            })
            .sum()
    }

    /// Mean angular velocity (rad/s): the rate of the rigid rotation that
    /// fits the point velocities best in mass-weighted least squares,
    /// ω = Σ m_p (x_p − c) × v_p / Σ m_p |x_p − c|². Exact for a rigid motion
    /// under either transfer (G2P reproduces a rigid grid field at the points).
    pub fn angular_velocity(&self) -> f64 {
        let (c, pts) = (self.center(), &self.points);
        let (mut l, mut inertia) = (0.0, 0.0);
        for p in 0..pts.len() {
            let (d, v) = (pts.x[p] - c, pts.v[p]);
            l += pts.mass[p] * (d.x * v.y - d.y * v.x);
            inertia += pts.mass[p] * d.norm_squared();
        }
        l / inertia
    }

    /// Current volume Σ J_p V⁰_p (eq. 13 accumulated).
    pub fn volume(&self) -> f64 {
        self.points.f.iter().zip(&self.points.vol0).map(|(f, v)| f.determinant() * v).sum()
    }

    /// Speed of P waves at rest, √(M_p/ρ) (m/s), with ρ the grain's mass
    /// over its reference volume.
    pub fn wave_speed(&self) -> f64 {
        let density = self.mass() / self.points.vol0.iter().sum::<f64>();
        (self.material.p_wave_modulus() / density).sqrt()
    }

    pub fn mass(&self) -> f64 {
        self.points.mass.iter().sum()
    }

    pub fn momentum(&self) -> Vec2 {
        self.points.v.iter().zip(&self.points.mass).map(|(v, m)| v * *m).sum()
    }

    pub fn kinetic_energy(&self) -> f64 {
        self.points.v.iter().zip(&self.points.mass).map(|(v, m)| 0.5 * m * v.norm_squared()).sum()
    }

    pub fn strain_energy(&self) -> f64 {
        self.points.f.iter().zip(&self.points.vol0).map(|(f, v)| self.material.energy(f) * v).sum()
    }

    /// Centre of mass (m).
    pub fn center(&self) -> Vec2 {
        let m: Vec2 = self.points.x.iter().zip(&self.points.mass).map(|(x, m)| x * *m).sum();
        m / self.mass()
    }

    /// The stresses, strains and energy density of point `p`.
    pub fn point_fields(&self, p: usize) -> PointFields {
        let f = &self.points.f[p];
        let pi = self.material.first_piola(f);
        PointFields {
            cauchy: cauchy(f, &pi),
            second_piola: second_piola(f, &pi),
            green_lagrange: green_lagrange(f),
            jacobian: f.determinant(),
            equivalent_strain: equivalent_strain(f),
            energy_density: self.material.energy(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Lame, NeoHookean};

    fn material() -> Material {
        Material::NeoHookean(NeoHookean(Lame { lambda: 3e6, mu: 1.5e6 }))
    }

    /// Rings: the areas add up to πR² (round-off), the centre of mass is the
    /// disk's centre and the layout is mirror-symmetric about both axes
    /// through it (exact pairs to round-off); the point count is that of the
    /// lattice within 5 % (the same resolution h/ppc).
    #[test]
    fn ring_layout_is_exact_and_symmetric() {
        let (c, d, h) = (Vec2::new(0.003, -0.002), 0.02, 1e-3);
        let g = Grain::disk_rings(c, d, h, 2, 990.0, Vec2::zeros(), material());
        let area: f64 = g.points.vol0.iter().sum();
        assert!((area - std::f64::consts::PI * 0.25 * d * d).abs() < 1e-14);
        assert!((g.center() - c).norm() < 1e-15);
        for mirror in [Vec2::new(-1.0, 1.0), Vec2::new(1.0, -1.0)] {
            for x in &g.points.x {
                let image = c + (x - c).component_mul(&mirror);
                assert!(g.points.x.iter().any(|y| (y - image).norm() < 1e-15), "no mirror image of {x}");
            }
        }
        let lattice = Grain::disk(c, d, h, 2, 990.0, Vec2::zeros(), material());
        let ratio = g.points.len() as f64 / lattice.points.len() as f64;
        assert!(
            (ratio - 1.0).abs() < 0.05,
            "{} ring points vs {} lattice points",
            g.points.len(),
            lattice.points.len()
        );
        // The outermost points lie half a ring width inside the circle.
        let r_max = g.points.x.iter().map(|x| (x - c).norm()).fold(0.0, f64::max);
        assert!((r_max - (0.5 * d - 0.25 * h)).abs() < 1e-15);
    }

    /// An undeformed point is free of stress and strain, with J = 1; under a
    /// plane-strain stretch the fields are those of their definitions: J = det F,
    /// γ = ½(FᵀF − I), S = F⁻¹Π, σ = Π Fᵀ/J, W(F), and γ_eq of the deviator.
    #[test]
    fn point_fields_of_a_stretched_point() {
        let mut g = Grain::disk(Vec2::zeros(), 0.01, 1e-3, 2, 990.0, Vec2::zeros(), material());
        let rest = g.point_fields(0);
        assert_eq!((rest.jacobian, rest.equivalent_strain, rest.energy_density), (1.0, 0.0, 0.0));
        assert!(rest.cauchy.norm() < 1e-9 && rest.second_piola.norm() < 1e-9 && rest.green_lagrange.norm() == 0.0);

        let f = Tensor2::new(1.1, 0.02, 0.0, 0.0, 0.95, 0.0, 0.0, 0.0, 1.0);
        g.points.f[3] = f;
        let fields = g.point_fields(3);
        let pi = g.material.first_piola(&f);
        let j = 1.1 * 0.95;
        assert!((fields.jacobian - j).abs() < 1e-15);
        let gamma = 0.5 * (f.transpose() * f - Tensor2::identity());
        assert!((fields.green_lagrange - gamma).norm() < 1e-15);
        assert!((f * fields.second_piola - pi).norm() < 1e-9 * pi.norm());
        assert!((fields.cauchy * j - pi * f.transpose()).norm() < 1e-9 * pi.norm());
        assert_eq!(fields.energy_density, g.material.energy(&f));
        let deviator = gamma - Tensor2::identity() * (gamma.trace() / 3.0);
        let expected = (2.0 / 3.0 * deviator.norm_squared()).sqrt();
        assert!((fields.equivalent_strain - expected).abs() < 1e-15);
    }
}
