//! softgrain core: implicit finite-strain MPM grains coupled by Contact
//! Dynamics on a common background grid (Nezamabadi et al., CPC 237, 2019).
//! Pure Rust: no Python, no MPI library (ranks talk through `parallel::Comm`),
//! no file formats.

pub mod contact;
pub mod dimension;
pub mod error;
pub mod grain;
pub mod grid;
pub mod implicit;
pub mod material;
pub mod parallel;
pub mod state;
pub mod step;
