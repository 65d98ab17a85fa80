//! Per-dimension math: the only place where 2D and 3D differ in type.
//!
//! The engine is generic over a [`Dim`]: positions and velocities are `D::Vector`, spins and
//! torques are `D::AngVector` (a scalar about the z axis in 2D, a vector in 3D), and the tangential
//! spring of a contact is stored as `D::Tangent` (its single component along the tangent in 2D; in
//! 3D a vector in the contact plane, transported with the contact, whose components in the paper's
//! (t_1, t_2) basis are [`crate::dem::contact::psi_components`]; see
//! [`crate::dem::contact::tangential_force_3d`] for why not the two components themselves). Everything else in `dem/` is written once for
//! both dimensions, as in dimforge/parry's `math` module, but chosen by a type parameter instead of
//! a cargo feature because one binary runs both the 2D and the 3D scenes.
//!
//! The vertical axis is the last one (y in 2D, z in 3D); gravity points along -e_vertical.

use super::contact::{tangential_force_2d, tangential_force_3d, ContactParams};
use super::force::SteadyBatch;
use super::lanes::{Lanes2d, Lanes3d};
use serde::{Deserialize, Serialize};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Arithmetic shared by vectors and angular vectors.
pub trait Linear:
    Copy
    + Debug
    + Default
    + PartialEq
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
    + Serialize
    + for<'de> Deserialize<'de>
    + 'static
{
    /// The zero element.
    fn zero() -> Self {
        Self::default()
    }
    /// Euclidean inner product.
    fn dot(self, other: Self) -> f64;
    /// Squared Euclidean norm.
    fn norm2(self) -> f64 {
        self.dot(self)
    }
    /// Euclidean norm.
    fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// True when every component is finite.
    fn is_finite(self) -> bool;
}

impl Linear for f64 {
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

macro_rules! vector_type {
    ($name:ident, $n:expr, $(#[$attr:meta])* $($c:ident),+) => {
        /// A vector of the engine's space, components in units of d (positions), sqrt(g d)
        /// (velocities) or m g (forces) depending on use.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
        $(#[$attr])*
        pub struct $name { $(pub $c: f64),+ }

        impl $name {
            /// Builds a vector from its components.
            #[inline(always)]
            pub const fn new($($c: f64),+) -> Self { Self { $($c),+ } }
        }
        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self { Self { $($c: self.$c + o.$c),+ } }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self { Self { $($c: self.$c - o.$c),+ } }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self { Self { $($c: -self.$c),+ } }
        }
        impl Mul<f64> for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, s: f64) -> Self { Self { $($c: self.$c * s),+ } }
        }
        impl AddAssign for $name {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) { $(self.$c += o.$c;)+ }
        }
        impl SubAssign for $name {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) { $(self.$c -= o.$c;)+ }
        }
        impl Linear for $name {
            #[inline(always)]
            fn dot(self, o: Self) -> f64 { 0.0 $(+ self.$c * o.$c)+ }
            #[inline(always)]
            fn is_finite(self) -> bool { true $(&& self.$c.is_finite())+ }
        }
    };
}

vector_type!(Vec2, 2, x, y);
// A `Vec3` is aligned to 32 bytes (its size becomes 32: 8 bytes of padding that nothing reads),
// so that no grain's position, velocity or force straddles two cache lines (the compiler still
// moves one as a 16-byte and an 8-byte access). The arithmetic is the same, so are the bits; the
// 3D step ran about 1.02x faster in pinned rounds (1.00-1.04x over five sets,
// docs/perf-notes.md). An explicit fourth lane, so that every operation is one packed
// instruction, measured no better, and an unaligned copy of the type for the contact histories
// (`PairState` is now 64 bytes, not 32) was slower (0.96-0.97x).
vector_type!(
    Vec3,
    3,
    #[repr(C, align(32))]
    x,
    y,
    z
);

impl Vec3 {
    /// Cross product a x b.
    #[inline(always)]
    pub fn cross(self, b: Vec3) -> Vec3 {
        Vec3::new(
            self.y * b.z - self.z * b.y,
            self.z * b.x - self.x * b.z,
            self.x * b.y - self.y * b.x,
        )
    }
}

/// A spatial dimension of the engine: 2 (discs' centres in a plane, spinning about z) or 3.
pub trait Dim: Copy + Clone + Debug + Default + Send + Sync + 'static {
    /// Number of spatial dimensions.
    const D: usize;
    /// Short name used in files and messages ("2d", "3d").
    const NAME: &'static str;
    /// Positions, velocities, forces.
    type Vector: Linear;
    /// Spins and torques: a scalar (about z) in 2D, a vector in 3D.
    type AngVector: Linear;
    /// How this dimension evaluates the contacts that persist from step to step: many at once in
    /// SIMD lanes, with the bits of the scalar law (see [`crate::dem::force::SteadyBatch`]).
    type Steady: SteadyBatch<Self>;
    /// The tangential displacement Psi of a contact, in the contact's own tangent frame.
    type Tangent: Copy
        + Debug
        + Default
        + PartialEq
        + Send
        + Sync
        + Serialize
        + for<'de> Deserialize<'de>;

    /// Component `k` of a vector.
    fn get(v: Self::Vector, k: usize) -> f64;
    /// A vector from its components (the slice has length `D`).
    fn from_slice(c: &[f64]) -> Self::Vector;
    /// The unit vector along the vertical axis (y in 2D, z in 3D).
    fn up() -> Self::Vector;
    /// Height of a point: its last component.
    fn height(v: Self::Vector) -> f64 {
        Self::get(v, Self::D - 1)
    }
    /// Horizontal coordinate 0 (x).
    fn x(v: Self::Vector) -> f64 {
        Self::get(v, 0)
    }
    /// Velocity of a point at offset `r` from the centre of a body spinning with `w`: w x r.
    fn spin_velocity(w: Self::AngVector, r: Self::Vector) -> Self::Vector;
    /// Torque of a force `f` applied at offset `r`: r x f.
    fn torque(r: Self::Vector, f: Self::Vector) -> Self::AngVector;
    /// The paper's contact constants for this dimension (Figure 2).
    fn paper_params() -> ContactParams;
    /// This dimension's tangential rule (see [`crate::dem::contact`]): updates `psi` from the slip
    /// velocity's tangential part `v_t` over `dt` and returns the tangential force on grain i.
    /// `spin_sum` is the sum of the two bodies' angular velocities (a wall's is zero): the 3D rule
    /// turns Psi with their mean spin about n; the 2D rule ignores it (no spin about n in 2D).
    #[allow(clippy::too_many_arguments)]
    fn tangential(
        p: &ContactParams,
        psi: &mut Self::Tangent,
        n: Self::Vector,
        v_t: Self::Vector,
        spin_sum: Self::AngVector,
        dt: f64,
        f_n_abs: f64,
    ) -> Self::Vector;
    /// |Psi|^2 [d^2], for the elastic energy of the tangential spring.
    fn tangent_norm2(psi: Self::Tangent) -> f64;
}

/// Two dimensions: grains are spheres whose centres move in the x-y plane (y up), spinning
/// about z.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct D2;

/// Three dimensions: spheres in space, the table in the x-y plane, z up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct D3;

impl Dim for D2 {
    const D: usize = 2;
    const NAME: &'static str = "2d";
    type Vector = Vec2;
    type AngVector = f64;
    type Steady = Lanes2d;
    /// Psi along t = e_z x n (the 2D rule stores one component).
    type Tangent = f64;

    #[inline(always)]
    fn get(v: Vec2, k: usize) -> f64 {
        match k {
            0 => v.x,
            _ => v.y,
        }
    }
    fn from_slice(c: &[f64]) -> Vec2 {
        Vec2::new(c[0], c[1])
    }
    #[inline(always)]
    fn up() -> Vec2 {
        Vec2::new(0.0, 1.0)
    }
    #[inline(always)]
    fn spin_velocity(w: f64, r: Vec2) -> Vec2 {
        // (0, 0, w) x (r_x, r_y, 0)
        Vec2::new(-w * r.y, w * r.x)
    }
    #[inline(always)]
    fn torque(r: Vec2, f: Vec2) -> f64 {
        r.x * f.y - r.y * f.x
    }
    fn paper_params() -> ContactParams {
        ContactParams::PAPER_2D
    }
    #[inline(always)]
    fn tangential(
        p: &ContactParams,
        psi: &mut f64,
        n: Vec2,
        v_t: Vec2,
        _spin_sum: f64,
        dt: f64,
        f_n_abs: f64,
    ) -> Vec2 {
        let t = Vec2::new(-n.y, n.x);
        t * tangential_force_2d(p, psi, v_t.dot(t), dt, f_n_abs)
    }
    #[inline(always)]
    fn tangent_norm2(psi: f64) -> f64 {
        psi * psi
    }
}

impl Dim for D3 {
    const D: usize = 3;
    const NAME: &'static str = "3d";
    type Vector = Vec3;
    type AngVector = Vec3;
    type Steady = Lanes3d;
    /// Psi as a vector in the contact plane [d]; its (t_1, t_2) components (the paper's record)
    /// are [`crate::dem::contact::psi_components`].
    type Tangent = Vec3;

    #[inline(always)]
    fn get(v: Vec3, k: usize) -> f64 {
        match k {
            0 => v.x,
            1 => v.y,
            _ => v.z,
        }
    }
    fn from_slice(c: &[f64]) -> Vec3 {
        Vec3::new(c[0], c[1], c[2])
    }
    #[inline(always)]
    fn up() -> Vec3 {
        Vec3::new(0.0, 0.0, 1.0)
    }
    #[inline(always)]
    fn spin_velocity(w: Vec3, r: Vec3) -> Vec3 {
        w.cross(r)
    }
    #[inline(always)]
    fn torque(r: Vec3, f: Vec3) -> Vec3 {
        r.cross(f)
    }
    fn paper_params() -> ContactParams {
        ContactParams::PAPER_3D
    }
    #[inline(always)]
    fn tangential(
        p: &ContactParams,
        psi: &mut Vec3,
        n: Vec3,
        v_t: Vec3,
        spin_sum: Vec3,
        dt: f64,
        f_n_abs: f64,
    ) -> Vec3 {
        tangential_force_3d(p, psi, n, v_t, spin_sum, dt, f_n_abs)
    }
    #[inline(always)]
    fn tangent_norm2(psi: Vec3) -> f64 {
        psi.norm2()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In 2D the scalar spin must act like the z component of the 3D cross products.
    #[test]
    fn planar_cross_products_match_3d() {
        let w = 0.7;
        let r = Vec2::new(0.3, -1.1);
        let f = Vec2::new(-2.0, 0.5);
        let v3 = Vec3::new(0.0, 0.0, w).cross(Vec3::new(r.x, r.y, 0.0));
        let v2 = D2::spin_velocity(w, r);
        assert!((v2.x - v3.x).abs() < 1e-15 && (v2.y - v3.y).abs() < 1e-15 && v3.z == 0.0);
        let t3 = Vec3::new(r.x, r.y, 0.0).cross(Vec3::new(f.x, f.y, 0.0));
        assert!((D2::torque(r, f) - t3.z).abs() < 1e-15);
    }
}
