//! The few vector operations the distance kernels need (Chamfer's distance tile, the radius graph's window tests, the
//! grid kNN's candidate gathering, the EMD auction's rescan), once per x86-64 vector width, under the same names so
//! that one kernel body written as a macro compiles for both:
//! `avx512` (16 lanes, AVX-512F) and `avx2` (8 lanes, AVX2 + FMA), both also with POPCNT and BMI1 (which every CPU with
//! AVX2 has). Each function is compiled for its features, so a
//! kernel compiled for the same features calls them safely and inlines them; [`best`] says which one the CPU runs.
//!
//! Explicit because the compiler did not vectorise the portable form of these loops (measured on Chamfer at 300
//! points: 154 us portable against 12 us in AVX-512 vectors). Other CPUs and architectures keep the portable paths.

/// The widest vector unit of this CPU that the kernels have a build for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// 16 lanes.
    Avx512,
    /// 8 lanes.
    Avx2,
}

/// The vector unit to run the kernels on, or `None` where they have no build for this CPU (the portable paths run).
/// `ROBOCOOK_SIMD=avx2` or `=portable` in the environment (read once) caps it, to compare the paths on one machine.
pub(crate) fn best() -> Option<Isa> {
    static CHOICE: std::sync::OnceLock<Option<Isa>> = std::sync::OnceLock::new();
    *CHOICE.get_or_init(|| {
        let cap = std::env::var("ROBOCOOK_SIMD").unwrap_or_default();
        detect().filter(|_| cap != "portable").map(|isa| if cap == "avx2" { Isa::Avx2 } else { isa })
    })
}

fn detect() -> Option<Isa> {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("popcnt")
            && is_x86_feature_detected!("bmi1");
        if is_x86_feature_detected!("avx512f") && avx2 {
            return Some(Isa::Avx512);
        }
        if avx2 {
            return Some(Isa::Avx2);
        }
    }
    None
}

/// Generates one width's module: `W` lanes of `f32` in `V`.
#[cfg(target_arch = "x86_64")]
macro_rules! isa {
    ($module:ident, $features:literal, $w:literal, $v:ty, $load:ident, $store:ident, $set1:ident, $sub:ident,
     $mul:ident, $add:ident, $fmadd:ident, $min:ident, { $($own:item)* }) => {
        #[allow(dead_code)] // each kernel uses the operations it needs
        pub(crate) mod $module {
            use std::arch::x86_64::*;

            /// Lanes.
            pub(crate) const W: usize = $w;
            /// A vector of `W` floats.
            pub(crate) type V = $v;

            /// Loads `W` floats.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn load(s: &[f32; W]) -> V {
                // SAFETY: `s` holds W floats; the load is unaligned.
                unsafe { $load(s.as_ptr()) }
            }
            /// Stores `W` floats.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn store(s: &mut [f32; W], v: V) {
                // SAFETY: as `load`.
                unsafe { $store(s.as_mut_ptr(), v) }
            }
            /// All lanes `x`.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn splat(x: f32) -> V {
                $set1(x)
            }
            /// A point in all lanes, coordinate by coordinate.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn splat3(p: [f32; 3]) -> [V; 3] {
                [$set1(p[0]), $set1(p[1]), $set1(p[2])]
            }
            /// Squared distances from `p` (splatted) to the points `[j, j + W)` of `cols`, evaluated as
            /// `(dx dx + dy dy) + dz dz` without fused operations: bit for bit what the portable code computes, so
            /// a pair exactly on a radius is in or out alike on every path.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn dist2_at(cols: &super::Columns, j: usize, p: &[V; 3]) -> V {
                assert!(j + W <= cols.padded_len());
                // SAFETY: just checked; all three columns have the padded length.
                let (x, y, z) = unsafe {
                    ($load(cols.c[0].as_ptr().add(j)), $load(cols.c[1].as_ptr().add(j)), $load(cols.c[2].as_ptr().add(j)))
                };
                let (dx, dy, dz) = ($sub(x, p[0]), $sub(y, p[1]), $sub(z, p[2]));
                $add($add($mul(dx, dx), $mul(dy, dy)), $mul(dz, dz))
            }
            /// [`dist2_at`]'s distances, from coordinates already in registers, with fused multiply-adds: faster,
            /// for sums where the last bit does not decide anything.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn dist2_fused(x: V, y: V, z: V, p: [f32; 3]) -> V {
                let (dx, dy, dz) = ($sub(x, $set1(p[0])), $sub(y, $set1(p[1])), $sub(z, $set1(p[2])));
                $fmadd(dz, dz, $fmadd(dy, dy, $mul(dx, dx)))
            }
            /// Lane-wise minimum.
            #[inline]
            #[target_feature(enable = $features)]
            pub(crate) fn min(a: V, b: V) -> V {
                $min(a, b)
            }
            // What differs between the widths: the masks and the compress.
            $($own)*
        }
    };
}

#[cfg(target_arch = "x86_64")]
isa!(
    avx512,
    "avx512f",
    16,
    __m512,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_set1_ps,
    _mm512_sub_ps,
    _mm512_mul_ps,
    _mm512_add_ps,
    _mm512_fmadd_ps,
    _mm512_min_ps,
    {
        /// Bit `l` set where lane `l` of `a` is `<= b` (false for NaN).
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(crate) fn le_mask(a: V, b: V) -> u32 {
            _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) as u32
        }
        /// For each set bit `l` of `mask`, in order: the id of point `j + l` of `cols` to the front of `ids`, and
        /// lane `l` of `v` to the front of `vals` (each needs `W` slots: whole vectors are stored); returns how many.
        #[inline]
        #[target_feature(enable = "avx512f")]
        pub(crate) fn compress(
            mask: u32,
            cols: &super::Columns,
            j: usize,
            v: V,
            ids: &mut [std::mem::MaybeUninit<u32>],
            vals: Option<&mut [std::mem::MaybeUninit<f32>]>,
        ) -> usize {
            assert!(ids.len() >= W && j + W <= cols.ids.len());
            // SAFETY: [j, j + W) is within the ids (checked); `ids` has W slots (checked); unaligned loads/stores.
            unsafe {
                let at = _mm512_loadu_si512(cols.ids.as_ptr().add(j).cast());
                _mm512_storeu_si512(ids.as_mut_ptr().cast(), _mm512_maskz_compress_epi32(mask as u16, at));
            }
            if let Some(vals) = vals {
                assert!(vals.len() >= W);
                // SAFETY: as above.
                unsafe { _mm512_storeu_ps(vals.as_mut_ptr().cast(), _mm512_maskz_compress_ps(mask as u16, v)) };
            }
            mask.count_ones() as usize
        }
        /// The columns `j` with `row[j] + p[j] <= bound`, ascending, to the front of `ids`, and those sums to the
        /// front of `vals` (each needs 16 slots beyond `row.len()`: whole vectors are stored); returns how many.
        /// Sixteen f32 lanes, the tail by masked loads. (The auction's rescan; AVX-512 only: AVX2 machines keep the
        /// scalar loop.)
        #[target_feature(enable = "avx512f,popcnt")]
        pub(crate) fn under_bound_f32(row: &[f32], p: &[f32], bound: f32, ids: &mut [u32], vals: &mut [f32]) -> usize {
            let n = row.len();
            assert!(p.len() == n && ids.len() >= n + 16 && vals.len() >= n + 16);
            let b = _mm512_set1_ps(bound);
            let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
            let (mut cnt, mut j) = (0usize, 0usize);
            while j < n {
                let live: u16 = if n - j >= 16 { 0xffff } else { (1u16 << (n - j)) - 1 };
                // SAFETY: masked loads read only the live lanes, all within `row` and `p`; the stores write 16 u32
                // and 16 f32 at `cnt <= j < n`, within the slack checked above.
                unsafe {
                    let w = _mm512_add_ps(
                        _mm512_maskz_loadu_ps(live, row.as_ptr().add(j)),
                        _mm512_maskz_loadu_ps(live, p.as_ptr().add(j)),
                    );
                    let mask = _mm512_mask_cmp_ps_mask::<_CMP_LE_OQ>(live, w, b);
                    let at = _mm512_add_epi32(_mm512_set1_epi32(j as i32), lanes);
                    _mm512_storeu_si512(ids.as_mut_ptr().add(cnt).cast(), _mm512_maskz_compress_epi32(mask, at));
                    _mm512_storeu_ps(vals.as_mut_ptr().add(cnt), _mm512_maskz_compress_ps(mask, w));
                    cnt += mask.count_ones() as usize;
                }
                j += 16;
            }
            cnt
        }
    }
);
#[cfg(target_arch = "x86_64")]
isa!(
    avx2,
    "avx2,fma",
    8,
    __m256,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_set1_ps,
    _mm256_sub_ps,
    _mm256_mul_ps,
    _mm256_add_ps,
    _mm256_fmadd_ps,
    _mm256_min_ps,
    {
        /// Bit `l` set where lane `l` of `a` is `<= b` (false for NaN).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        pub(crate) fn le_mask(a: V, b: V) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(a, b)) as u32
        }
        /// For each 8-bit mask, the indices of its set bits in order (AVX2 has no compress instruction).
        static SET_LANES: [[u32; 8]; 256] = {
            let mut t = [[0u32; 8]; 256];
            let mut m = 0;
            while m < 256 {
                let (mut k, mut l) = (0, 0);
                while l < 8 {
                    if (m >> l) & 1 == 1 {
                        t[m][k] = l as u32;
                        k += 1;
                    }
                    l += 1;
                }
                m += 1;
            }
            t
        };
        /// As AVX-512's `compress`, through a table of lane permutations.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        pub(crate) fn compress(
            mask: u32,
            cols: &super::Columns,
            j: usize,
            v: V,
            ids: &mut [std::mem::MaybeUninit<u32>],
            vals: Option<&mut [std::mem::MaybeUninit<f32>]>,
        ) -> usize {
            assert!(ids.len() >= W && j + W <= cols.ids.len());
            let m = (mask & 0xff) as usize;
            // SAFETY: a table row is 8 u32; [j, j + W) is within the ids and `ids` has W = 8 slots (checked); the
            // loads and stores are unaligned.
            unsafe {
                let perm = _mm256_loadu_si256(SET_LANES[m].as_ptr().cast());
                let at = _mm256_loadu_si256(cols.ids.as_ptr().add(j).cast());
                _mm256_storeu_si256(ids.as_mut_ptr().cast(), _mm256_permutevar8x32_epi32(at, perm));
                if let Some(vals) = vals {
                    assert!(vals.len() >= W);
                    _mm256_storeu_ps(vals.as_mut_ptr().cast(), _mm256_permutevar8x32_ps(v, perm));
                }
            }
            m.count_ones() as usize
        }
    }
);

/// The same operations on plain arrays of 8 lanes, for CPUs and architectures without the vector builds: the radius
/// graph's kernels compile from the same body for all three, so every path finds the same edges in the same order.
pub(crate) mod portable {
    use super::Columns;
    use std::mem::MaybeUninit;

    /// Lanes.
    pub(crate) const W: usize = 8;
    /// `W` floats.
    pub(crate) type V = [f32; W];

    /// All lanes `x`.
    #[inline(always)]
    pub(crate) fn splat(x: f32) -> V {
        [x; W]
    }
    /// A point in all lanes, coordinate by coordinate.
    #[inline(always)]
    pub(crate) fn splat3(p: [f32; 3]) -> [V; 3] {
        [[p[0]; W], [p[1]; W], [p[2]; W]]
    }
    /// Squared distances from `p` to the points `[j, j + W)` of `cols`, `(dx dx + dy dy) + dz dz`.
    #[inline(always)]
    pub(crate) fn dist2_at(cols: &Columns, j: usize, p: &[V; 3]) -> V {
        let (x, y, z) = (&cols.c[0][j..j + W], &cols.c[1][j..j + W], &cols.c[2][j..j + W]);
        std::array::from_fn(|l| {
            let (dx, dy, dz) = (x[l] - p[0][l], y[l] - p[1][l], z[l] - p[2][l]);
            dx * dx + dy * dy + dz * dz
        })
    }
    /// Bit `l` set where `a[l] <= b[l]`.
    #[inline(always)]
    pub(crate) fn le_mask(a: V, b: V) -> u32 {
        (0..W).fold(0, |m, l| m | (((a[l] <= b[l]) as u32) << l))
    }
    /// As the vector `compress`: every lane is written, and the count advances only past the selected ones.
    #[inline(always)]
    pub(crate) fn compress(
        mask: u32,
        cols: &Columns,
        j: usize,
        v: V,
        ids: &mut [MaybeUninit<u32>],
        mut vals: Option<&mut [MaybeUninit<f32>]>,
    ) -> usize {
        let (ids, at) = (&mut ids[..W], &cols.ids[j..j + W]);
        let mut k = 0;
        for l in 0..W {
            ids[k].write(at[l]);
            if let Some(vals) = vals.as_deref_mut() {
                vals[k].write(v[l]);
            }
            k += ((mask >> l) & 1) as usize;
        }
        k
    }
}

/// The indices of `pts` in order of x (ties by index), sorted through integer keys that order like the floats: cheaper
/// than comparing floats. The points must be finite (callers check).
pub(crate) fn x_order(pts: &[nalgebra::Point3<f32>]) -> Vec<u32> {
    // the float's bits as an unsigned integer that orders like the float, above the index: one u64 per point
    let key = |x: f32| {
        let b = x.to_bits();
        if b >> 31 == 1 { !b } else { b | (1 << 31) }
    };
    let mut keyed: Vec<u64> = pts.iter().enumerate().map(|(i, p)| ((key(p.x) as u64) << 32) | i as u64).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|k| k as u32).collect()
}

/// Coordinates apart, each padded with points at infinity to a whole number of 16-lane blocks (so of 8-lane ones
/// too): a padding lane is never within any radius and never anyone's nearest. With each point's id (its index in
/// the caller's slice).
pub(crate) struct Columns {
    /// x, y, z.
    pub(crate) c: [Vec<f32>; 3],
    /// The id of each point (`u32::MAX` for the padding).
    pub(crate) ids: Vec<u32>,
    /// Points before the padding.
    pub(crate) len: usize,
}

impl Columns {
    /// The points in their order.
    pub(crate) fn new(pts: &[nalgebra::Point3<f32>]) -> Self {
        Self::in_order(pts, (0..pts.len() as u32).collect())
    }

    /// The points sorted along x (ties by index).
    pub(crate) fn sorted_by_x(pts: &[nalgebra::Point3<f32>]) -> Self {
        Self::in_order(pts, x_order(pts))
    }

    /// The points in the order `ids` gives (each point's id its index in `pts`).
    pub(crate) fn in_order(pts: &[nalgebra::Point3<f32>], mut ids: Vec<u32>) -> Self {
        let padded = pts.len().div_ceil(16) * 16;
        let c = std::array::from_fn(|a| {
            let mut c: Vec<f32> = ids.iter().map(|&i| pts[i as usize][a]).collect();
            c.resize(padded, f32::INFINITY);
            c
        });
        ids.resize(padded, u32::MAX);
        Self { c, ids, len: pts.len() }
    }

    /// Lanes `[j, j + W)` of each coordinate, as arrays (`j` a multiple of `W`, `W` dividing 16).
    #[inline(always)]
    pub(crate) fn block<const W: usize>(&self, j: usize) -> [&[f32; W]; 3] {
        std::array::from_fn(|a| self.c[a][j..j + W].try_into().expect("padded to whole blocks"))
    }

    /// Length including the padding.
    pub(crate) fn padded_len(&self) -> usize {
        self.c[0].len()
    }
}
