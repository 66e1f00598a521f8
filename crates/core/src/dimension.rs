//! What a grain's solver reads that depends on the dimension D beyond the
//! length of its vectors: the material's response at a point (the in-plane
//! part of plane strain in 2D, all of it in 3D) and the scratch of one value
//! per unknown of a point (D × the most nodes of a stencil). Stable Rust
//! cannot size an array by D² or D·N, so each dimension names its own
//! (`Space<2>`, `Space<3>`), and code generic over D reads them through
//! `Dimension`.

use crate::grid::{MAX_STENCIL, MAX_STENCIL_3D};
use crate::material::{Hyperelastic, Material, PlaneResponse, PointResponse, SolidResponse, Tensor2};

/// One value per unknown of a point in D dimensions (`Dimension::Dofs`).
pub type DofsOf<const D: usize> = <Space<D> as Dimension<D>>::Dofs;

/// The space of dimension D.
pub struct Space<const D: usize>;

/// The types of `Space<D>` (module docs).
pub trait Dimension<const D: usize> {
    /// Π's D × D block and 𝔸 over its D² rows.
    type Response: PointResponse<D>;
    /// One value per unknown of a point; the first D N are used for a
    /// stencil of N nodes.
    type Dofs: Copy + AsRef<[f64]> + AsMut<[f64]>;
    /// The zero `Dofs`.
    const ZERO_DOFS: Self::Dofs;
    /// `material`'s response at F.
    fn response(material: &Material, f: &Tensor2) -> Self::Response;
}

impl Dimension<2> for Space<2> {
    type Response = PlaneResponse;
    type Dofs = [f64; 2 * MAX_STENCIL];
    const ZERO_DOFS: Self::Dofs = [0.0; 2 * MAX_STENCIL];
    #[inline(always)]
    fn response(material: &Material, f: &Tensor2) -> PlaneResponse {
        material.plane_stress_and_tangent(f)
    }
}

impl Dimension<3> for Space<3> {
    type Response = SolidResponse;
    type Dofs = [f64; 3 * MAX_STENCIL_3D];
    const ZERO_DOFS: Self::Dofs = [0.0; 3 * MAX_STENCIL_3D];
    #[inline(always)]
    fn response(material: &Material, f: &Tensor2) -> SolidResponse {
        let (pi, a) = material.stress_and_tangent(f);
        SolidResponse { pi, a }
    }
}
