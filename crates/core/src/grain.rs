//! A grain: a continuum body discretised by material points (paper §2), each
//! carrying a fixed mass, its reference volume, position, velocity (and,
//! under APIC, an affine velocity) and deformation gradient with respect to
//! the initial state.

use crate::grid::{Grid, Mat2, Matrix, Vec2, Vec3, Vector};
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

/// Material points of one grain in D dimensions, stored as parallel arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialPoints<const D: usize = 2> {
    /// Position x_p (m).
    pub x: Vec<Vector<D>>,
    /// Velocity v_p (m/s).
    pub v: Vec<Vector<D>>,
    /// Affine velocity B_p (`Transfer::Apic`; m²/s): near the point the
    /// velocity is v_p + B_p D_p⁻¹ (y − x_p) (`Grid::affine_inertia`; with
    /// restricted shape functions, their own, `PointShapes::inertia`).
    /// Zero under FLIP.
    pub b: Vec<Matrix<D>>,
    /// Deformation gradient F_p with respect to the initial state (3 × 3 in
    /// both dimensions: F₃₃ = 1 in plane strain).
    pub f: Vec<Tensor2>,
    /// Reference volume V⁰_p (m³; in 2D m² per unit thickness).
    pub vol0: Vec<f64>,
    /// Mass m_p = ρ V⁰_p (kg; in 2D kg per unit thickness), fixed.
    pub mass: Vec<f64>,
}

impl<const D: usize> MaterialPoints<D> {
    /// No points (a grain stepped by another rank).
    pub fn empty() -> MaterialPoints<D> {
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

/// One grain in D dimensions: its material and its material points.
#[derive(Debug, Clone, PartialEq)]
pub struct Grain<const D: usize = 2> {
    pub material: Material,
    /// Index of the material among the run's materials: selects the
    /// friction coefficient of a pair of grains (`Model::friction`).
    pub material_id: usize,
    pub points: MaterialPoints<D>,
    /// The stretch of the grain's boundary each point on it stands for, by
    /// point (empty: none does, and contacts hold each point's ellipse,
    /// `contact::rim_offset`; always empty in 3D so far).
    pub surface: Vec<Option<SurfaceArc>>,
}

/// The stretch of a grain's boundary that a material point on it stands for,
/// in the initial state: the arc of the circle of centre X_p + `center` and
/// radius `radius` between the angles `mid` ∓ `half_angle`. The point's
/// affine motion carries it, so at t_n its material lies at
/// x_p + F (`center` + `radius` u(ψ)), u(ψ) = (cos ψ, sin ψ); the arcs of
/// neighbouring points meet, to the motion's departure from affine between
/// them. A contact holds the arc's material furthest along its normal
/// (`SurfaceArc::lowest`), which moves along the grain's surface as the
/// grain rolls: held at each point's own rim instead, the surface is a
/// polygon of the outer points, whose vertices strike the floor as it
/// rolls (docs/method.md, "The surface of a grain").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceArc {
    pub center: Vec2,
    pub radius: f64,
    pub mid: f64,
    pub half_angle: f64,
    /// The point whose arc follows this one (counter-clockwise), from the
    /// angle `mid` + `half_angle` on.
    pub next: usize,
}

impl SurfaceArc {
    /// The angle ψ − `mid` of the arc's material that lies furthest along −n
    /// under the point's in-plane deformation gradient `f`:
    /// n · F u(ψ) = (Fᵀn) · u(ψ) is least at u(ψ) = −Fᵀn/|Fᵀn|, or at the
    /// end of the arc nearest to that angle (± `half_angle`, exactly).
    pub fn lowest(&self, f: &Mat2, n: Vec2) -> f64 {
        use std::f64::consts::{PI, TAU};
        let m = f.transpose() * n;
        let towards = (-m.y).atan2(-m.x);
        ((towards - self.mid + PI).rem_euclid(TAU) - PI).clamp(-self.half_angle, self.half_angle)
    }

    /// Whether the material of this arc that a surface of normal n touches is
    /// the end it shares with the next arc (`next`, under `f_next`), where
    /// that arc's touches too: the same material, which contacts hold once,
    /// at the next point (two rows of the Delassus operator along which the
    /// force could split any way).
    pub fn hands_over(&self, f: &Mat2, next: &SurfaceArc, f_next: &Mat2, n: Vec2) -> bool {
        self.lowest(f, n) == self.half_angle && next.lowest(f_next, n) == -next.half_angle
    }

    /// The offset from the point's centre to the arc's material at the angle
    /// `mid` + `off`, under `f`.
    pub fn offset(&self, f: &Mat2, off: f64) -> Vec2 {
        let psi = self.mid + off;
        f * (self.center + Vec2::new(psi.cos(), psi.sin()) * self.radius)
    }
}

impl<const D: usize> Grain<D> {
    /// An undeformed grain (F = I) of the given points and reference volumes,
    /// moving rigidly at `velocity`; m_p = ρ V⁰_p.
    fn undeformed(
        x: Vec<Vector<D>>,
        vol0: Vec<f64>,
        density: f64,
        velocity: Vector<D>,
        material: Material,
        surface: Vec<Option<SurfaceArc>>,
    ) -> Grain<D> {
        let n = x.len();
        let points = MaterialPoints {
            x,
            v: vec![velocity; n],
            b: vec![Matrix::<D>::zeros(); n],
            f: vec![Tensor2::identity(); n],
            mass: vol0.iter().map(|v| density * v).collect(),
            vol0,
        };
        Grain { material, material_id: 0, points, surface }
    }

    /// The boundary arc point `p` stands for, if it is on the boundary.
    pub fn surface_arc(&self, p: usize) -> Option<&SurfaceArc> {
        self.surface.get(p).and_then(Option::as_ref)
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

    pub fn momentum(&self) -> Vector<D> {
        self.points.v.iter().zip(&self.points.mass).map(|(v, m)| v * *m).sum()
    }

    pub fn kinetic_energy(&self) -> f64 {
        self.points.v.iter().zip(&self.points.mass).map(|(v, m)| 0.5 * m * v.norm_squared()).sum()
    }

    pub fn strain_energy(&self) -> f64 {
        self.points.f.iter().zip(&self.points.vol0).map(|(f, v)| self.material.energy(f) * v).sum()
    }

    /// Centre of mass (m).
    pub fn center(&self) -> Vector<D> {
        let m: Vector<D> = self.points.x.iter().zip(&self.points.mass).map(|(x, m)| x * *m).sum();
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

impl Grain<2> {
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
        Grain::undeformed(x, vol0, density, velocity, material, Vec::new())
    }

    /// A disk discretised on concentric rings of width Δr ≈ h/ppc: ring k
    /// (k = 0 … n−1, Δr = R/n) holds an even number of points, about
    /// 2π r_k/Δr, evenly spaced from the top (θ = π/2), each with an equal
    /// share of the ring's area. The areas add up to πR² exactly, the layout
    /// is symmetric about both axes, and the outermost ring follows the circle
    /// (a lattice gives the disk flat facets of width ~√(R h/ppc), which make
    /// the first contact with a plate a flat punch). Each point of the
    /// outermost ring stands for the circle's arc between the midpoints to its
    /// neighbours (`SurfaceArc`).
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
        let (mut x, mut vol0, mut surface) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..rings {
            let (r_in, r_out) = (k as f64 * dr, (k + 1) as f64 * dr);
            let r_mid = 0.5 * (r_in + r_out);
            let n = 2 * ((std::f64::consts::PI * r_mid / dr).round() as usize).max(1);
            let area = std::f64::consts::PI * (r_out * r_out - r_in * r_in) / n as f64;
            let first = x.len();
            for j in 0..n {
                let theta = std::f64::consts::FRAC_PI_2 + 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                let u = Vec2::new(theta.cos(), theta.sin());
                x.push(center + u * r_mid);
                vol0.push(area);
                surface.push((k + 1 == rings).then_some(SurfaceArc {
                    center: -u * r_mid,
                    radius: r,
                    mid: theta,
                    half_angle: std::f64::consts::PI / n as f64,
                    next: first + (j + 1) % n,
                }));
            }
        }
        Grain::undeformed(x, vol0, density, velocity, material, surface)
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
}

impl Grain<3> {
    /// A sphere discretised on concentric shells of width Δr ≈ h/ppc, the 3D
    /// analogue of `Grain::disk_rings`: shell k (Δr = R/n) holds an even number of
    /// points, about 4π r_k²/Δr², at its mid-radius r_k, each with an equal
    /// share of the shell's volume, so the volumes add up to 4πR³/3 exactly.
    /// The points are the centres of an equal-area partition of the shell's
    /// sphere into polar caps and collars (`equal_area_directions`), mirrored
    /// about the equator, so the layout is symmetric about the plane z = c_z
    /// and, collar by collar, balanced about the z axis.
    pub fn sphere(
        center: Vec3,
        diameter: f64,
        h: f64,
        ppc: usize,
        density: f64,
        velocity: Vec3,
        material: Material,
    ) -> Grain<3> {
        let r = 0.5 * diameter;
        let shells = ((r / (h / ppc as f64)).round() as usize).max(1);
        let dr = r / shells as f64;
        let (mut x, mut vol0) = (Vec::new(), Vec::new());
        for k in 0..shells {
            let (r_in, r_out) = (k as f64 * dr, (k + 1) as f64 * dr);
            let r_mid = 0.5 * (r_in + r_out);
            let half = ((2.0 * std::f64::consts::PI * r_mid * r_mid / (dr * dr)).round() as usize).max(1);
            let volume = 4.0 / 3.0 * std::f64::consts::PI * (r_out.powi(3) - r_in.powi(3)) / (2 * half) as f64;
            for u in equal_area_directions(half) {
                for mirrored in [u, Vec3::new(u.x, u.y, -u.z)] {
                    x.push(center + mirrored * r_mid);
                    vol0.push(volume);
                }
            }
        }
        Grain::undeformed(x, vol0, density, velocity, material, Vec::new())
    }
}

/// The centre directions of `n` regions of equal area tiling the upper unit
/// hemisphere (z ≥ 0): a polar cap of one region, then collars whose
/// count of regions follows the collar's area (each collar about as high as
/// a region is wide), the counts rounded so their sum stays exact, and the
/// collars' boundaries then placed so that each region has area 2π/n
/// exactly (Leopardi, *A partition of the unit sphere into regions of equal
/// area and small diameter*, ETNA 25, 2006, applied to the hemisphere).
/// A region's centre lies at its collar's mid-colatitude and mid-longitude,
/// so each collar's centres balance about the z axis (all collars have two
/// regions or more: for n = 2, the two halves of the hemisphere).
fn equal_area_directions(n: usize) -> Vec<Vec3> {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let area = 2.0 * PI / n as f64;
    // the colatitude whose cap holds `regions` regions: 2π(1 − cos θ) = regions · area
    let colatitude = |regions: f64| (1.0 - regions * area / (2.0 * PI)).clamp(-1.0, 1.0).acos();
    let direction = |theta: f64, phi: f64| Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
    let along =
        |theta: f64, count: usize| (0..count).map(move |j| direction(theta, PI * (2 * j + 1) as f64 / count as f64));
    match n {
        1 => return vec![Vec3::new(0.0, 0.0, 1.0)],
        // A cap would leave one region beside it, whose centre is off the axis: two halves instead.
        2 => return along(FRAC_PI_4, 2).collect(),
        _ => {}
    }
    let mut directions = vec![Vec3::new(0.0, 0.0, 1.0)];
    let cap = colatitude(1.0);
    let collars = (((FRAC_PI_2 - cap) / area.sqrt()).round() as usize).max(1);
    let height = (FRAC_PI_2 - cap) / collars as f64;
    let (mut carried, mut below) = (0.0, 1.0);
    for i in 0..collars {
        let (top, bottom) = (cap + i as f64 * height, cap + (i + 1) as f64 * height);
        let ideal = 2.0 * PI * (top.cos() - bottom.cos()) / area;
        // the last collar takes what is left: the running rounding keeps it within ½ of its ideal
        let count = if i + 1 == collars { n - below as usize } else { (ideal + carried).round().max(0.0) as usize };
        carried += ideal - count as f64;
        let (from, to) = (colatitude(below), colatitude(below + count as f64));
        directions.extend(along(0.5 * (from + to), count));
        below += count as f64;
    }
    directions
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

    /// The outer ring's arcs tile the disk's circle: each ends where the next
    /// begins, all on the circle of radius R. Turned rigidly by any angle, the
    /// disk's lowest material along −n is the circle's, c − R n, to round-off
    /// (a disk rolls on it without vertices), held by one arc whose site is
    /// inside it or, at a junction, by the next one alone (`hands_over`).
    #[test]
    fn a_disks_arcs_are_its_circle() {
        let (c, d) = (Vec2::new(0.003, -0.002), 0.01);
        let g = Grain::disk_rings(c, d, 1e-3, 2, 990.0, Vec2::zeros(), material());
        let outer: Vec<usize> = (0..g.points.len()).filter(|&p| g.surface_arc(p).is_some()).collect();
        let r = 0.5 * d;
        for &p in &outer {
            let (arc, x) = (g.surface_arc(p).unwrap(), g.points.x[p]);
            let next = g.surface_arc(arc.next).unwrap();
            let id = Mat2::identity();
            let (end, start) =
                (x + arc.offset(&id, arc.half_angle), g.points.x[arc.next] + next.offset(&id, -next.half_angle));
            assert!((end - start).norm() < 1e-15, "arc {p} ends {:e} from the next's start", (end - start).norm());
            assert!(((x + arc.offset(&id, 0.3 * arc.half_angle) - c).norm() - r).abs() < 1e-15);
        }
        let n = Vec2::new(0.0, 1.0);
        for turn in [0.0, 0.01, 0.0327, 0.5, 2.0, -1.3] {
            let q = Mat2::new(f64::cos(turn), -f64::sin(turn), f64::sin(turn), f64::cos(turn));
            let x = |p: usize| c + q * (g.points.x[p] - c);
            let holders: Vec<usize> = outer
                .iter()
                .copied()
                .filter(|&p| {
                    let arc = g.surface_arc(p).unwrap();
                    let site = x(p) + arc.offset(&q, arc.lowest(&q, n));
                    (site - (c - n * r)).norm() < 1e-15 && !arc.hands_over(&q, g.surface_arc(arc.next).unwrap(), &q, n)
                })
                .collect();
            assert_eq!(holders.len(), 1, "turned by {turn}: held by {holders:?}");
        }
    }

    /// Shells: the volumes add up to 4πR³/3 (round-off), the centre of mass
    /// is the sphere's centre (round-off; one unbalanced collar of the
    /// innermost shell put it 2.4e-7 m off) and the layout is mirror-symmetric
    /// about the plane z = c_z (exact pairs); the point count is the volume
    /// over (h/ppc)³, that of a lattice of the same resolution, within 5 %;
    /// the second moment Σ m_p (x_p − c) ⊗ (x_p − c) is the solid sphere's,
    /// m R²/5 I, within 3 % (each shell's points sit at its mid-radius, which
    /// puts it low by O((Δr/R)²): 0.6–0.8 % at these 10 shells, `--nocapture`),
    /// isotropic within 0.5 % (measured 0.2 %) and diagonal to round-off.
    #[test]
    fn sphere_layout_is_exact_and_symmetric() {
        let (c, d, h) = (Vec3::new(0.003, -0.002, 0.001), 0.02, 2e-3);
        let g = Grain::sphere(c, d, h, 2, 990.0, Vec3::zeros(), material());
        let r = 0.5 * d;
        let volume: f64 = g.points.vol0.iter().sum();
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((volume - exact).abs() < 1e-12 * exact, "{volume} vs {exact}");
        // the round-off of sums of some 4000 terms of size 1e-2 m (measured 1.4e-16 m)
        assert!((g.center() - c).norm() < 1e-14, "centre off by {:e}", (g.center() - c).norm());
        for x in &g.points.x {
            let image = Vec3::new(x.x, x.y, 2.0 * c.z - x.z);
            assert!(g.points.x.iter().any(|y| (y - image).norm() < 1e-15), "no mirror image of {x}");
        }
        let lattice = exact / (h / 2.0).powi(3);
        let ratio = g.points.len() as f64 / lattice;
        assert!((ratio - 1.0).abs() < 0.05, "{} shell points vs a lattice's {lattice:.0}", g.points.len());
        let second: nalgebra::Matrix3<f64> =
            g.points.x.iter().zip(&g.points.mass).map(|(x, m)| (x - c) * (x - c).transpose() * *m).sum();
        let solid = g.mass() * r * r / 5.0;
        let diagonal = second.diagonal() / solid;
        println!("{} points; second moment over m R²/5: {diagonal:?}", g.points.len());
        assert!(diagonal.iter().all(|&x| (x - 1.0).abs() < 0.03), "{diagonal:?}");
        assert!(diagonal.max() - diagonal.min() < 0.005, "anisotropic: {diagonal:?}");
        let off = second - nalgebra::Matrix3::from_diagonal(&second.diagonal());
        assert!(off.norm() < 1e-12 * solid, "off-diagonal {off}");
    }

    /// The hemisphere's equal-area partition: n directions, unit, in z ≥ 0,
    /// summing to a vector along z (balanced about the axis, to round-off);
    /// and from n = 7 on spread like a partition into regions of area 2π/n
    /// and small diameter: each direction's nearest neighbour (among the
    /// upper ones and their mirror images) lies between 0.8 and 1.2 region
    /// widths √(2π/n) away (square regions' centres are 1 width apart;
    /// measured 0.85–1.13 for n = 7 … 1000, `-- --nocapture`).
    #[test]
    fn equal_area_directions_spread_evenly() {
        for n in [1, 2, 3, 7, 20, 63, 200, 1000] {
            let dirs = equal_area_directions(n);
            assert_eq!(dirs.len(), n);
            assert!(dirs.iter().all(|u| (u.norm() - 1.0).abs() < 1e-15 && u.z >= 0.0));
            let balance: Vec3 = dirs.iter().sum();
            assert!(balance.x.abs() + balance.y.abs() < 1e-12, "n = {n}: unbalanced about the axis, {balance}");
            if n < 7 {
                continue;
            }
            let width = (2.0 * std::f64::consts::PI / n as f64).sqrt();
            let all: Vec<Vec3> = dirs.iter().flat_map(|u| [*u, Vec3::new(u.x, u.y, -u.z)]).collect();
            let (mut closest, mut farthest) = (f64::INFINITY, 0.0f64);
            for (i, u) in dirs.iter().enumerate() {
                let nearest = all
                    .iter()
                    .enumerate()
                    .filter(|&(j, v)| j != 2 * i && (j != 2 * i + 1 || u.z > 1e-12) && (v - u).norm() > 0.0)
                    .map(|(_, v)| (v - u).norm())
                    .fold(f64::INFINITY, f64::min);
                closest = closest.min(nearest);
                farthest = farthest.max(nearest);
            }
            println!("n = {n}: nearest neighbours {:.2}–{:.2} region widths", closest / width, farthest / width);
            assert!(closest > 0.8 * width && farthest < 1.2 * width, "n = {n}");
        }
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
