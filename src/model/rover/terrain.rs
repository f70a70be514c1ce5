//! The terrain: a plane with a grade and a side slope, and gravity. The rover's terrain
//! frame W has the plane as z = 0, so the slopes enter only through the direction of
//! gravity in W: g_W = g·(−sin α, −cos α·sin γ, −cos α·cos γ), with α the grade (the plane
//! rises along +x, the rover's initial heading) and γ the side slope (it rises along +y).

use super::body::{Scalar, V3};
use crate::params::rover::Ix;

/// A planar terrain and the gravity acting on the rover.
#[derive(Debug, Clone, Copy)]
pub struct Terrain<T> {
    /// Gravity in the terrain frame, m/s².
    pub gravity: V3<T>,
}

impl<T: Scalar> Terrain<T> {
    pub fn new(ix: &Ix, x: &[T]) -> Self {
        let (g, a, c) = (x[ix.g], x[ix.grade], x[ix.side_slope]);
        let (sa, ca) = a.sin_cos();
        let (sc, cc) = c.sin_cos();
        Terrain {
            gravity: V3::new(-g * sa, -g * ca * sc, -g * ca * cc),
        }
    }

    /// Height of a point above the terrain plane.
    pub fn height(&self, p: &V3<T>) -> T {
        p.z()
    }
}
