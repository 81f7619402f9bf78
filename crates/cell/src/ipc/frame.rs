//! The camera frames the cell publishes: a [`FrameHeader`] with each camera's [`ViewHeader`], and the images in the
//! payload at the offsets it gives, each [`IMAGE_ALIGN`]-aligned so the executive reads depth in place.
use super::response::{Pose, RobotState};
use super::{FramePublisher, IpcError, MAX_VIEWS, ice};
use iceoryx2::prelude::*;
use robocook_core::frame::{CameraFrame, CameraIntrinsics, ViewRef};

/// One camera of a frame: where its images lie in the payload.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct ViewHeader {
    /// The camera's name, UTF-8, zero-padded.
    pub name: [u8; 16],
    /// Image width and height, px.
    pub size: [u32; 2],
    /// fx, fy, cx, cy, px.
    pub intrinsics: [f32; 4],
    /// `world_from_camera` (optical frame).
    pub world_from_camera: Pose,
    /// Byte offset of the depth image (u16 little-endian, mm, row-major) in the payload.
    pub depth_offset: u64,
    /// Byte offset of the colour image (RGB8, row-major) in the payload.
    pub color_offset: u64,
}

/// The header of a frame sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FrameHeader {
    /// Sequence number.
    pub frame_id: u64,
    /// Time of capture, s.
    pub timestamp_s: f64,
    /// Cameras in use (the first `n_views` of `views`).
    pub n_views: u32,
    /// 1 when `robot` holds the robot's state at the frame's instant.
    pub has_robot: u32,
    /// The robot at the frame's instant.
    pub robot: RobotState,
    /// The cameras.
    pub views: [ViewHeader; MAX_VIEWS],
}

/// Each image starts at a multiple of this many bytes of the payload (whose start iceoryx2 aligns the same), so that
/// the executive can read a depth image in place as `u16`.
pub const IMAGE_ALIGN: usize = 8;

fn aligned(x: usize) -> usize {
    x.div_ceil(IMAGE_ALIGN) * IMAGE_ALIGN
}

/// Bytes a frame's images take on the wire (each image padded to [`IMAGE_ALIGN`]).
pub fn frame_bytes(frame: &CameraFrame) -> usize {
    frame.views.iter().map(|v| aligned(v.depth_mm.len() * 2) + aligned(v.color.len() * 3)).sum()
}

/// Writes `frame` into a loaned sample and publishes it.
pub fn publish_frame(publisher: &FramePublisher, frame: &CameraFrame) -> Result<(), IpcError> {
    let id = frame.frame_id;
    if frame.views.len() > MAX_VIEWS {
        return Err(IpcError::BadFrame {
            frame_id: id,
            reason: format!("{} cameras, at most {MAX_VIEWS}", frame.views.len()),
        });
    }
    let total = frame_bytes(frame);
    let mut sample = publisher.loan_slice_uninit(total).map_err(ice("loaning a frame"))?;
    let mut header = FrameHeader {
        frame_id: id,
        timestamp_s: frame.timestamp_s,
        n_views: frame.views.len() as u32,
        has_robot: frame.robot.is_some() as u32,
        robot: frame.robot.as_ref().map(|r| RobotState::from_snapshot(r, 0)).unwrap_or_default(),
        views: [ViewHeader::default(); MAX_VIEWS],
    };
    let payload = sample.payload_mut();
    let mut at = 0usize;
    for (v, h) in frame.views.iter().zip(header.views.iter_mut()) {
        let (w, hh) = (v.intrinsics.width as usize, v.intrinsics.height as usize);
        if v.depth_mm.len() != w * hh || v.color.len() != w * hh {
            let reason = format!("camera {}: images do not match its {w}x{hh} intrinsics", v.name);
            return Err(IpcError::BadFrame { frame_id: id, reason });
        }
        let n = v.name.len().min(16);
        h.name[..n].copy_from_slice(&v.name.as_bytes()[..n]);
        h.size = [v.intrinsics.width, v.intrinsics.height];
        h.intrinsics = [v.intrinsics.fx, v.intrinsics.fy, v.intrinsics.cx, v.intrinsics.cy];
        h.world_from_camera = Pose::from(&v.world_from_camera);
        h.depth_offset = at as u64;
        let end = at + write_bytes(&mut payload[at..], &depth_le_bytes(&v.depth_mm));
        at = pad(payload, end);
        h.color_offset = at as u64;
        let end = at + write_bytes(&mut payload[at..], v.color.as_flattened());
        at = pad(payload, end);
    }
    *sample.user_header_mut() = header;
    // SAFETY: the images and the padding after each cover all `total` bytes.
    let sample = unsafe { sample.assume_init() };
    sample.send().map_err(ice("sending a frame"))?;
    Ok(())
}

/// Copies `src` to the front of `dst` (one memcpy); how many bytes.
fn write_bytes(dst: &mut [std::mem::MaybeUninit<u8>], src: &[u8]) -> usize {
    let dst = &mut dst[..src.len()];
    // SAFETY: `dst` holds `src.len()` bytes that do not overlap `src`; writing initialises them.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len()) };
    src.len()
}

/// Zeroes `payload[end..]` up to the next multiple of [`IMAGE_ALIGN`]; that multiple.
fn pad(payload: &mut [std::mem::MaybeUninit<u8>], end: usize) -> usize {
    let to = aligned(end);
    for b in &mut payload[end..to] {
        b.write(0);
    }
    to
}

/// A depth image as the wire's little-endian bytes: on a little-endian machine the image's own memory.
fn depth_le_bytes(d: &[u16]) -> std::borrow::Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        // SAFETY: u16 has no padding and any byte pattern is a valid u8; the length covers the same memory.
        std::borrow::Cow::Borrowed(unsafe { std::slice::from_raw_parts(d.as_ptr().cast::<u8>(), 2 * d.len()) })
    } else {
        std::borrow::Cow::Owned(d.iter().flat_map(|x| x.to_le_bytes()).collect())
    }
}

/// A depth image from the wire's little-endian bytes (`b.len()` even).
fn depth_from_le_bytes(b: &[u8]) -> Vec<u16> {
    let n = b.len() / 2;
    if cfg!(target_endian = "little") {
        let mut v: Vec<u16> = Vec::with_capacity(n);
        // SAFETY: the capacity holds 2n bytes; every one is written before the length is set.
        unsafe {
            std::ptr::copy_nonoverlapping(b.as_ptr(), v.as_mut_ptr().cast::<u8>(), 2 * n);
            v.set_len(n);
        }
        v
    } else {
        b.chunks_exact(2).map(|x| u16::from_le_bytes([x[0], x[1]])).collect()
    }
}

/// Reads a frame sample back into a [`CameraFrame`], checking every offset against the payload.
pub fn read_frame(header: &FrameHeader, payload: &[u8]) -> Result<CameraFrame, IpcError> {
    let mut depth = Vec::new();
    let views = header_views(header, payload, &mut depth)?;
    let views = views.iter().map(ViewRef::to_view).collect();
    let robot = (header.has_robot != 0).then(|| header.robot.snapshot());
    Ok(CameraFrame { timestamp_s: header.timestamp_s, frame_id: header.frame_id, views, robot })
}

/// The cameras of a frame sample, their images borrowed from `payload`: in place where the depth image's bytes lie
/// aligned for `u16` on a little-endian machine (always, from [`publish_frame`]), else copied into `spill`.
pub(crate) fn header_views<'a>(
    header: &'a FrameHeader,
    payload: &'a [u8],
    spill: &'a mut Vec<Vec<u16>>,
) -> Result<Vec<ViewRef<'a>>, IpcError> {
    let id = header.frame_id;
    let bad = |reason: String| IpcError::BadFrame { frame_id: id, reason };
    let n = header.n_views as usize;
    if n > MAX_VIEWS {
        return Err(bad(format!("{n} cameras, at most {MAX_VIEWS}")));
    }
    let mut parts = Vec::with_capacity(n);
    for h in &header.views[..n] {
        let [w, hh] = h.size;
        let px = w as usize * hh as usize;
        let slice = |off: u64, bytes_per_px: usize| {
            let off = usize::try_from(off).map_err(|_| ())?;
            let len = px.checked_mul(bytes_per_px).ok_or(())?;
            payload.get(off..off.checked_add(len).ok_or(())?).ok_or(())
        };
        let depth = slice(h.depth_offset, 2).map_err(|_| bad("depth image beyond the payload".into()))?;
        let color = slice(h.color_offset, 3).map_err(|_| bad("colour image beyond the payload".into()))?;
        let name_len = h.name.iter().position(|&b| b == 0).unwrap_or(16);
        let name = std::str::from_utf8(&h.name[..name_len]).map_err(|_| bad("a camera name is not UTF-8".into()))?;
        // SAFETY: u16 has no invalid bit patterns; `align_to` only yields the aligned middle part.
        let (pre, mid, _) = unsafe { depth.align_to::<u16>() };
        let in_place = cfg!(target_endian = "little") && pre.is_empty() && mid.len() == px;
        parts.push((h, name, depth, color, in_place.then_some(mid)));
    }
    // copies first (they borrow `spill` mutably), then every view
    for (_, _, depth, _, mid) in &parts {
        if mid.is_none() {
            spill.push(depth_from_le_bytes(depth));
        }
    }
    let mut spilled = spill.iter();
    let views = parts
        .into_iter()
        .map(|(h, name, _, color, mid)| {
            let depth_mm: &[u16] = match mid {
                Some(m) => m,
                None => spilled.next().expect("one copy per view not in place"),
            };
            let [w, hh] = h.size;
            ViewRef {
                name,
                intrinsics: CameraIntrinsics {
                    width: w,
                    height: hh,
                    fx: h.intrinsics[0],
                    fy: h.intrinsics[1],
                    cx: h.intrinsics[2],
                    cy: h.intrinsics[3],
                },
                world_from_camera: h.world_from_camera.isometry(),
                depth_mm,
                color: color.as_chunks::<3>().0,
            }
        })
        .collect();
    Ok(views)
}
