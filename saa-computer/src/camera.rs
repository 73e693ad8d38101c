//! What the SAA computer knows of each camera: its calibration and mount,
//! as the aircraft's configuration gives it (not the renderer's model).

use nalgebra::Matrix3;
use vision::PinholeCamera;

/// One camera of the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    pub name: String,
    pub pinhole: PinholeCamera,
    /// Body ← camera (the mount).
    pub body_from_cam: Matrix3<f64>,
    /// A colour sensor (RGB8): the vision works on its luma; an external
    /// computer may take the colour.
    pub colour: bool,
}

impl CameraModel {
    /// One pixel as an angle at the centre, rad.
    pub fn pixel_rad(&self) -> f64 {
        1.0 / self.pinhole.fx
    }

    /// How nearly the boresight looks along the body's x axis (1: straight ahead).
    pub fn forwardness(&self) -> f64 {
        self.body_from_cam[(0, 2)]
    }
}
