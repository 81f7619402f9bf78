//! The on-disk camera frame: what four RGB-D cameras saw at one instant, with the robot's state.
//!
//! A frame is a directory:
//! ```text
//! frame.json            metadata (below)
//! cam0_depth.png ...    16-bit grey PNG, depth along the optical axis in millimetres, 0 = no reading
//! cam0_color.png ...    8-bit RGB PNG of the same size, registered to the depth image
//! ```
//! `frame.json`:
//! ```json
//! { "format": "robocook-frame/1", "timestamp_s": 12.5, "frame_id": 3,
//!   "cameras": [ { "name": "cam0", "width": 640, "height": 360,
//!                  "fx": 447.2, "fy": 447.2, "cx": 320.0, "cy": 180.0,
//!                  "world_from_camera": [[r00, r01, r02, tx], [..], [..], [0, 0, 0, 1]],
//!                  "depth": "cam0_depth.png", "color": "cam0_color.png" } ],
//!   "robot": { "ee_pose": [x, y, z, qx, qy, qz, qw], "gripper_width_m": 0.04, "tool": "gripper_sym_rod" } }
//! ```
//! Camera frames are optical frames (z forward, x right, y down); `world_from_camera` is row-major, metres.
//! `ee_pose` is the Panda flange in the world; `tool` is the held tool's name or null. The simulated cameras write
//! this format, perception reads it, and a real camera driver can write it too.
use crate::pose::{pose_from_matrix, pose_from_xyz_quat, pose_to_matrix, pose_to_xyz_quat};
use crate::{CoreError, ToolKind};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The format tag written in `frame.json`.
pub const FRAME_FORMAT: &str = "robocook-frame/1";

/// Pinhole intrinsics of one camera, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along x, px.
    pub fx: f32,
    /// Focal length along y, px.
    pub fy: f32,
    /// Principal point x, px.
    pub cx: f32,
    /// Principal point y, px.
    pub cy: f32,
}

impl CameraIntrinsics {
    /// A RealSense D415-like camera at `width` x `height` (the reference: 1280 x 720 with fx = fy = 894.497, scaled).
    pub fn d415(width: u32, height: u32) -> Self {
        let f = 894.497 * width as f32 / 1280.0;
        Self { width, height, fx: f, fy: f, cx: 0.5 * width as f32, cy: 0.5 * height as f32 }
    }
}

/// One camera's images and calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraView {
    /// Camera name, e.g. `cam0`.
    pub name: String,
    /// Intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// `world_from_camera` (optical frame).
    pub world_from_camera: Isometry3<f32>,
    /// Depth, mm, row-major `height x width`, 0 = no reading.
    pub depth_mm: Vec<u16>,
    /// Colour, row-major `height x width` RGB8.
    pub color: Vec<[u8; 3]>,
}

/// The robot's state at the instant of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotSnapshot {
    /// `world_from_ee`: the Panda flange.
    pub ee_pose: Isometry3<f32>,
    /// Gripper opening (distance between the finger frames), m.
    pub gripper_width_m: f32,
    /// The tool held, if any.
    pub tool: Option<ToolKind>,
}

/// What the four cameras saw at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraFrame {
    /// Time of capture, s.
    pub timestamp_s: f64,
    /// Sequence number.
    pub frame_id: u64,
    /// One entry per camera.
    pub views: Vec<CameraView>,
    /// Robot state.
    pub robot: Option<RobotSnapshot>,
}

/// One camera's images and calibration, borrowed: what perception reads. A [`CameraView`] lends one
/// ([`CameraView::as_view_ref`]); the IPC cell lends one straight from the shared memory the cell wrote, so that a
/// frame reaches perception without a copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewRef<'a> {
    /// Camera name.
    pub name: &'a str,
    /// Intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// `world_from_camera` (optical frame).
    pub world_from_camera: Isometry3<f32>,
    /// Depth, mm, row-major `height x width`, 0 = no reading.
    pub depth_mm: &'a [u16],
    /// Colour, row-major `height x width` RGB8.
    pub color: &'a [[u8; 3]],
}

impl CameraView {
    /// The view, borrowed.
    pub fn as_view_ref(&self) -> ViewRef<'_> {
        ViewRef {
            name: &self.name,
            intrinsics: self.intrinsics,
            world_from_camera: self.world_from_camera,
            depth_mm: &self.depth_mm,
            color: &self.color,
        }
    }
}

impl ViewRef<'_> {
    /// An owned copy.
    pub fn to_view(&self) -> CameraView {
        CameraView {
            name: self.name.to_string(),
            intrinsics: self.intrinsics,
            world_from_camera: self.world_from_camera,
            depth_mm: self.depth_mm.to_vec(),
            color: self.color.to_vec(),
        }
    }
}

/// A frame whose images are borrowed (see [`ViewRef`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRef<'a> {
    /// Time of capture, s.
    pub timestamp_s: f64,
    /// Sequence number.
    pub frame_id: u64,
    /// One entry per camera.
    pub views: Vec<ViewRef<'a>>,
    /// Robot state.
    pub robot: Option<RobotSnapshot>,
}

impl CameraFrame {
    /// The frame, borrowed.
    pub fn as_frame_ref(&self) -> FrameRef<'_> {
        FrameRef {
            timestamp_s: self.timestamp_s,
            frame_id: self.frame_id,
            views: self.views.iter().map(CameraView::as_view_ref).collect(),
            robot: self.robot.clone(),
        }
    }
}

impl FrameRef<'_> {
    /// An owned copy.
    pub fn to_frame(&self) -> CameraFrame {
        CameraFrame {
            timestamp_s: self.timestamp_s,
            frame_id: self.frame_id,
            views: self.views.iter().map(ViewRef::to_view).collect(),
            robot: self.robot.clone(),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraJson {
    name: String,
    width: u32,
    height: u32,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    world_from_camera: [[f32; 4]; 4],
    depth: String,
    color: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotJson {
    ee_pose: Vec<f32>,
    gripper_width_m: f32,
    tool: Option<String>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameJson {
    format: String,
    timestamp_s: f64,
    frame_id: u64,
    cameras: Vec<CameraJson>,
    robot: Option<RobotJson>,
}

fn frame_err(path: &Path, reason: impl Into<String>) -> CoreError {
    CoreError::Frame { path: path.to_owned(), reason: reason.into() }
}

/// Reads a frame directory (see the module docs).
pub fn read_frame(dir: &Path) -> Result<CameraFrame, CoreError> {
    let json_path = dir.join("frame.json");
    let text = std::fs::read_to_string(&json_path).map_err(|e| CoreError::io(&json_path, e))?;
    let meta: FrameJson = serde_json::from_str(&text).map_err(|e| frame_err(&json_path, e.to_string()))?;
    if meta.format != FRAME_FORMAT {
        return Err(frame_err(&json_path, format!("format '{}', expected '{FRAME_FORMAT}'", meta.format)));
    }
    if meta.cameras.is_empty() {
        return Err(frame_err(&json_path, "no camera"));
    }
    let mut views = Vec::with_capacity(meta.cameras.len());
    for cam in &meta.cameras {
        let intr =
            CameraIntrinsics { width: cam.width, height: cam.height, fx: cam.fx, fy: cam.fy, cx: cam.cx, cy: cam.cy };
        if !(intr.fx > 0.0 && intr.fy > 0.0) || intr.width == 0 || intr.height == 0 {
            return Err(frame_err(&json_path, format!("camera {}: bad intrinsics {intr:?}", cam.name)));
        }
        let world_from_camera = pose_from_matrix(&cam.world_from_camera)
            .map_err(|e| frame_err(&json_path, format!("camera {}: {e}", cam.name)))?;
        let depth_path = dir.join(&cam.depth);
        let depth = image::open(&depth_path).map_err(|e| frame_err(&depth_path, e.to_string()))?;
        let depth = match depth {
            image::DynamicImage::ImageLuma16(d) => d,
            other => {
                return Err(frame_err(&depth_path, format!("depth must be 16-bit grey, got {:?}", other.color())));
            }
        };
        let color_path = dir.join(&cam.color);
        let color = image::open(&color_path).map_err(|e| frame_err(&color_path, e.to_string()))?.to_rgb8();
        for (what, w, h, p) in [
            ("depth", depth.width(), depth.height(), &depth_path),
            ("colour", color.width(), color.height(), &color_path),
        ] {
            if (w, h) != (intr.width, intr.height) {
                return Err(frame_err(
                    p,
                    format!("{what} image is {w}x{h}, intrinsics say {}x{}", intr.width, intr.height),
                ));
            }
        }
        views.push(CameraView {
            name: cam.name.clone(),
            intrinsics: intr,
            world_from_camera,
            depth_mm: depth.into_raw(),
            color: color.pixels().map(|p| p.0).collect(),
        });
    }
    let robot = match meta.robot {
        None => None,
        Some(r) => Some(RobotSnapshot {
            ee_pose: pose_from_xyz_quat(&r.ee_pose).map_err(|e| frame_err(&json_path, e.to_string()))?,
            gripper_width_m: r.gripper_width_m,
            tool: r.tool.as_deref().map(ToolKind::from_name).transpose()?,
        }),
    };
    Ok(CameraFrame { timestamp_s: meta.timestamp_s, frame_id: meta.frame_id, views, robot })
}

/// One camera's images as PNG files in memory: (16-bit grey depth in millimetres, RGB8 colour), as a frame directory
/// holds them, fast-compressed (a recording writes them for every frame it keeps).
pub fn view_pngs(v: &ViewRef<'_>) -> Result<(Vec<u8>, Vec<u8>), CoreError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let (w, h) = (v.intrinsics.width, v.intrinsics.height);
    let n = (w * h) as usize;
    let bad = |reason: String| CoreError::Frame { path: PathBuf::from(v.name), reason };
    if v.depth_mm.len() != n || v.color.len() != n {
        return Err(bad(format!("images do not match {w}x{h}")));
    }
    let encode = |img: image::DynamicImage| -> Result<Vec<u8>, CoreError> {
        let mut out = Vec::new();
        let enc = PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Sub);
        img.write_with_encoder(enc).map_err(|e| bad(e.to_string()))?;
        Ok(out)
    };
    let depth = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, v.depth_mm.to_vec()).expect("size checked");
    let color = image::RgbImage::from_raw(w, h, v.color.as_flattened().to_vec()).expect("size checked");
    Ok((encode(depth.into())?, encode(color.into())?))
}

/// Writes a frame directory (created if missing). Returns the path of `frame.json`.
pub fn write_frame(dir: &Path, frame: &CameraFrame) -> Result<PathBuf, CoreError> {
    std::fs::create_dir_all(dir).map_err(|e| CoreError::io(dir, e))?;
    let mut cameras = Vec::new();
    for v in &frame.views {
        let (w, h) = (v.intrinsics.width, v.intrinsics.height);
        let n = (w * h) as usize;
        if v.depth_mm.len() != n || v.color.len() != n {
            return Err(frame_err(dir, format!("camera {}: images do not match {w}x{h}", v.name)));
        }
        let depth_name = format!("{}_depth.png", v.name);
        let color_name = format!("{}_color.png", v.name);
        let depth =
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, v.depth_mm.clone()).expect("size checked");
        depth.save(dir.join(&depth_name)).map_err(|e| frame_err(&dir.join(&depth_name), e.to_string()))?;
        let flat: Vec<u8> = v.color.iter().flatten().copied().collect();
        let color = image::RgbImage::from_raw(w, h, flat).expect("size checked");
        color.save(dir.join(&color_name)).map_err(|e| frame_err(&dir.join(&color_name), e.to_string()))?;
        let i = v.intrinsics;
        cameras.push(CameraJson {
            name: v.name.clone(),
            width: w,
            height: h,
            fx: i.fx,
            fy: i.fy,
            cx: i.cx,
            cy: i.cy,
            world_from_camera: pose_to_matrix(&v.world_from_camera),
            depth: depth_name,
            color: color_name,
        });
    }
    let meta = FrameJson {
        format: FRAME_FORMAT.into(),
        timestamp_s: frame.timestamp_s,
        frame_id: frame.frame_id,
        cameras,
        robot: frame.robot.as_ref().map(|r| RobotJson {
            ee_pose: pose_to_xyz_quat(&r.ee_pose).to_vec(),
            gripper_width_m: r.gripper_width_m,
            tool: r.tool.map(|t| t.name().to_string()),
        }),
    };
    let path = dir.join("frame.json");
    let text = serde_json::to_string_pretty(&meta).expect("frame metadata serialises");
    std::fs::write(&path, text).map_err(|e| CoreError::io(&path, e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny_frame() -> CameraFrame {
        let intr = CameraIntrinsics::d415(8, 4);
        CameraFrame {
            timestamp_s: 1.5,
            frame_id: 7,
            views: vec![CameraView {
                name: "cam0".into(),
                intrinsics: intr,
                world_from_camera: Isometry3::translation(0.1, 0.2, 0.5),
                depth_mm: (0..32).map(|i| 400 + i as u16).collect(),
                color: (0..32).map(|i| [i as u8, 100, 200]).collect(),
            }],
            robot: Some(RobotSnapshot {
                ee_pose: Isometry3::identity(),
                gripper_width_m: 0.03,
                tool: Some(ToolKind::PressSquare),
            }),
        }
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let f = tiny_frame();
        write_frame(dir.path(), &f).unwrap();
        let g = read_frame(dir.path()).unwrap();
        assert_eq!(g.views[0].depth_mm, f.views[0].depth_mm);
        assert_eq!(g.views[0].color, f.views[0].color);
        assert_eq!(g.robot.unwrap().tool, Some(ToolKind::PressSquare));
        assert!(
            (g.views[0].world_from_camera.translation.vector - f.views[0].world_from_camera.translation.vector).norm()
                < 1e-6
        );
    }

    #[test]
    fn missing_and_malformed_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(read_frame(dir.path()), Err(CoreError::Io { .. })));
        write_frame(dir.path(), &tiny_frame()).unwrap();
        std::fs::write(dir.path().join("cam0_depth.png"), b"garbage").unwrap();
        assert!(matches!(read_frame(dir.path()), Err(CoreError::Frame { .. })));
        std::fs::write(dir.path().join("frame.json"), b"{\"format\": 3}").unwrap();
        assert!(matches!(read_frame(dir.path()), Err(CoreError::Frame { .. })));
    }

    #[test]
    fn wrong_depth_type_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        write_frame(dir.path(), &tiny_frame()).unwrap();
        image::RgbImage::new(8, 4).save(dir.path().join("cam0_depth.png")).unwrap();
        let e = read_frame(dir.path()).unwrap_err();
        assert!(e.to_string().contains("16-bit"), "{e}");
    }
}
