//! Flat walls: a plane (optionally only a disc of it) that acts on grains like an infinitely
//! heavy, fixed grain under the same contact law (`docs/model.md`, Walls and the
//! table). Used by the physics tests and by the 3D table.

use super::dim::{Dim, Linear};
use serde::{Deserialize, Serialize};

/// A flat wall: grains live on the side its `normal` points to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Wall<D: Dim> {
    /// A point of the plane [d].
    pub point: D::Vector,
    /// Unit normal, pointing into the grains' side.
    pub normal: D::Vector,
    /// If set, only the part of the plane within this distance of `point` acts (a disc in 3D,
    /// a segment in 2D) [d].
    pub radius: Option<f64>,
}

impl<D: Dim> Wall<D> {
    /// A wall through `point` with `normal` (normalised here).
    pub fn new(point: D::Vector, normal: D::Vector, radius: Option<f64>) -> Self {
        Wall {
            point,
            normal: normal * (1.0 / normal.norm()),
            radius,
        }
    }

    /// The signed distance [d] of `x` from the wall's plane, positive on the grains' side.
    #[inline(always)]
    pub fn distance(&self, x: D::Vector) -> f64 {
        (x - self.point).dot(self.normal)
    }

    /// The overlap [d] of a grain of radius `r` at `x` with the wall, if they touch. Grains behind
    /// the plane (their centre more than r below it) or outside the disc do not touch.
    #[inline(always)]
    pub fn overlap(&self, x: D::Vector, r: f64) -> Option<f64> {
        let dist = self.distance(x);
        if dist >= r || dist <= -r {
            return None;
        }
        if let Some(radius) = self.radius {
            let lateral = (x - self.point) - self.normal * dist;
            if lateral.norm2() > radius * radius {
                return None;
            }
        }
        Some(r - dist)
    }
}
