//! Point clouds: positions with optional colours and normals.
use nalgebra::{Isometry3, Point3, Vector3};

/// A point cloud. `points`: metres, in the frame its owner names; `colors`: RGB in [0, 1]; `normals`: unit vectors.
/// When present, `colors` and `normals` have one entry per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions, metres.
    pub points: Vec<Point3<f32>>,
    /// Optional RGB colours in [0, 1], one per point.
    pub colors: Option<Vec<[f32; 3]>>,
    /// Optional unit normals, one per point.
    pub normals: Option<Vec<Vector3<f32>>>,
}

impl PointCloud {
    /// A cloud of positions only.
    pub fn from_points(points: Vec<Point3<f32>>) -> Self {
        Self { points, colors: None, normals: None }
    }

    /// A cloud of positions and colours. Panics (a bug) if the lengths differ.
    pub fn with_colors(points: Vec<Point3<f32>>, colors: Vec<[f32; 3]>) -> Self {
        assert_eq!(points.len(), colors.len(), "one colour per point");
        Self { points, colors: Some(colors), normals: None }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Index of the first point with a NaN or infinite coordinate, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite()))
    }

    /// The cloud expressed in another frame: `self` is in frame A, `b_from_a` maps A to B.
    pub fn transformed(&self, b_from_a: &Isometry3<f32>) -> Self {
        Self {
            points: self.points.iter().map(|p| b_from_a * p).collect(),
            colors: self.colors.clone(),
            normals: self.normals.as_ref().map(|n| n.iter().map(|v| b_from_a * v).collect()),
        }
    }

    /// Keeps the points whose `keep` flag is true (colours and normals follow).
    pub fn select(&self, keep: &[bool]) -> Self {
        debug_assert_eq!(keep.len(), self.len());
        let pick = |i: usize| keep[i];
        Self {
            points: self.points.iter().enumerate().filter(|(i, _)| pick(*i)).map(|(_, p)| *p).collect(),
            colors: self
                .colors
                .as_ref()
                .map(|c| c.iter().enumerate().filter(|(i, _)| pick(*i)).map(|(_, c)| *c).collect()),
            normals: self
                .normals
                .as_ref()
                .map(|n| n.iter().enumerate().filter(|(i, _)| pick(*i)).map(|(_, n)| *n).collect()),
        }
    }

    /// Appends another cloud. Colours (normals) are kept only if both clouds have them.
    pub fn extend(&mut self, other: &PointCloud) {
        self.colors = match (self.colors.take(), &other.colors) {
            (Some(mut a), Some(b)) => {
                a.extend_from_slice(b);
                Some(a)
            }
            (None, Some(b)) if self.points.is_empty() => Some(b.clone()),
            _ => None,
        };
        self.normals = match (self.normals.take(), &other.normals) {
            (Some(mut a), Some(b)) => {
                a.extend_from_slice(b);
                Some(a)
            }
            (None, Some(b)) if self.points.is_empty() => Some(b.clone()),
            _ => None,
        };
        self.points.extend_from_slice(&other.points);
    }

    /// Axis-aligned bounds (min, max); `None` for an empty cloud.
    pub fn bounds(&self) -> Option<(Point3<f32>, Point3<f32>)> {
        bounds(&self.points)
    }

    /// Mean of the positions; `None` for an empty cloud.
    pub fn centroid(&self) -> Option<Point3<f32>> {
        centroid(&self.points)
    }

    /// Positions as `[x, y, z]` rows.
    pub fn to_rows(&self) -> Vec<[f32; 3]> {
        self.points.iter().map(|p| [p.x, p.y, p.z]).collect()
    }
}

/// Axis-aligned bounds (min, max) of a point set; `None` when empty.
pub fn bounds(points: &[Point3<f32>]) -> Option<(Point3<f32>, Point3<f32>)> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))))
}

/// The `q` quantile (0 to 1) of values sorted ascending: the nearest rank, index `round((n - 1) q)`; `None` when
/// empty.
pub fn quantile_sorted(sorted: &[f32], q: f32) -> Option<f32> {
    let last = sorted.len().checked_sub(1)?;
    sorted.get((last as f32 * q.clamp(0.0, 1.0)).round() as usize).copied()
}

/// Mean of a point set; `None` when empty.
pub fn centroid(points: &[Point3<f32>]) -> Option<Point3<f32>> {
    if points.is_empty() {
        return None;
    }
    let sum: Vector3<f64> = points.iter().map(|p| p.coords.cast::<f64>()).sum();
    Some(Point3::from((sum / points.len() as f64).cast::<f32>()))
}

/// Converts `[x, y, z]` rows to points.
pub fn points_from_rows(rows: &[[f32; 3]]) -> Vec<Point3<f32>> {
    rows.iter().map(|r| Point3::new(r[0], r[1], r[2])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_take_the_nearest_rank() {
        let v: Vec<f32> = (0..21).map(|i| i as f32).collect();
        assert_eq!(quantile_sorted(&v, 0.95), Some(19.0));
        assert_eq!(quantile_sorted(&v, 0.005), Some(0.0));
        assert_eq!(quantile_sorted(&v, 1.0), Some(20.0));
        assert_eq!(quantile_sorted(&[3.0], 0.5), Some(3.0));
        assert_eq!(quantile_sorted(&[], 0.5), None);
    }

    #[test]
    fn select_keeps_attributes_aligned() {
        let pc = PointCloud::with_colors(
            vec![Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0), Point3::new(2.0, 0.0, 0.0)],
            vec![[0.0; 3], [0.5; 3], [1.0; 3]],
        );
        let s = pc.select(&[false, true, true]);
        assert_eq!(s.points[0].x, 1.0);
        assert_eq!(s.colors.as_ref().unwrap()[1], [1.0; 3]);
    }

    #[test]
    fn bounds_and_centroid() {
        let p = vec![Point3::new(0.0, 1.0, 2.0), Point3::new(2.0, -1.0, 0.0)];
        let (lo, hi) = bounds(&p).unwrap();
        assert_eq!(lo, Point3::new(0.0, -1.0, 0.0));
        assert_eq!(hi, Point3::new(2.0, 1.0, 2.0));
        assert_eq!(centroid(&p).unwrap(), Point3::new(1.0, 0.0, 1.0));
        assert!(bounds(&[]).is_none());
    }
}
