//! Recording a run as one MCAP file: every state-machine transition, each plan, the perceived particles and the
//! robot's state, on JSON channels with JSON schemas (the particles as Foxglove's `foxglove.PointCloud`, so Foxglove
//! draws them). Each transition closes the current chunk and flushes it to disk, so a run killed at any point leaves
//! a file readable up to its last transition ([`read_run`] reads such a file to its end and says it was cut short).
//!
//! Topics: `/executive/transitions` (`robocook.Transition`: time, from, event, to, failure), `/planner/actions`
//! (`robocook.Action`: tool and parameters), `/perception/particles` (`foxglove.PointCloud`), `/robot/state`
//! (`robocook.RobotState`: flange pose, gripper width, held tool), and for each camera of each frame perception read
//! `/camera/NAME/color` and `/camera/NAME/depth` (`foxglove.CompressedImage`, PNG: RGB8, and 16-bit millimetres as in
//! a frame directory) with `/camera/NAME/calibration` (`foxglove.CameraCalibration`: the intrinsics) and the
//! camera's pose on `/tf` (`foxglove.FrameTransform`, world to the camera's optical frame). A data-collection episode
//! (`robocook collect`) adds the simulator's particles on `/sim/particles` (`foxglove.PointCloud`) and what each
//! frame is on `/collect/marks` (`robocook.CollectMark`). Log times are nanoseconds since the run began. Python reads
//! and writes the same files (`robocook.data`).
use base64::Engine;
use mcap::records::MessageHeader;
use nalgebra::Point3;
use robocook_core::Action;
use robocook_core::frame::{FrameRef, RobotSnapshot};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written or read.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

const TRANSITIONS: &str = "/executive/transitions";
const ACTIONS: &str = "/planner/actions";
const PARTICLES: &str = "/perception/particles";
const ROBOT: &str = "/robot/state";
const TF: &str = "/tf";
/// The simulator's particles (ground truth, never perceived: what a real cell cannot record), e.g. by
/// `robocook collect`.
const TRUE_PARTICLES: &str = "/sim/particles";
/// What each recorded frame of a data-collection episode is (`robocook.CollectMark`).
const MARKS: &str = "/collect/marks";
const MARK_SCHEMA: &str = r#"{"title": "robocook.CollectMark", "type": "object", "properties": {
  "sequence": {"type": "integer"}, "phase": {"type": "string"}, "frame": {"type": "integer"},
  "tool_travel_m": {"type": "number"}}}"#;

const TRANSITION_SCHEMA: &str = r#"{"title": "robocook.Transition", "type": "object", "properties": {
  "t_s": {"type": "number"}, "from": {"type": "string"}, "event": {"type": "string"}, "to": {"type": "string"},
  "failure": {"type": ["string", "null"]}}}"#;
const ACTION_SCHEMA: &str = r#"{"title": "robocook.Action", "type": "object", "properties": {
  "tool": {"type": "string"}, "params": {"type": "array", "items": {"type": "number"}}}}"#;
const ROBOT_SCHEMA: &str = r#"{"title": "robocook.RobotState", "type": "object", "properties": {
  "ee_position": {"type": "array", "items": {"type": "number"}},
  "ee_orientation_xyzw": {"type": "array", "items": {"type": "number"}},
  "gripper_width_m": {"type": "number"}, "tool": {"type": ["string", "null"]}}}"#;
/// Foxglove's PointCloud, JSON-encoded (its `data` as base64).
const POINT_CLOUD_SCHEMA: &str = r#"{"title": "foxglove.PointCloud", "type": "object", "properties": {
  "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
  "frame_id": {"type": "string"},
  "pose": {"type": "object", "properties": {
    "position": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
    "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}}},
  "point_stride": {"type": "integer"},
  "fields": {"type": "array", "items": {"type": "object", "properties": {
    "name": {"type": "string"}, "offset": {"type": "integer"}, "type": {"type": "integer"}}}},
  "data": {"type": "string", "contentEncoding": "base64"}}}"#;

const TIME: &str = r#"{"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}"#;
/// Foxglove's CompressedImage, JSON-encoded.
fn compressed_image_schema() -> String {
    format!(
        r#"{{"title": "foxglove.CompressedImage", "type": "object", "properties": {{"timestamp": {TIME},
  "frame_id": {{"type": "string"}}, "data": {{"type": "string", "contentEncoding": "base64"}},
  "format": {{"type": "string"}}}}}}"#
    )
}
/// Foxglove's CameraCalibration (pinhole, no distortion), JSON-encoded.
fn calibration_schema() -> String {
    let nums = r#"{"type": "array", "items": {"type": "number"}}"#;
    format!(
        r#"{{"title": "foxglove.CameraCalibration", "type": "object", "properties": {{"timestamp": {TIME},
  "frame_id": {{"type": "string"}}, "width": {{"type": "integer"}}, "height": {{"type": "integer"}},
  "distortion_model": {{"type": "string"}}, "D": {nums}, "K": {nums}, "R": {nums}, "P": {nums}}}}}"#
    )
}
/// Foxglove's FrameTransform, JSON-encoded.
fn frame_transform_schema() -> String {
    let xyz = r#"{"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}}"#;
    let q = r#"{"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}"#;
    format!(
        r#"{{"title": "foxglove.FrameTransform", "type": "object", "properties": {{"timestamp": {TIME},
  "parent_frame_id": {{"type": "string"}}, "child_frame_id": {{"type": "string"}}, "translation": {xyz},
  "rotation": {q}}}}}"#
    )
}

fn stamp(t_s: f64) -> serde_json::Value {
    serde_json::json!({"sec": t_s.floor() as i64, "nsec": ((t_s - t_s.floor()) * 1e9) as i64})
}

/// One transition of the executive's state machine as it is recorded (`robocook.Transition`): the states' and the
/// event's names, the failure's text when the run failed, and the action when the event is a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct TransitionRecord<'a> {
    /// The state before.
    pub from: &'a str,
    /// What happened.
    pub event: &'a str,
    /// The state after.
    pub to: &'a str,
    /// Why the run failed, when `to` is the failed state.
    pub failure: Option<String>,
    /// The action planned, when the event is a plan (recorded on `/planner/actions` too).
    pub planned: Option<&'a Action>,
}

/// Writes one run's recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    path: PathBuf,
    channels: BTreeMap<String, u16>,
    /// Schema ids by name, for the channels made as cameras appear.
    schemas: BTreeMap<&'static str, u16>,
    sequence: u32,
}

impl Recorder {
    /// A new recording at `path` (replaced if it exists).
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() };
        let file = std::fs::File::create(path).map_err(|e| io(&e))?;
        let mut writer = mcap::Writer::new(BufWriter::new(file)).map_err(|e| io(&e))?;
        let mut channels = BTreeMap::new();
        for (topic, name, schema) in [
            (TRANSITIONS, "robocook.Transition", TRANSITION_SCHEMA),
            (ACTIONS, "robocook.Action", ACTION_SCHEMA),
            (PARTICLES, "foxglove.PointCloud", POINT_CLOUD_SCHEMA),
            (ROBOT, "robocook.RobotState", ROBOT_SCHEMA),
        ] {
            let schema_id = writer.add_schema(name, "jsonschema", schema.as_bytes()).map_err(|e| io(&e))?;
            let id = writer.add_channel(schema_id, topic, "json", &BTreeMap::new()).map_err(|e| io(&e))?;
            channels.insert(topic.to_string(), id);
        }
        let mut schemas = BTreeMap::new();
        for (name, schema) in [
            ("robocook.CollectMark", MARK_SCHEMA.to_string()),
            ("foxglove.CompressedImage", compressed_image_schema()),
            ("foxglove.CameraCalibration", calibration_schema()),
            ("foxglove.FrameTransform", frame_transform_schema()),
        ] {
            schemas.insert(name, writer.add_schema(name, "jsonschema", schema.as_bytes()).map_err(|e| io(&e))?);
        }
        let cloud_schema = writer.add_schema("foxglove.PointCloud", "jsonschema", POINT_CLOUD_SCHEMA.as_bytes());
        schemas.insert("foxglove.PointCloud", cloud_schema.map_err(|e| io(&e))?);
        Ok(Self { writer, path: path.to_path_buf(), channels, schemas, sequence: 0 })
    }

    /// The channel of `topic`, made with the schema `schema` the first time.
    fn channel(&mut self, topic: &str, schema: &'static str) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let id =
            self.writer.add_channel(self.schemas[schema], topic, "json", &BTreeMap::new()).map_err(|e| self.err(&e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write(&mut self, topic: &str, t_s: f64, value: &serde_json::Value) -> Result<(), RecordError> {
        let ns = (t_s.max(0.0) * 1e9) as u64;
        let header =
            MessageHeader { channel_id: self.channels[topic], sequence: self.sequence, log_time: ns, publish_time: ns };
        self.sequence += 1;
        let bytes = serde_json::to_vec(value).expect("JSON values serialise");
        self.writer.write_to_known_channel(&header, &bytes).map_err(|e| self.err(&e))
    }

    fn err(&self, e: &dyn std::fmt::Display) -> RecordError {
        RecordError::Io { path: self.path.clone(), reason: e.to_string() }
    }

    /// Records a transition (and, for a plan, the action) and flushes the file to disk.
    pub fn transition(&mut self, t: &TransitionRecord<'_>, t_s: f64) -> Result<(), RecordError> {
        let v = serde_json::json!({
            "t_s": t_s, "from": t.from, "event": t.event, "to": t.to, "failure": t.failure,
        });
        self.write(TRANSITIONS, t_s, &v)?;
        if let Some(a) = t.planned {
            self.action(a, t_s)?;
        }
        self.writer.flush().map_err(|e| self.err(&e))
    }

    /// Records a planned action (the executive records one with each plan's transition).
    pub fn action(&mut self, a: &Action, t_s: f64) -> Result<(), RecordError> {
        self.write(ACTIONS, t_s, &serde_json::json!({"tool": a.tool.name(), "params": a.params}))
    }

    /// Records perceived particles (world frame) as a Foxglove point cloud.
    pub fn particles(&mut self, points: &[Point3<f32>], t_s: f64) -> Result<(), RecordError> {
        self.cloud(PARTICLES, points, t_s)
    }

    /// Records the simulator's own particles (ground truth, world frame) on `/sim/particles`.
    pub fn true_particles(&mut self, points: &[Point3<f32>], t_s: f64) -> Result<(), RecordError> {
        self.channel(TRUE_PARTICLES, "foxglove.PointCloud")?;
        self.cloud(TRUE_PARTICLES, points, t_s)
    }

    /// Records what the frame that follows is in a data-collection episode: its action sequence, the phase
    /// (`start`, `during`, `end`, or `end_repeat`: the end seen again with other camera noise and sampling), its
    /// frame number and how far the held tool has moved since the sequence began, m.
    pub fn mark(
        &mut self,
        sequence: usize,
        phase: &str,
        frame: u64,
        tool_travel_m: f32,
        t_s: f64,
    ) -> Result<(), RecordError> {
        self.channel(MARKS, "robocook.CollectMark")?;
        let v =
            serde_json::json!({"sequence": sequence, "phase": phase, "frame": frame, "tool_travel_m": tool_travel_m});
        self.write(MARKS, t_s, &v)
    }

    fn cloud(&mut self, topic: &str, points: &[Point3<f32>], t_s: f64) -> Result<(), RecordError> {
        let bytes: Vec<u8> = points.iter().flat_map(|p| [p.x, p.y, p.z]).flat_map(f32::to_le_bytes).collect();
        let v = serde_json::json!({
            "timestamp": stamp(t_s),
            "frame_id": "world",
            "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "point_stride": 12,
            // foxglove.NumericType FLOAT32 = 7
            "fields": [{"name": "x", "offset": 0, "type": 7}, {"name": "y", "offset": 4, "type": 7},
                       {"name": "z", "offset": 8, "type": 7}],
            "data": base64::engine::general_purpose::STANDARD.encode(bytes),
        });
        self.write(topic, t_s, &v)
    }

    /// Records the robot's state.
    pub fn robot(&mut self, r: &RobotSnapshot, t_s: f64) -> Result<(), RecordError> {
        let (p, q) = (r.ee_pose.translation.vector, r.ee_pose.rotation.coords);
        let v = serde_json::json!({
            "ee_position": [p.x, p.y, p.z], "ee_orientation_xyzw": [q.x, q.y, q.z, q.w],
            "gripper_width_m": r.gripper_width_m, "tool": r.tool.map(|t| t.name()),
        });
        self.write(ROBOT, t_s, &v)
    }

    /// Records a camera frame: per camera its colour and depth images (PNG), its intrinsics and its pose.
    pub fn frame(&mut self, frame: &FrameRef<'_>, t_s: f64) -> Result<(), RecordError> {
        let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
        for v in &frame.views {
            let (depth, color) = robocook_core::frame::view_pngs(v).map_err(|e| self.err(&e))?;
            let cam = v.name;
            for (kind, png) in [("color", color), ("depth", depth)] {
                let topic = format!("/camera/{cam}/{kind}");
                self.channel(&topic, "foxglove.CompressedImage")?;
                let msg =
                    serde_json::json!({"timestamp": stamp(t_s), "frame_id": cam, "data": b64(&png), "format": "png"});
                self.write(&topic, t_s, &msg)?;
            }
            let k = v.intrinsics;
            let topic = format!("/camera/{cam}/calibration");
            self.channel(&topic, "foxglove.CameraCalibration")?;
            let msg = serde_json::json!({
                "timestamp": stamp(t_s), "frame_id": cam, "width": k.width, "height": k.height,
                "distortion_model": "plumb_bob", "D": [0.0, 0.0, 0.0, 0.0, 0.0],
                "K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "P": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            });
            self.write(&topic, t_s, &msg)?;
            self.channel(TF, "foxglove.FrameTransform")?;
            let (p, q) = (v.world_from_camera.translation.vector, v.world_from_camera.rotation.coords);
            let msg = serde_json::json!({
                "timestamp": stamp(t_s), "parent_frame_id": "world", "child_frame_id": cam,
                "translation": {"x": p.x, "y": p.y, "z": p.z}, "rotation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w},
            });
            self.write(TF, t_s, &msg)?;
        }
        Ok(())
    }

    /// Closes the current chunk and writes it to disk: a run killed after this reads back up to here.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(|e| self.err(&e))
    }

    /// Writes the file's summary and closes it.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map(|_| ()).map_err(|e| self.err(&e))
    }
}

/// A recording read back.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Messages per topic.
    pub counts: BTreeMap<String, usize>,
    /// The transitions in order: (time s, from, event, to, failure).
    pub transitions: Vec<serde_json::Value>,
    /// The actions planned, in order.
    pub actions: Vec<serde_json::Value>,
    /// The robot states recorded, in order.
    pub robot: Vec<serde_json::Value>,
    /// Every particle cloud recorded, in order, with its time (s since the run began).
    pub particles: Vec<(f64, Vec<Point3<f32>>)>,
    /// Every camera image recorded, in order: (time s, camera, `color` or `depth`, the PNG file's bytes).
    pub images: Vec<(f64, String, String, Vec<u8>)>,
    /// The simulator's particles recorded (`/sim/particles`, ground truth), in order, with their times.
    pub true_particles: Vec<(f64, Vec<Point3<f32>>)>,
    /// A data-collection episode's marks (`/collect/marks`), in order.
    pub marks: Vec<serde_json::Value>,
    /// `Some(why)` when the file ends before its summary (a run that was killed): everything before is here.
    pub cut_short: Option<String>,
}

impl Run {
    /// The last particles recorded (empty if none).
    pub fn last_particles(&self) -> &[Point3<f32>] {
        self.particles.last().map_or(&[], |(_, p)| p.as_slice())
    }
}

/// A message as [`messages`] yields it.
struct Message {
    topic: String,
    log_time: u64,
    data: Vec<u8>,
}

/// The messages of an MCAP file in order, with their channels' topics, reading chunks as they come, every record
/// (in a chunk or not) at most [`MAX_CHUNK_BYTES`] long: `mcap::MessageStream` allocates the length a record
/// declares before it reads it, so a corrupt length (found by the `mcap` fuzz target: 8e18 bytes in a chunk's
/// records) would abort the process; here it ends the stream with an error, as a file cut short does. The stream
/// ends at the data section's end.
fn messages(bytes: &[u8]) -> impl Iterator<Item = Result<Message, mcap::McapError>> + '_ {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let options = LinearReaderOptions::default().with_record_length_limit(MAX_CHUNK_BYTES as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut rest = bytes;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut done = false;
    std::iter::from_fn(move || {
        while !done {
            let event = reader.next_event()?;
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => match parse_needed(opcode, data) {
                    Ok(Record::Channel(c)) => {
                        topics.insert(c.id, c.topic);
                    }
                    Ok(Record::Message { header, data }) => {
                        let Some(topic) = topics.get(&header.channel_id) else {
                            done = true;
                            return Some(Err(mcap::McapError::UnknownChannel(header.sequence, header.channel_id)));
                        };
                        let m = Message { topic: topic.clone(), log_time: header.log_time, data: data.into_owned() };
                        return Some(Ok(m));
                    }
                    Ok(Record::DataEnd(_)) | Ok(Record::Footer(_)) => done = true,
                    Ok(_) | Err(Skipped) => {}
                    Err(Bad(e)) => {
                        done = true;
                        return Some(Err(e));
                    }
                },
                Err(e) => {
                    done = true;
                    return Some(Err(e));
                }
            }
        }
        None
    })
}

/// Why [`parse_needed`] gave no record.
enum Unparsed {
    /// A record the readers do not use, left unparsed.
    Skipped,
    /// A record the readers use that does not parse.
    Bad(mcap::McapError),
}
use Unparsed::{Bad, Skipped};

/// The records the readers use (channels, messages, the data section's end, the footer) parsed; the others
/// skipped unparsed. A channel's length-prefixed fields are checked against the record first: `mcap::parse_record`
/// allocates a field's declared length before it reads it (found by the `mcap` fuzz target: 4 GB for a string).
fn parse_needed(opcode: u8, data: &[u8]) -> Result<mcap::records::Record<'_>, Unparsed> {
    use mcap::records::op;
    match opcode {
        op::CHANNEL => {
            // id u16, schema id u16, topic and message encoding (u32 length + bytes), metadata (u32 length + map)
            let mut at = 4usize;
            for _ in 0..3 {
                match le_u32(data, at).and_then(|n| at.checked_add(4 + n)) {
                    Some(end) if end <= data.len() => at = end,
                    _ => return Err(Bad(mcap::McapError::UnexpectedEoc)),
                }
            }
        }
        op::MESSAGE | op::DATA_END | op::FOOTER => {}
        _ => return Err(Skipped),
    }
    mcap::parse_record(opcode, data).map_err(Bad)
}

/// The little-endian u32 at `at` in `b`, as a length, if `b` holds it.
fn le_u32(b: &[u8], at: usize) -> Option<usize> {
    Some(u32::from_le_bytes(b.get(at..at.checked_add(4)?)?.try_into().ok()?) as usize)
}

/// The little-endian u64 at `at` in `b`, if `b` holds it.
fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at.checked_add(8)?)?.try_into().ok()?))
}

/// Whether an uncompressed chunk's records (op code, u64 length, body each) fill its records field exactly, as the
/// `mcap` crate assumes (a record past the field's end made its remaining-bytes count underflow: found by the
/// `mcap` fuzz target). A compressed chunk, or a body too short to say, passes.
fn uncompressed_records_fit(body: &[u8]) -> bool {
    // start and end times, uncompressed size (u64 each), crc (u32), compression (u32 length + name), records
    let Some(name_len) = le_u32(body, 28) else { return true };
    if name_len != 0 {
        return true;
    }
    let Some(declared) = le_u64(body, 32).and_then(|n| usize::try_from(n).ok()) else { return true };
    let Some(records) = body.get(40..) else { return true };
    // walk the records the file holds (it may end within the chunk: a cut, which the reader reports); each must end
    // within the declared records field
    let mut at = 0usize;
    while at < declared.min(records.len()) {
        if at + 9 > declared {
            return false;
        }
        let Some(len) = le_u64(records, at + 1) else { return true };
        match usize::try_from(len).ok().and_then(|n| at.checked_add(9)?.checked_add(n)) {
            Some(end) if end <= declared => at = end,
            _ => return false,
        }
    }
    true
}

/// A recording's bytes, refused unless it starts as an MCAP file, and cut before the first corrupt chunk: one that
/// declares more than [`MAX_CHUNK_BYTES`] uncompressed, or whose uncompressed records run past it
/// ([`first_oversized_chunk`]; why, when it was cut).
fn read_mcap(path: &Path) -> Result<(Vec<u8>, Option<String>), RecordError> {
    let io = |e: &dyn std::fmt::Display| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() };
    let mut bytes = std::fs::read(path).map_err(|e| io(&e))?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(io(&"not an MCAP file (no MCAP magic at its start)"));
    }
    let cut = first_oversized_chunk(&bytes).map(|(at, size)| {
        bytes.truncate(at);
        format!("the chunk at byte {at} is corrupt (it declares {size} bytes uncompressed, at most {MAX_CHUNK_BYTES}, or records past its end): read up to it")
    });
    Ok((bytes, cut))
}

/// The most a record, or a chunk uncompressed, may declare. This project's chunks hold a few MB; a larger length is
/// a corrupt one, and the `mcap` crate allocates a record's declared length before it reads it ([`messages`]). A
/// chunk declaring more is cut off with a message that names it (without the cut, `mcap` reports only that its
/// decompressor made no progress).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// The byte offset and declared size of the first chunk record that declares more than [`MAX_CHUNK_BYTES`]
/// uncompressed or whose uncompressed records do not fit it ([`uncompressed_records_fit`]), walking the records from
/// the magic (op code, u64 length, body; a chunk's body starts with its start and end times and its uncompressed
/// size, little-endian). The walk stops where a record runs past the end.
fn first_oversized_chunk(bytes: &[u8]) -> Option<(usize, u64)> {
    const CHUNK: u8 = 0x06;
    let mut at = mcap::MAGIC.len();
    loop {
        let op = *bytes.get(at)?;
        let len = usize::try_from(le_u64(bytes, at + 1)?).ok()?;
        if op == CHUNK
            && let Some(size) = le_u64(bytes, at + 9 + 16)
            && (size > MAX_CHUNK_BYTES || !uncompressed_records_fit(&bytes[(at + 9).min(bytes.len())..]))
        {
            return Some((at, size));
        }
        at = at.checked_add(9)?.checked_add(len)?;
    }
}

/// Reads a recording, to its end or to where it was cut short.
pub fn read_run(path: &Path) -> Result<Run, RecordError> {
    let io = |e: &dyn std::fmt::Display| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() };
    let (bytes, oversized) = read_mcap(path)?;
    let mut run = Run::default();
    for m in messages(&bytes) {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                run.cut_short = Some(oversized.clone().unwrap_or_else(|| e.to_string()));
                break;
            }
        };
        *run.counts.entry(m.topic.clone()).or_default() += 1;
        let value: serde_json::Value = serde_json::from_slice(&m.data).map_err(|e| io(&e))?;
        match m.topic.as_str() {
            TRANSITIONS => run.transitions.push(value),
            ACTIONS => run.actions.push(value),
            ROBOT => run.robot.push(value),
            PARTICLES | TRUE_PARTICLES => {
                let data = value["data"].as_str().unwrap_or_default();
                let raw = base64::engine::general_purpose::STANDARD.decode(data).map_err(|e| io(&e))?;
                let points = raw
                    .chunks_exact(12)
                    .map(|c| {
                        let f = |k: usize| f32::from_le_bytes([c[k], c[k + 1], c[k + 2], c[k + 3]]);
                        Point3::new(f(0), f(4), f(8))
                    })
                    .collect();
                let at = m.log_time as f64 * 1e-9;
                if m.topic == PARTICLES {
                    run.particles.push((at, points))
                } else {
                    run.true_particles.push((at, points))
                }
            }
            MARKS => run.marks.push(value),
            topic if topic.starts_with("/camera/") && (topic.ends_with("/color") || topic.ends_with("/depth")) => {
                let data = value["data"].as_str().unwrap_or_default();
                let png = base64::engine::general_purpose::STANDARD.decode(data).map_err(|e| io(&e))?;
                let (rest, kind) = topic.rsplit_once('/').expect("topic has a kind");
                let cam = rest.trim_start_matches("/camera/").to_string();
                run.images.push((m.log_time as f64 * 1e-9, cam, kind.to_string(), png));
            }
            _ => {}
        }
    }
    if run.cut_short.is_none() {
        run.cut_short = oversized;
    }
    Ok(run)
}

/// A camera frame read back whole from a recording, with the robot's state and (in a collection episode) the mark
/// recorded before it.
#[derive(Clone, Debug)]
pub struct RecordedFrame {
    /// What the frame is (`robocook collect`'s `/collect/marks`), if marked.
    pub mark: Option<serde_json::Value>,
    /// The frame: every camera's images, intrinsics and pose; the robot's state recorded before it, if any.
    pub frame: robocook_core::frame::CameraFrame,
}

/// Every camera frame of a recording, whole and in order: the images decoded, each camera's intrinsics (from its
/// calibration) and pose (from `/tf`), the robot state and mark recorded before it. A camera's colour image begins a
/// new frame when the frame being read has that camera already. Reads to where a file was cut short; a frame a cut
/// left without all its parts is dropped.
pub fn read_frames(path: &Path) -> Result<Vec<RecordedFrame>, RecordError> {
    use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView};
    let io = |e: &dyn std::fmt::Display| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() };
    let (bytes, _) = read_mcap(path)?;
    #[derive(Default)]
    struct Part {
        color: Option<Vec<[u8; 3]>>,
        depth: Option<Vec<u16>>,
        intrinsics: Option<CameraIntrinsics>,
        pose: Option<nalgebra::Isometry3<f32>>,
    }
    struct Open {
        t_s: f64,
        mark: Option<serde_json::Value>,
        robot: Option<RobotSnapshot>,
        cams: Vec<(String, Part)>,
    }
    let close = |o: Open, id: u64| -> Option<RecordedFrame> {
        let views = o
            .cams
            .into_iter()
            .map(|(name, p)| {
                Some(CameraView {
                    name,
                    intrinsics: p.intrinsics?,
                    world_from_camera: p.pose?,
                    depth_mm: p.depth?,
                    color: p.color?,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        let frame = CameraFrame { timestamp_s: o.t_s, frame_id: id, views, robot: o.robot };
        Some(RecordedFrame { mark: o.mark, frame })
    };
    let mut out = Vec::new();
    let mut open: Option<Open> = None;
    let (mut mark, mut robot) = (None, None);
    for m in messages(&bytes) {
        let Ok(m) = m else { break };
        let topic = m.topic.as_str();
        let value: serde_json::Value = serde_json::from_slice(&m.data).map_err(|e| io(&e))?;
        let t_s = m.log_time as f64 * 1e-9;
        let mut cam_part = |cam: &str, f: &mut dyn FnMut(&mut Part)| {
            if let Some(o) = open.as_mut()
                && let Some((_, p)) = o.cams.iter_mut().find(|(n, _)| n == cam)
            {
                f(p);
            }
        };
        match topic {
            MARKS => mark = Some(value),
            ROBOT => robot = Some(robot_of(&value).ok_or_else(|| io(&format!("a bad robot state: {value}")))?),
            TF => {
                let cam = value["child_frame_id"].as_str().unwrap_or_default().to_string();
                let (p, q) = (&value["translation"], &value["rotation"]);
                let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(0.0) as f32;
                let pose = nalgebra::Isometry3::from_parts(
                    nalgebra::Translation3::new(f(p, "x"), f(p, "y"), f(p, "z")),
                    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        f(q, "w"),
                        f(q, "x"),
                        f(q, "y"),
                        f(q, "z"),
                    )),
                );
                cam_part(&cam, &mut |part| part.pose = Some(pose));
            }
            t if t.starts_with("/camera/") => {
                let (rest, kind) = t.rsplit_once('/').expect("a camera topic has a kind");
                let cam = rest.trim_start_matches("/camera/").to_string();
                match kind {
                    "color" => {
                        let starts = open.as_ref().is_none_or(|o| o.cams.iter().any(|(n, _)| *n == cam));
                        if starts {
                            if let Some(done) = open.take().and_then(|o| close(o, out.len() as u64)) {
                                out.push(done);
                            }
                            open = Some(Open { t_s, mark: mark.take(), robot: robot.take(), cams: Vec::new() });
                        }
                        let png = png_of(&value).map_err(|e| io(&e))?;
                        let img = image::load_from_memory(&png).map_err(|e| io(&e))?.into_rgb8();
                        let color = img.pixels().map(|p| p.0).collect();
                        let o = open.as_mut().expect("opened above");
                        o.cams.push((cam, Part { color: Some(color), ..Part::default() }));
                    }
                    "depth" => {
                        let png = png_of(&value).map_err(|e| io(&e))?;
                        let depth = match image::load_from_memory(&png).map_err(|e| io(&e))? {
                            image::DynamicImage::ImageLuma16(d) => d.into_raw(),
                            other => return Err(io(&format!("{t}: depth must be 16-bit, got {:?}", other.color()))),
                        };
                        let mut depth = Some(depth);
                        cam_part(&cam, &mut |part| part.depth = depth.take());
                    }
                    "calibration" => {
                        let k = &value["K"];
                        let n = |v: &serde_json::Value| v.as_f64().unwrap_or(0.0) as f32;
                        let intr = CameraIntrinsics {
                            width: value["width"].as_u64().unwrap_or(0) as u32,
                            height: value["height"].as_u64().unwrap_or(0) as u32,
                            fx: n(&k[0]),
                            fy: n(&k[4]),
                            cx: n(&k[2]),
                            cy: n(&k[5]),
                        };
                        cam_part(&cam, &mut |part| part.intrinsics = Some(intr));
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    if let Some(done) = open.take().and_then(|o| close(o, out.len() as u64)) {
        out.push(done);
    }
    Ok(out)
}

fn png_of(value: &serde_json::Value) -> Result<Vec<u8>, base64::DecodeError> {
    base64::engine::general_purpose::STANDARD.decode(value["data"].as_str().unwrap_or_default())
}

/// A robot state as [`Recorder::robot`] writes it.
fn robot_of(v: &serde_json::Value) -> Option<RobotSnapshot> {
    let f = |a: &serde_json::Value, k: usize| a.get(k).and_then(|x| x.as_f64()).map(|x| x as f32);
    let (p, q) = (&v["ee_position"], &v["ee_orientation_xyzw"]);
    let pose = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(f(p, 0)?, f(p, 1)?, f(p, 2)?),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(f(q, 3)?, f(q, 0)?, f(q, 1)?, f(q, 2)?)),
    );
    let tool = match v["tool"].as_str() {
        Some(name) => Some(robocook_core::ToolKind::from_name(name).ok()?),
        None => None,
    };
    Some(RobotSnapshot { ee_pose: pose, gripper_width_m: v["gripper_width_m"].as_f64()? as f32, tool })
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_core::ToolKind;

    /// The first five transitions of a run, as the executive records them.
    fn transitions(action: &Action) -> Vec<TransitionRecord<'_>> {
        let steps = [
            ("idle", "start", "perceiving"),
            ("perceiving", "perceived", "planning"),
            ("planning", "planned", "fetching_tool"),
            ("fetching_tool", "tool_fetched", "acting"),
            ("acting", "action_done", "lifting"),
        ];
        let planned = |event: &str| (event == "planned").then_some(action);
        steps
            .map(|(from, event, to)| TransitionRecord { from, event, to, failure: None, planned: planned(event) })
            .into()
    }

    fn press() -> Action {
        Action { tool: ToolKind::PressSquare, params: vec![0.0, 0.0, 0.01] }
    }

    #[test]
    fn a_recording_reads_back_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let pts: Vec<Point3<f32>> = (0..300).map(|i| Point3::new(i as f32 * 1e-3, 0.5, -0.25)).collect();
        let press = press();
        for (k, t) in transitions(&press).iter().enumerate() {
            r.transition(t, k as f64).unwrap();
        }
        r.particles(&pts, 5.0).unwrap();
        let view = robocook_core::frame::CameraView {
            name: "cam1".into(),
            intrinsics: robocook_core::frame::CameraIntrinsics::d415(8, 4),
            world_from_camera: nalgebra::Isometry3::translation(0.1, 0.2, 0.3),
            depth_mm: (0..32).map(|i| 400 + i * 9).collect(),
            color: (0..32).map(|i| [i as u8, 2 * i as u8, 7]).collect(),
        };
        let frame =
            robocook_core::frame::CameraFrame { timestamp_s: 5.5, frame_id: 2, views: vec![view.clone()], robot: None };
        r.frame(&frame.as_frame_ref(), 5.5).unwrap();
        r.finish().unwrap();
        let run = read_run(&path).unwrap();
        // the camera's images read back exact, as a frame directory's PNGs would
        assert_eq!(run.images.len(), 2);
        let (t, cam, kind, png) = &run.images[1];
        assert_eq!((*t, cam.as_str(), kind.as_str()), (5.5, "cam1", "depth"));
        let depth = image::load_from_memory(png).unwrap().into_luma16();
        assert_eq!(depth.into_raw(), view.depth_mm);
        let color = image::load_from_memory(&run.images[0].3).unwrap().into_rgb8();
        assert_eq!(color.into_raw(), view.color.as_flattened());
        assert_eq!((run.counts["/camera/cam1/calibration"], run.counts["/tf"]), (1, 1));
        assert_eq!(run.cut_short, None);
        let to: Vec<&str> = run.transitions.iter().map(|t| t["to"].as_str().unwrap()).collect();
        assert_eq!(to, ["perceiving", "planning", "fetching_tool", "acting", "lifting"]);
        assert_eq!(run.actions[0]["tool"], "press_square");
        assert_eq!(run.last_particles(), pts.as_slice());
        assert_eq!(run.particles.len(), 1);
        assert!((run.particles[0].0 - 5.0).abs() < 1e-9);
        assert_eq!(run.counts[PARTICLES], 1);
    }

    #[test]
    fn frames_read_back_whole_with_their_marks_and_robot_states() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episode.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let view = |name: &str, shift: u16| robocook_core::frame::CameraView {
            name: name.into(),
            intrinsics: robocook_core::frame::CameraIntrinsics::d415(8, 4),
            world_from_camera: nalgebra::Isometry3::new(
                nalgebra::Vector3::new(0.1, 0.2, 0.3 + shift as f32 * 0.01),
                nalgebra::Vector3::new(0.3, -0.2, 0.1),
            ),
            depth_mm: (0..32).map(|i| 400 + i * 9 + shift).collect(),
            color: (0..32).map(|i| [i as u8, 2 * i as u8, shift as u8]).collect(),
        };
        let robot = RobotSnapshot {
            ee_pose: nalgebra::Isometry3::translation(0.4, -0.05, 0.2),
            gripper_width_m: 0.03,
            tool: Some(ToolKind::GripperSymRod),
        };
        let frames: Vec<_> = (0..3u16)
            .map(|k| robocook_core::frame::CameraFrame {
                timestamp_s: k as f64,
                frame_id: k as u64,
                views: vec![view("cam0", k), view("cam1", 10 + k)],
                robot: Some(robot.clone()),
            })
            .collect();
        for (k, f) in frames.iter().enumerate() {
            r.mark(0, if k == 0 { "start" } else { "during" }, k as u64, 0.002 * k as f32, k as f64).unwrap();
            r.robot(&robot, k as f64).unwrap();
            r.frame(&f.as_frame_ref(), k as f64).unwrap();
            r.flush().unwrap(); // a chunk each, as a collection flushes after each action
        }
        r.finish().unwrap();
        let got = read_frames(&path).unwrap();
        assert_eq!(got.len(), 3);
        for (k, (g, want)) in got.iter().zip(&frames).enumerate() {
            assert_eq!(g.mark.as_ref().unwrap()["frame"], k as u64);
            assert_eq!(g.frame.timestamp_s, want.timestamp_s);
            let robot = g.frame.robot.as_ref().unwrap();
            assert_eq!(robot.tool, Some(ToolKind::GripperSymRod));
            assert!(
                (robot.ee_pose.translation.vector - want.robot.as_ref().unwrap().ee_pose.translation.vector).norm()
                    < 1e-6
            );
            for (a, b) in g.frame.views.iter().zip(&want.views) {
                assert_eq!((&a.name, &a.depth_mm, &a.color), (&b.name, &b.depth_mm, &b.color));
                assert_eq!(a.intrinsics, b.intrinsics);
                assert!(
                    (a.world_from_camera.translation.vector - b.world_from_camera.translation.vector).norm() < 1e-6
                );
                assert!(a.world_from_camera.rotation.angle_to(&b.world_from_camera.rotation) < 1e-5);
            }
        }
        // a file cut short reads the whole frames before its cut, and drops the one it cut
        let whole = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        let mut counts = Vec::new();
        for tenth in 1..10 {
            std::fs::write(&cut, &whole[..whole.len() * tenth / 10]).unwrap();
            let part = read_frames(&cut).unwrap();
            for (a, b) in part.iter().zip(&got) {
                assert_eq!(a.frame.views, b.frame.views);
            }
            counts.push(part.len());
        }
        assert!(counts.iter().any(|&n| n > 0 && n < 3), "{counts:?}");
        assert!(counts.windows(2).all(|w| w[0] <= w[1]), "{counts:?}");
    }

    #[test]
    fn a_chunk_declaring_an_impossible_size_is_read_up_to_and_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let press = press();
        for (k, t) in transitions(&press).iter().enumerate() {
            r.transition(t, k as f64).unwrap(); // a chunk each
        }
        r.finish().unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        // the third chunk's uncompressed size (after its op code, length, and start and end times) made 2^62
        let mut chunks = Vec::new();
        let mut at = mcap::MAGIC.len();
        while at + 9 <= bytes.len() && bytes[at] != 0x0F {
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            if bytes[at] == 0x06 {
                chunks.push(at);
            }
            at += 9 + len;
        }
        assert!(chunks.len() >= 4, "{chunks:?}");
        bytes[chunks[2] + 25..chunks[2] + 33].copy_from_slice(&(1u64 << 62).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let run = read_run(&path).unwrap();
        assert!(
            run.cut_short.as_deref().unwrap().contains("declares 4611686018427387904 bytes"),
            "{:?}",
            run.cut_short
        );
        assert_eq!(run.transitions.len(), 2, "the transitions of the two chunks before it");
        assert!(read_frames(&path).unwrap().is_empty());
    }

    #[test]
    fn a_run_killed_midway_leaves_everything_up_to_its_last_transition() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let press = press();
        let ts = transitions(&press);
        for (k, t) in ts.iter().take(3).enumerate() {
            r.transition(t, k as f64).unwrap();
        }
        // the process dies here: the file on disk is what the flushes wrote (forget skips the writer's own close)
        let on_disk = std::fs::read(&path).unwrap();
        std::mem::forget(r);
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &on_disk).unwrap();
        let run = read_run(&cut).unwrap();
        assert!(run.cut_short.is_some(), "the reader says the file was cut short");
        assert_eq!(run.transitions.len(), 3);
        assert_eq!(run.actions.len(), 1);
        assert!(matches!(read_run(&dir.path().join("missing.mcap")), Err(RecordError::Io { .. })));
        for not_mcap in [&b""[..], b"# a README\n"] {
            std::fs::write(&cut, not_mcap).unwrap();
            assert!(read_run(&cut).unwrap_err().to_string().contains("not an MCAP file"));
        }
    }
}
