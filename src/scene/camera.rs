//! The `[camera]` table of a scene: where `wavesph render` and `wavesph figure` look from by
//! default, so that a scene's pictures frame what matters in it.

use super::SceneError;
use serde::{Deserialize, Serialize};

/// A camera preset: the eye, what it looks at and the vertical field of view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPreset {
    /// Where the camera is (m).
    pub eye: [f32; 3],
    /// What it looks at (m).
    pub target: [f32; 3],
    /// Vertical field of view (degrees), in (0, 180).
    #[serde(default = "default_fov")]
    pub fov: f32,
}

fn default_fov() -> f32 {
    35.0
}

impl CameraPreset {
    /// Rejects non-finite coordinates, an eye on its target and a field of view outside
    /// (0, 180) degrees, naming the key under `camera`.
    pub fn validate(&self, file: &str) -> Result<(), SceneError> {
        let err = |key: &str, problem: String| SceneError {
            file: file.into(),
            key: format!("camera.{key}"),
            problem,
        };
        for (name, v) in [("eye", self.eye), ("target", self.target)] {
            if let Some(k) = v.iter().position(|c| !c.is_finite()) {
                return Err(err(
                    &format!("{name}[{k}]"),
                    format!("{} is not a finite number", v[k]),
                ));
            }
        }
        if glam::Vec3::from(self.eye).distance(self.target.into()) < 1e-6 {
            return Err(err(
                "target",
                "the camera's target is its eye: it looks nowhere".into(),
            ));
        }
        if !(self.fov > 0.0 && self.fov < 180.0) {
            return Err(err(
                "fov",
                format!("{} degrees is outside (0, 180)", self.fov),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;

    const TANK: &str = r#"
        [domain]
        min = [0.0, 0.0, 0.0]
        max = [0.2, 0.2, 0.2]
        [particles]
        spacing = 0.02
        [[fluid]]
        min = [0.0, 0.0, 0.0]
        max = [0.1, 0.1, 0.1]
    "#;

    fn check(table: &str) -> Result<Scene, crate::scene::SceneError> {
        let scene = Scene::parse(&format!("{TANK}\n[camera]\n{table}"), "t.toml")?;
        scene.validate("t.toml")?;
        Ok(scene)
    }

    #[test]
    fn a_camera_table_takes_eye_target_and_a_default_fov() {
        assert!(Scene::parse(TANK, "t.toml").unwrap().camera.is_none());
        let c = check("eye = [1.0, 2.0, 3.0]\ntarget = [0.1, 0.1, 0.1]")
            .unwrap()
            .camera
            .unwrap();
        assert_eq!((c.eye, c.target, c.fov), ([1.0, 2.0, 3.0], [0.1; 3], 35.0));
    }

    #[test]
    fn bad_camera_values_name_their_key() {
        let e = check("eye = [1.0, nan, 3.0]\ntarget = [0.0, 0.0, 0.0]").unwrap_err();
        assert_eq!(e.key, "camera.eye[1]");
        let e = check("eye = [1.0, 1.0, 1.0]\ntarget = [1.0, 1.0, 1.0]").unwrap_err();
        assert_eq!(e.key, "camera.target");
        let e = check("eye = [1.0, 1.0, 1.0]\ntarget = [0.0, 0.0, 0.0]\nfov = 180.0").unwrap_err();
        assert_eq!(e.key, "camera.fov");
        let e = check("eye = [1.0, 1.0, 1.0]\ntarget = [0.0, 0.0, 0.0]\nzoom = 2.0").unwrap_err();
        assert!(e.problem.contains("unknown field `zoom`"), "{}", e.problem);
        let e = check("eye = [1.0, 1.0, 1.0]").unwrap_err();
        assert!(
            e.problem.contains("missing field `target`"),
            "{}",
            e.problem
        );
    }
}
