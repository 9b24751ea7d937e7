//! Small rigid-body helpers shared by the modules (nalgebra types only).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation vector (axis · angle, angle in [0, π]) of a rotation matrix.
/// Goes through the unit quaternion, which keeps full relative precision for
/// small angles (the matrix-trace route loses ~half the digits there).
pub fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)).scaled_axis()
}

/// Rotation matrix of a rotation vector (Rodrigues' formula).
pub fn rotation_from_vector(w: &Vector3<f64>) -> Matrix3<f64> {
    *Rotation3::new(*w).matrix()
}

/// Unit quaternion of a rotation matrix (re-orthonormalised first).
pub fn quat_from_matrix(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(r))
}

/// Swing–twist decomposition of a rotation about the z axis: (twist angle
/// about z in (−π, π], swing angle ≥ 0), rad; `q = swing · twist`.
pub fn swing_twist_z(q: &UnitQuaternion<f64>) -> (f64, f64) {
    let (w, z) = (q.w, q.k);
    if w.hypot(z) < 1e-15 {
        // A half turn about an in-plane axis: no twist defined.
        return (0.0, std::f64::consts::PI);
    }
    let mut twist = 2.0 * z.atan2(w);
    if twist > std::f64::consts::PI {
        twist -= std::f64::consts::TAU;
    } else if twist <= -std::f64::consts::PI {
        twist += std::f64::consts::TAU;
    }
    let tq = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), twist);
    let swing = (q * tq.inverse()).angle();
    (twist, swing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.4, 0.9);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn rotation_vector_small_angle_precision() {
        let w = Vector3::new(1e-6, -2e-6, 0.5e-6);
        let r = rotation_from_vector(&w);
        assert!((rotation_vector(&r) - w).norm() < 1e-15);
    }

    #[test]
    fn rotation_vector_round_trip() {
        let w = Vector3::new(0.2, -0.5, 1.1);
        let r = rotation_from_vector(&w);
        assert!((rotation_vector(&r) - w).norm() < 1e-12);
    }
}
