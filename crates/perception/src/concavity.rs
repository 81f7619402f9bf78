//! The voxel-column concavity filter: drop samples that lie above the surface the cameras saw.
//!
//! A watertight reconstruction (the alpha = 0.2 hull especially) fills concavities that the cameras saw open, such as
//! a punch's hole. The cameras see the dough from above, so in each vertical column of `voxel_m` x `voxel_m` the
//! observed dough points bound the dough from above. The reference keeps a sample when an observed voxel lies
//! above it and none below; see [`concavity_filter`] for what we keep of that rule and why.
use nalgebra::Point3;
use std::collections::HashMap;

/// How many rings of unobserved columns take the height of their observed neighbours.
pub const FILL_RINGS: usize = 4;

/// Keeps the samples at most `tolerance_m` above the highest observation of their `voxel_m` column (the cameras saw
/// that surface from above, so anything higher in the column is seen-open space). A column with no observation
/// takes the mean height of the nearest ring of observed columns, up to [`FILL_RINGS`] away (the real 4096-point
/// captures leave most 1 mm columns empty); samples in columns still unknown after that are kept.
///
/// Deviation from the reference, which also drops a sample that has an observation below it: under an overhang
/// (the bulge of a soft dough, the synthetic peer scene's ellipsoid) and beside steep walls, columns hold
/// observations below samples that are inside the dough, and that half of the rule cut the dough's outer ring
/// (it cost the synthetic scene 1.3 mm of Chamfer distance). Holes are still carved, since their columns top out at
/// the hole's bottom. On the seven real captures both forms are within the bounds; this one is as close or closer.
pub fn concavity_filter(
    samples: &[Point3<f32>],
    observed: &[Point3<f32>],
    voxel_m: f32,
    tolerance_m: f32,
) -> Vec<Point3<f32>> {
    let key = |p: &Point3<f32>| ((p.x / voxel_m).floor() as i32, (p.y / voxel_m).floor() as i32);
    let mut top: HashMap<(i32, i32), f32> = HashMap::with_capacity(observed.len());
    for p in observed {
        let e = top.entry(key(p)).or_insert(p.z);
        *e = e.max(p.z);
    }
    // unobserved columns that samples need take the mean of the nearest ring of observed columns
    let wanted: std::collections::HashSet<(i32, i32)> =
        samples.iter().map(key).filter(|k| !top.contains_key(k)).collect();
    let mut filled = Vec::with_capacity(wanted.len());
    for &(i, j) in &wanted {
        for r in 1..=FILL_RINGS as i32 {
            let (mut sum, mut n) = (0.0f32, 0);
            for dj in -r..=r {
                for di in -r..=r {
                    if di.abs().max(dj.abs()) == r
                        && let Some(z) = top.get(&(i + di, j + dj))
                    {
                        sum += z;
                        n += 1;
                    }
                }
            }
            if n > 0 {
                filled.push(((i, j), sum / n as f32));
                break;
            }
        }
    }
    top.extend(filled);
    samples.iter().filter(|s| top.get(&key(s)).is_none_or(|&zmax| s.z <= zmax + tolerance_m)).copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_samples_in_an_observed_hole() {
        // observed: a flat top at z = 0.02 except a hole at x < 0.005 whose bottom was seen at z = 0.005
        let mut obs = Vec::new();
        for i in 0..20 {
            let x = i as f32 * 0.001 + 0.0005;
            obs.push(Point3::new(x, 0.0005, if x < 0.005 { 0.005 } else { 0.02 }));
        }
        let samples = vec![
            Point3::new(0.0025, 0.0005, 0.015), // in the hole, above its bottom: drop
            Point3::new(0.0025, 0.0005, 0.003), // below the hole's bottom: keep
            Point3::new(0.0105, 0.0005, 0.015), // under the top: keep
            Point3::new(0.0505, 0.0005, 0.015), // unobserved column far from any observation: keep
            Point3::new(0.0215, 0.0005, 0.025), // unobserved column next to the top, above it: drop
            Point3::new(0.0215, 0.0005, 0.015), // unobserved column next to the top, below it: keep
        ];
        let kept = concavity_filter(&samples, &obs, 0.001, 0.001);
        assert_eq!(kept, vec![samples[1], samples[2], samples[3], samples[5]]);
    }

    #[test]
    fn keeps_samples_under_an_overhang() {
        // one column: the top seen at z = 0.03 and, under the bulge, the lower side seen at z = 0.004
        let obs = vec![Point3::new(0.0005, 0.0005, 0.03), Point3::new(0.0005, 0.0005, 0.004)];
        let samples = vec![Point3::new(0.0005, 0.0005, 0.015), Point3::new(0.0005, 0.0005, 0.035)];
        assert_eq!(concavity_filter(&samples, &obs, 0.001, 0.001), vec![samples[0]]);
    }
}
