//! The voxel-column concavity filter: drop samples that lie above a surface the cameras saw.
//!
//! A watertight reconstruction (the alpha = 0.2 hull especially) fills concavities that the cameras saw open, such as
//! a punch's hole. The cameras see the dough from above, so in each vertical column of `voxel_m` x `voxel_m` the
//! observed dough points bound the dough from above. The reference keeps a sample when an observed voxel lies
//! above it and none below. Columns the cameras did not observe at all say nothing, and their samples are kept
//! (a sparse cloud, such as the 4096-point real captures, leaves many 1 mm columns empty).
use nalgebra::Point3;
use std::collections::HashMap;

/// Keeps the samples whose column holds no observation more than `voxel_m` below them (so every observation there
/// lies above: the sample is under the seen surface), or no observation at all.
pub fn concavity_filter(samples: &[Point3<f32>], observed: &[Point3<f32>], voxel_m: f32) -> Vec<Point3<f32>> {
    let key = |p: &Point3<f32>| ((p.x / voxel_m).floor() as i32, (p.y / voxel_m).floor() as i32);
    // lowest observation per column: a sample with an observation below it is in seen-open space
    let mut cols: HashMap<(i32, i32), f32> = HashMap::with_capacity(observed.len());
    for p in observed {
        let e = cols.entry(key(p)).or_insert(p.z);
        *e = e.min(p.z);
    }
    samples
        .iter()
        .filter(|s| match cols.get(&key(s)) {
            None => true,
            Some(&zmin) => zmin >= s.z - voxel_m,
        })
        .copied()
        .collect()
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
            Point3::new(0.0505, 0.0005, 0.015), // unobserved column: keep
        ];
        let kept = concavity_filter(&samples, &obs, 0.001);
        assert_eq!(kept, vec![samples[1], samples[2], samples[3]]);
    }
}
