//! Rigid-body kinematics and dynamics of the rover, generic over the scalar (f64 or a dual
//! number): 3-vectors, unit quaternions, the symmetric inertia tensor and its inverse,
//! and the Newton–Euler equations for a body with forces applied at points.
//!
//! Frames: the terrain frame W is inertial, with x along the rover's initial heading in
//! the terrain plane, y to its left, z along the terrain normal (the terrain is the plane
//! z = 0 of W). The body frame B is fixed in the chassis at the centre of gravity, x
//! forward, y left, z up. The attitude is the unit quaternion q that rotates B into W.

use num_dual::DualNum;
use std::ops::{Add, Mul, Neg, Sub};

/// The scalar every rover computation is generic over: f64, or a dual number carrying one
/// directional derivative.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync + 'static {
    /// The derivative part (0 for f64), for the adaptive integrator's error control.
    fn tangent(&self) -> f64;
}

impl Scalar for f64 {
    fn tangent(&self) -> f64 {
        0.0
    }
}

impl Scalar for num_dual::Dual64 {
    fn tangent(&self) -> f64 {
        self.eps
    }
}

/// A 3-vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<T>(pub [T; 3]);

impl<T: Scalar> V3<T> {
    pub fn new(x: T, y: T, z: T) -> Self {
        V3([x, y, z])
    }
    pub fn zero() -> Self {
        V3([T::zero(); 3])
    }
    pub fn from_f64(v: [f64; 3]) -> Self {
        V3([T::from(v[0]), T::from(v[1]), T::from(v[2])])
    }
    pub fn x(&self) -> T {
        self.0[0]
    }
    pub fn y(&self) -> T {
        self.0[1]
    }
    pub fn z(&self) -> T {
        self.0[2]
    }
    pub fn dot(&self, o: &V3<T>) -> T {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }
    pub fn cross(&self, o: &V3<T>) -> V3<T> {
        let [a, b, c] = self.0;
        let [d, e, f] = o.0;
        V3([b * f - c * e, c * d - a * f, a * e - b * d])
    }
    pub fn scale(&self, s: T) -> V3<T> {
        V3([self.0[0] * s, self.0[1] * s, self.0[2] * s])
    }
    pub fn norm(&self) -> T {
        self.dot(self).sqrt()
    }
    pub fn re(&self) -> [f64; 3] {
        [self.0[0].re(), self.0[1].re(), self.0[2].re()]
    }
}

impl<T: Scalar> Add for V3<T> {
    type Output = V3<T>;
    fn add(self, o: V3<T>) -> V3<T> {
        V3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl<T: Scalar> Sub for V3<T> {
    type Output = V3<T>;
    fn sub(self, o: V3<T>) -> V3<T> {
        V3([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

impl<T: Scalar> Neg for V3<T> {
    type Output = V3<T>;
    fn neg(self) -> V3<T> {
        V3([-self.0[0], -self.0[1], -self.0[2]])
    }
}

impl<T: Scalar> Mul<T> for V3<T> {
    type Output = V3<T>;
    fn mul(self, s: T) -> V3<T> {
        self.scale(s)
    }
}

/// A quaternion w + xi + yj + zk (not necessarily unit; `rotate` normalises).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat<T> {
    pub w: T,
    pub v: V3<T>,
}

impl<T: Scalar> Quat<T> {
    pub fn identity() -> Self {
        Quat {
            w: T::one(),
            v: V3::zero(),
        }
    }

    /// From roll φ (about x), pitch θ (about y), yaw ψ (about z), applied as
    /// R = R_z(ψ)·R_y(θ)·R_x(φ) (aerospace ZYX convention).
    pub fn from_euler(roll: T, pitch: T, yaw: T) -> Self {
        let (sr, cr) = (roll * 0.5).sin_cos();
        let (sp, cp) = (pitch * 0.5).sin_cos();
        let (sy, cy) = (yaw * 0.5).sin_cos();
        Quat {
            w: cr * cp * cy + sr * sp * sy,
            v: V3([
                sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy,
            ]),
        }
    }

    pub fn norm2(&self) -> T {
        self.w * self.w + self.v.dot(&self.v)
    }

    pub fn normalized(&self) -> Self {
        let inv = self.norm2().sqrt().recip();
        Quat {
            w: self.w * inv,
            v: self.v.scale(inv),
        }
    }

    /// The rotation matrix of the normalised quaternion, rows of R (B → W).
    pub fn matrix(&self) -> [[T; 3]; 3] {
        let q = self.normalized();
        let (w, [x, y, z]) = (q.w, q.v.0);
        let two = T::from(2.0);
        let one = T::one();
        [
            [
                one - two * (y * y + z * z),
                two * (x * y - w * z),
                two * (x * z + w * y),
            ],
            [
                two * (x * y + w * z),
                one - two * (x * x + z * z),
                two * (y * z - w * x),
            ],
            [
                two * (x * z - w * y),
                two * (y * z + w * x),
                one - two * (x * x + y * y),
            ],
        ]
    }

    /// q̇ = ½·q ⊗ (0, ω) for a body angular velocity ω (body frame).
    pub fn derivative(&self, omega_b: &V3<T>) -> Quat<T> {
        let half = T::from(0.5);
        Quat {
            w: -self.v.dot(omega_b) * half,
            v: (omega_b.scale(self.w) + self.v.cross(omega_b)).scale(half),
        }
    }

    /// Roll, pitch, yaw (ZYX) of the normalised quaternion. Pitch is clamped to ±π/2.
    pub fn euler(&self) -> (T, T, T) {
        let r = self.matrix();
        let roll = r[2][1].atan2(r[2][2]);
        let sp = -r[2][0];
        let pitch = if sp.re() >= 1.0 {
            T::from(std::f64::consts::FRAC_PI_2)
        } else if sp.re() <= -1.0 {
            T::from(-std::f64::consts::FRAC_PI_2)
        } else {
            sp.asin()
        };
        let yaw = r[1][0].atan2(r[0][0]);
        (roll, pitch, yaw)
    }
}

/// Multiply a matrix (rows) by a vector.
pub fn mat_vec<T: Scalar>(m: &[[T; 3]; 3], v: &V3<T>) -> V3<T> {
    V3([
        m[0][0] * v.0[0] + m[0][1] * v.0[1] + m[0][2] * v.0[2],
        m[1][0] * v.0[0] + m[1][1] * v.0[1] + m[1][2] * v.0[2],
        m[2][0] * v.0[0] + m[2][1] * v.0[1] + m[2][2] * v.0[2],
    ])
}

/// Multiply the transpose of a matrix (rows) by a vector.
pub fn mat_t_vec<T: Scalar>(m: &[[T; 3]; 3], v: &V3<T>) -> V3<T> {
    V3([
        m[0][0] * v.0[0] + m[1][0] * v.0[1] + m[2][0] * v.0[2],
        m[0][1] * v.0[0] + m[1][1] * v.0[1] + m[2][1] * v.0[2],
        m[0][2] * v.0[0] + m[1][2] * v.0[1] + m[2][2] * v.0[2],
    ])
}

/// A symmetric inertia tensor about the CG (body frame) and its inverse.
#[derive(Debug, Clone, Copy)]
pub struct Inertia<T> {
    pub m: [[T; 3]; 3],
    pub inv: [[T; 3]; 3],
}

impl<T: Scalar> Inertia<T> {
    /// From the tensor entries I_xx, I_yy, I_zz, I_xy, I_xz, I_yz. `None` when the tensor is
    /// not positive definite (all leading minors must be > 0).
    pub fn new(e: [T; 6]) -> Option<Self> {
        let [xx, yy, zz, xy, xz, yz] = e;
        let m = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]];
        let c00 = yy * zz - yz * yz;
        let c01 = xz * yz - xy * zz;
        let c02 = xy * yz - xz * yy;
        let det = xx * c00 + xy * c01 + xz * c02;
        let minor2 = xx * yy - xy * xy;
        if !(xx.re() > 0.0 && minor2.re() > 0.0 && det.re() > 0.0) {
            return None;
        }
        let inv_det = det.recip();
        let c11 = xx * zz - xz * xz;
        let c12 = xy * xz - xx * yz;
        let c22 = minor2;
        let inv = [
            [c00 * inv_det, c01 * inv_det, c02 * inv_det],
            [c01 * inv_det, c11 * inv_det, c12 * inv_det],
            [c02 * inv_det, c12 * inv_det, c22 * inv_det],
        ];
        Some(Inertia { m, inv })
    }

    /// ω̇ = I⁻¹·(M − ω × I·ω) (Euler's equations in the body frame).
    pub fn angular_acceleration(&self, omega: &V3<T>, moment: &V3<T>) -> V3<T> {
        let h = mat_vec(&self.m, omega);
        mat_vec(&self.inv, &(*moment - omega.cross(&h)))
    }

    /// Rotational kinetic energy ½·ωᵀIω.
    pub fn energy(&self, omega: &V3<T>) -> T {
        mat_vec(&self.m, omega).dot(omega) * 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_matrix_and_euler_round_trip() {
        let (r, p, y) = (0.1, -0.2, 0.7);
        let q = Quat::<f64>::from_euler(r, p, y);
        let (r2, p2, y2) = q.euler();
        assert!((r - r2).abs() < 1e-14 && (p - p2).abs() < 1e-14 && (y - y2).abs() < 1e-14);
        let m = q.matrix();
        // orthonormal
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
                assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn inertia_inverse_is_an_inverse() {
        let i = Inertia::<f64>::new([0.02, 0.03, 0.04, 0.001, -0.002, 0.0005]).unwrap();
        for r in 0..3 {
            for c in 0..3 {
                let d: f64 = (0..3).map(|k| i.m[r][k] * i.inv[k][c]).sum();
                assert!((d - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(Inertia::<f64>::new([0.01, 0.01, 0.01, 0.02, 0.0, 0.0]).is_none());
    }
}
