//! Small file formats: `.npy` arrays (RoboCook's particle files) and `.ply` point clouds (its camera clouds).
use crate::{CoreError, PointCloud};
use nalgebra::Point3;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

/// Reads an `(N, 3)` float32 or float64 `.npy` file as points.
pub fn read_npy_points(path: &Path) -> Result<Vec<Point3<f32>>, CoreError> {
    let bytes = std::fs::read(path).map_err(|e| CoreError::io(path, e))?;
    npy_points_from_bytes(&bytes).map_err(|reason| CoreError::Npy { path: path.to_owned(), reason })
}

/// Parses the bytes of an `(N, 3)` float32 or float64 `.npy` array.
pub fn npy_points_from_bytes(bytes: &[u8]) -> Result<Vec<Point3<f32>>, String> {
    let (shape, flat) = npy_f32_from_bytes(bytes)?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(format!("expected shape (N, 3), got {shape:?}"));
    }
    Ok(flat.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect())
}

/// The deepest nesting of brackets a `.npy` header may have: a float array's is 2 (the dict, the shape's tuple); a
/// structured dtype's list of fields adds a few.
const NPY_HEADER_MAX_DEPTH: usize = 8;

/// Checks a `.npy` file's header before `npyz` parses it: a header longer than the file is refused (`npyz` would
/// allocate its declared length first: up to 4 GiB), and so is one nested deeper than [`NPY_HEADER_MAX_DEPTH`]
/// (`npyz`'s parser of Python literals takes time exponential in the nesting of brackets: a 118-byte header of 16
/// nested lists took 850 s). A file too short to say its header's length is left to `npyz`'s own message.
fn check_npy_header(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return Ok(());
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        _ => return Ok(()),
    };
    // npyz allocates the header's declared length before reading it (a version-2 header may declare 4 GiB)
    if len > bytes.len() - start {
        return Err(format!("the header declares {len} bytes, the file holds {} after its start", bytes.len() - start));
    }
    let header = &bytes[start..start + len];
    let mut depth = 0usize;
    for &b in header {
        match b {
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > NPY_HEADER_MAX_DEPTH {
                    return Err(format!(
                        "the header nests brackets deeper than {NPY_HEADER_MAX_DEPTH} (not a header numpy writes)"
                    ));
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

/// Parses a float32 or float64 `.npy` array of any shape into (shape, values in C order as f32).
pub fn npy_f32_from_bytes(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), String> {
    check_npy_header(bytes)?;
    let npy = npyz::NpyFile::new(bytes).map_err(|e| e.to_string())?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let fortran = npy.order() == npyz::Order::Fortran;
    let dtype = npy.dtype();
    let values: Vec<f32> = match npy.try_data::<f32>() {
        Ok(r) => r.collect::<Result<_, _>>().map_err(|e| e.to_string())?,
        Err(npy) => match npy.try_data::<f64>() {
            Ok(r) => r.map(|x| x.map(|v| v as f32)).collect::<Result<_, _>>().map_err(|e| e.to_string())?,
            Err(_) => return Err(format!("dtype {dtype:?} is not float32 or float64")),
        },
    };
    if fortran && shape.len() == 2 {
        let (n, m) = (shape[0], shape[1]);
        let mut c = vec![0.0; values.len()];
        for i in 0..n {
            for j in 0..m {
                c[i * m + j] = values[j * n + i];
            }
        }
        return Ok((shape, c));
    }
    Ok((shape, values))
}

/// Writes a little-endian float32 `.npy` array of the given shape (C order).
pub fn write_npy_f32(path: &Path, shape: &[usize], values: &[f32]) -> Result<(), CoreError> {
    assert_eq!(shape.iter().product::<usize>(), values.len(), "shape matches data");
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_txt}, }}");
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 4 * values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, out).map_err(|e| CoreError::io(path, e))
}

/// Writes points as an `(N, 3)` float32 `.npy`.
pub fn write_npy_points(path: &Path, points: &[Point3<f32>]) -> Result<(), CoreError> {
    let flat: Vec<f32> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    write_npy_f32(path, &[points.len(), 3], &flat)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum PlyType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl PlyType {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn read_le(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

/// Reads the `vertex` element of a `.ply` file (binary little-endian or ASCII): x, y, z and, when present, colours
/// (`red`/`green`/`blue` as uchar 0-255 or float 0-1) and normals (`nx`/`ny`/`nz`).
pub fn read_ply(path: &Path) -> Result<PointCloud, CoreError> {
    let file = std::fs::File::open(path).map_err(|e| CoreError::io(path, e))?;
    let err = |reason: String| CoreError::Ply { path: path.to_owned(), reason };
    let mut rd = BufReader::new(file);
    let mut line = String::new();
    rd.read_line(&mut line).map_err(|e| CoreError::io(path, e))?;
    if line.trim() != "ply" {
        return Err(err("missing 'ply' magic".into()));
    }
    let mut format = None;
    // (name, count, properties) of each element in the header
    type Element = (String, usize, Vec<(String, PlyType)>);
    let mut elements: Vec<Element> = Vec::new();
    loop {
        line.clear();
        if rd.read_line(&mut line).map_err(|e| CoreError::io(path, e))? == 0 {
            return Err(err("header ends before end_header".into()));
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.as_slice() {
            ["format", f, _] => format = Some(f.to_string()),
            ["element", name, n] => {
                let n = n.parse().map_err(|_| err(format!("bad element count '{n}'")))?;
                elements.push((name.to_string(), n, Vec::new()));
            }
            ["property", "list", ..] => {
                return Err(err("list properties (faces) are not supported".into()));
            }
            ["property", ty, name] => {
                let ty = PlyType::parse(ty).ok_or_else(|| err(format!("unknown property type '{ty}'")))?;
                elements
                    .last_mut()
                    .ok_or_else(|| err("property before element".into()))?
                    .2
                    .push((name.to_string(), ty));
            }
            ["end_header"] => break,
            _ => {}
        }
    }
    let format = format.ok_or_else(|| err("no format line".into()))?;
    let (vname, n, props) = elements.first().ok_or_else(|| err("no element".into()))?;
    if vname != "vertex" {
        return Err(err(format!("first element is '{vname}', expected 'vertex'")));
    }
    let idx = |name: &str| props.iter().position(|(p, _)| p == name);
    let (ix, iy, iz) = match (idx("x"), idx("y"), idx("z")) {
        (Some(a), Some(b), Some(c)) => (a, b, c),
        _ => return Err(err("vertex lacks x, y or z".into())),
    };
    let rgb = match (idx("red"), idx("green"), idx("blue")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let nrm = match (idx("nx"), idx("ny"), idx("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(*n);
    match format.as_str() {
        "binary_little_endian" => {
            let stride: usize = props.iter().map(|(_, t)| t.size()).sum();
            let mut buf = vec![0u8; stride * n];
            rd.read_exact(&mut buf).map_err(|_| err(format!("file ends before {n} vertices")))?;
            for rec in buf.chunks_exact(stride) {
                let mut off = 0;
                let mut row = Vec::with_capacity(props.len());
                for (_, t) in props {
                    row.push(t.read_le(&rec[off..off + t.size()]));
                    off += t.size();
                }
                rows.push(row);
            }
        }
        "ascii" => {
            for i in 0..*n {
                line.clear();
                rd.read_line(&mut line).map_err(|e| CoreError::io(path, e))?;
                let row: Result<Vec<f64>, _> = line.split_whitespace().map(|t| t.parse::<f64>()).collect();
                let row = row.map_err(|_| err(format!("vertex {i}: not numbers")))?;
                if row.len() < props.len() {
                    return Err(err(format!("vertex {i}: {} values, expected {}", row.len(), props.len())));
                }
                rows.push(row);
            }
        }
        other => {
            return Err(err(format!("format '{other}' is not supported (use binary_little_endian or ascii)")));
        }
    }
    let points = rows.iter().map(|r| Point3::new(r[ix] as f32, r[iy] as f32, r[iz] as f32)).collect();
    let colors = rgb.map(|c| {
        let scale = if props[c[0]].1 == PlyType::U8 { 1.0 / 255.0 } else { 1.0 };
        rows.iter().map(|r| c.map(|k| (r[k] * scale) as f32)).collect()
    });
    let normals = nrm
        .map(|c| rows.iter().map(|r| nalgebra::Vector3::new(r[c[0]] as f32, r[c[1]] as f32, r[c[2]] as f32)).collect());
    Ok(PointCloud { points, colors, normals })
}

/// Writes a binary little-endian `.ply` with x, y, z (float) and, when present, uchar colours.
pub fn write_ply(path: &Path, cloud: &PointCloud) -> Result<(), CoreError> {
    let mut out = Vec::new();
    let mut header = format!("ply\nformat binary_little_endian 1.0\nelement vertex {}\n", cloud.len());
    header.push_str("property float x\nproperty float y\nproperty float z\n");
    if cloud.colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str("end_header\n");
    out.write_all(header.as_bytes()).expect("write to Vec");
    for (i, p) in cloud.points.iter().enumerate() {
        for c in [p.x, p.y, p.z] {
            out.extend_from_slice(&c.to_le_bytes());
        }
        if let Some(cols) = &cloud.colors {
            out.extend(cols[i].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8));
        }
    }
    std::fs::write(path, out).map_err(|e| CoreError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let pts = vec![Point3::new(1.0, 2.0, 3.0), Point3::new(-1.0, 0.5, 0.25)];
        write_npy_points(&p, &pts).unwrap();
        assert_eq!(read_npy_points(&p).unwrap(), pts);
    }

    #[test]
    fn npy_rejects_wrong_shape_and_garbage() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        write_npy_f32(&p, &[4], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!(matches!(read_npy_points(&p), Err(CoreError::Npy { .. })));
        std::fs::write(&p, b"not an npy").unwrap();
        assert!(matches!(read_npy_points(&p), Err(CoreError::Npy { .. })));
        assert!(matches!(read_npy_points(&dir.path().join("missing.npy")), Err(CoreError::Io { .. })));
    }

    #[test]
    fn an_npy_header_longer_than_its_file_or_nested_past_any_numpy_writes_is_refused_at_once() {
        // the fuzzer's input (fuzz/regressions/npy/): npyz's parser took 850 s on its 16 nested lists
        let mut header = b"{'descr': '<f4', 'fortran_order':[[[[[[[[[[[[[[[[ False, 'shape': (4, 3), }".to_vec();
        header.resize(117, b' ');
        header.push(b'\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(&header);
        bytes.extend_from_slice(&[0u8; 48][..]);
        let t0 = std::time::Instant::now();
        let err = npy_points_from_bytes(&bytes).unwrap_err();
        assert!(err.contains("nests brackets deeper than 8"), "{err}");
        assert!(t0.elapsed().as_secs() < 5, "refused without parsing");
        // a version-2 header declaring more bytes than the file holds is refused before anything is allocated
        let mut long = b"\x93NUMPY\x02\x00".to_vec();
        long.extend_from_slice(&3_774_873_600u32.to_le_bytes());
        long.extend_from_slice(b"{'descr': '<f4', }");
        let err = npy_points_from_bytes(&long).unwrap_err();
        assert!(err.contains("declares 3774873600 bytes, the file holds 18"), "{err}");
        // the same header at numpy's own depth is read as before
        let mut ok = Vec::new();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        write_npy_f32(&p, &[4, 3], &[0.5f32; 12]).unwrap();
        ok.extend_from_slice(&std::fs::read(&p).unwrap());
        assert_eq!(npy_points_from_bytes(&ok).unwrap().len(), 4);
    }

    #[test]
    fn ply_round_trip_with_colors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ply");
        let cloud = PointCloud::with_colors(vec![Point3::new(0.1, 0.2, 0.3)], vec![[1.0, 0.0, 0.5]]);
        write_ply(&p, &cloud).unwrap();
        let back = read_ply(&p).unwrap();
        assert_eq!(back.points, cloud.points);
        let c = back.colors.unwrap()[0];
        assert!((c[2] - 128.0 / 255.0).abs() < 1e-6);
        std::fs::write(&p, b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nend_header\n")
            .unwrap();
        assert!(matches!(read_ply(&p), Err(CoreError::Ply { .. })));
    }
}
