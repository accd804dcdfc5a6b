//! The head's pose from the mesh's 3-D points: the face's own axes, across from the outer eye
//! corners and up from the chin to the top of the forehead, made orthonormal. The mesh's z is
//! in the same pixels as x and y, smaller towards the camera.

use glam::Vec3;

/// The mesh vertices that set the axes: the outer eye corners (image left, image right), the
/// chin and the top of the forehead.
const EYE_RIGHT: usize = 33;
const EYE_LEFT: usize = 263;
const CHIN: usize = 152;
const FOREHEAD: usize = 10;

/// The head's rotation, radians.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HeadPose {
    /// About the vertical: positive when the face's left side (the image's right) turns away,
    /// so that the nose moves towards the image's right (the sign of
    /// [`crate::landmarks::turn::HeadTurn`]).
    pub yaw: f32,
    /// About the ear-to-ear axis: positive when the chin comes forward (the face looks up),
    /// 0 where the chin and the top of the forehead are at one depth.
    pub pitch: f32,
    /// In the picture's plane: positive clockwise on screen (the face's right eye higher).
    pub roll: f32,
}

impl HeadPose {
    /// The pose of a 468-point mesh.
    pub fn of(mesh: &[Vec3]) -> HeadPose {
        let across = (mesh[EYE_LEFT] - mesh[EYE_RIGHT]).normalize_or(Vec3::X);
        let up = mesh[FOREHEAD] - mesh[CHIN];
        let down = (-up + across * up.dot(across)).normalize_or(Vec3::Y);
        HeadPose {
            yaw: across.z.clamp(-1.0, 1.0).asin(),
            pitch: (-down.z).clamp(-1.0, 1.0).asin(),
            roll: across.y.atan2(across.x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{EulerRot, Quat};

    fn face(rotation: Quat) -> Vec<Vec3> {
        let mut mesh = vec![Vec3::ZERO; 468];
        mesh[EYE_RIGHT] = Vec3::new(-40.0, -20.0, 0.0);
        mesh[EYE_LEFT] = Vec3::new(40.0, -20.0, 0.0);
        mesh[CHIN] = Vec3::new(0.0, 80.0, 0.0);
        mesh[FOREHEAD] = Vec3::new(0.0, -90.0, 0.0);
        mesh.iter().map(|p| rotation * *p).collect()
    }

    #[test]
    fn a_turned_face_reads_its_turn() {
        assert_eq!(
            HeadPose::of(&face(Quat::IDENTITY)),
            HeadPose { yaw: 0.0, pitch: 0.0, roll: 0.0 }
        );
        // Turned about the vertical (y) so that the image-right eye goes away (+z).
        let yaw = HeadPose::of(&face(Quat::from_rotation_y(-0.5)));
        assert!((yaw.yaw - 0.5).abs() < 1e-5 && yaw.pitch.abs() < 1e-5, "{yaw:?}");
        // Rolled clockwise on screen (y down): the image-right eye lower.
        let roll = HeadPose::of(&face(Quat::from_rotation_z(0.3)));
        assert!((roll.roll - 0.3).abs() < 1e-5 && roll.yaw.abs() < 1e-5, "{roll:?}");
        // The chin forward (towards the camera, -z).
        let up = HeadPose::of(&face(Quat::from_rotation_x(-0.2)));
        assert!((up.pitch - 0.2).abs() < 1e-5, "{up:?}");
        let all = HeadPose::of(&face(Quat::from_euler(EulerRot::ZYX, 0.3, -0.4, 0.0)));
        assert!((all.roll - 0.3).abs() < 1e-4 && (all.yaw - 0.4).abs() < 1e-4, "{all:?}");
    }
}
