//! The discrete element engine; it knows nothing of figures.
//!
//! One source serves 2D and 3D: everything is generic over a [`dim::Dim`], and the per-dimension
//! parts (vector types, spin as a scalar or a vector, the 2D and 3D tangential rules) live in
//! [`dim`] and [`contact`]. The parts, as in LAMMPS, do not know each other's insides:
//! [`contact`] (the law), [`neighbor`] (who may touch whom), [`force`] (the law applied to the
//! listed pairs), [`integrate`] (the time step), [`scene`] (tables, feeding, removal, piles) and
//! [`state`] (save and load).

pub mod collision;
pub mod config;
pub mod contact;
pub mod dim;
pub mod error;
pub mod force;
pub mod grain;
pub mod integrate;
pub mod isa;
pub mod lanes;
pub mod neighbor;
pub mod scene;
pub mod sleep;
pub mod state;
pub mod wall;

pub use contact::ContactParams;
pub use dim::{Dim, Linear, Vec2, Vec3, D2, D3};
pub use error::DemError;
pub use integrate::World;
pub use isa::Isa;
