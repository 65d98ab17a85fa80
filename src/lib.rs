//! `sandpile`: a reproduction, from first principles, of C. Urabe, "Sandpile formation process
//! and changes of the flow state on its slopes" — 2D and 3D discrete element simulations of a
//! pile fed one grain at a time, and every figure and table computed from them.
//!
//! Data flows one way: config -> scene -> simulation -> time series -> analysis -> data, plots,
//! manifest -> report.
//! - [`dem`]: the engine (grains, contact law, neighbour list, integrator, scenes, state files),
//!   generic over the dimension.
//!
//! Units are the paper's: length d (the largest grain diameter), time sqrt(d/g), mass m (a grain
//! of diameter d); energies in m g d.

pub mod dem;
