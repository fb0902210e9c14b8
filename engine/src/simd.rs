//! The sphere screen of [`crate::object::test_packed_spheres`] on the widest vectors
//! the CPU has, picked when it runs: sixteen spheres at a time with AVX-512, four with
//! the x86-64 baseline (SSE2; also with `ACCELSCOPE_SCREEN=baseline`). Every lane
//! performs [`crate::object::intersect_sphere`]'s operations in its order, with no fused
//! multiply-add, so each width gives the same bits as the scalar test.

use crate::object::SphereScreen;
use glam::{Vec3, Vec4};

/// The most spheres [`screen_run`] screens at once: one bit each in a `u64`.
pub const SCREEN_RUN: usize = 64;

/// The environment variable that, set to `baseline`, keeps [`screen_run`] on the
/// four-wide path on any CPU: for comparing the two widths in one build.
pub const SCREEN_ENV: &str = "ACCELSCOPE_SCREEN";

/// Whether [`screen_run`] runs sixteen wide: the CPU has AVX-512F and [`SCREEN_ENV`]
/// is not `baseline`. Decided once per process.
#[inline]
fn wide() -> bool {
    static WIDE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *WIDE.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        let cpu = std::arch::is_x86_feature_detected!("avx512f");
        #[cfg(not(target_arch = "x86_64"))]
        let cpu = false;
        cpu && std::env::var_os(SCREEN_ENV).is_none_or(|v| v != "baseline")
    })
}

/// The vector width [`screen_run`] uses in this process, in spheres.
pub fn screen_width() -> usize {
    if wide() {
        16
    } else {
        4
    }
}

/// Bit `k` is set when sphere `k` of `s` (centre in xyz, radius in w; at most
/// [`SCREEN_RUN`]) has a discriminant that is not negative for the ray from `o` along
/// `d`: exactly the spheres [`crate::object::intersect_sphere`] could hit.
#[inline]
pub fn screen_run(o: Vec3, d: Vec3, s: &[Vec4]) -> u64 {
    debug_assert!(s.len() <= SCREEN_RUN);
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: `wide` holds only where the CPU has AVX-512F.
        return unsafe { avx512::screen_run(o, d, s) };
    }
    screen_run_baseline(o, d, s)
}

/// The instruction set [`screen_run`] uses in this process: `"avx512f"`, else glam's
/// four-wide vectors on the target's baseline (`"sse2"`, `"neon"` or `"scalar"`).
pub fn screen_isa() -> &'static str {
    if screen_width() == 16 {
        "avx512f"
    } else if cfg!(target_arch = "x86_64") {
        "sse2"
    } else if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        "scalar"
    }
}

/// [`screen_run`] four spheres at a time, on any CPU.
#[inline]
pub fn screen_run_baseline(o: Vec3, d: Vec3, s: &[Vec4]) -> u64 {
    let screen = SphereScreen::from_parts(o, d);
    let mut pass = 0u64;
    let mut four = s.chunks_exact(4);
    // A running shift rather than one made from the chunk's index: 2% faster.
    let mut shift = 0;
    for c in &mut four {
        let c: &[Vec4; 4] = c.try_into().expect("chunks of four");
        pass |= u64::from(screen.mask(c)) << shift;
        shift += 4;
    }
    if let [first, rest @ ..] = four.remainder() {
        let last = rest.last().unwrap_or(first);
        let c = [*first, *rest.first().unwrap_or(last), *last, *last];
        let valid = (1u32 << (rest.len() + 1)) - 1;
        pass |= u64::from(screen.mask(&c) & valid) << shift;
    }
    pass
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use glam::{Vec3, Vec4};
    use std::arch::x86_64::*;

    /// [`super::screen_run`] sixteen spheres at a time.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(crate) unsafe fn screen_run(o: Vec3, d: Vec3, s: &[Vec4]) -> u64 {
        let (ox, oy, oz) = (
            _mm512_set1_ps(o.x),
            _mm512_set1_ps(o.y),
            _mm512_set1_ps(o.z),
        );
        let (dx, dy, dz) = (
            _mm512_set1_ps(d.x),
            _mm512_set1_ps(d.y),
            _mm512_set1_ps(d.z),
        );
        // Spheres k..k+8 of two registers of four: x then y, and z then r.
        let xy = _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 1, 5, 9, 13, 17, 21, 25, 29);
        let zr = _mm512_setr_epi32(2, 6, 10, 14, 18, 22, 26, 30, 3, 7, 11, 15, 19, 23, 27, 31);
        let sign = _mm512_set1_epi32(i32::MIN);
        let zero = _mm512_setzero_ps();
        let n = s.len().min(super::SCREEN_RUN);
        let p = s.as_ptr().cast::<f32>();
        let mut pass = 0u64;
        let mut k = 0;
        while k < n {
            let m = (n - k).min(16);
            let load = |j: usize| {
                let count = m.saturating_sub(4 * j).min(4);
                let mask = ((1u32 << (4 * count)) - 1) as u16;
                // SAFETY: the mask enables only the floats of spheres k + 4j + i for
                // i < count, all within `s`; masked-off lanes are neither read nor
                // faulted on.
                unsafe { _mm512_maskz_loadu_ps(mask, p.add(4 * (k + 4 * j))) }
            };
            let (a, b, c, e) = (load(0), load(1), load(2), load(3));
            let p0 = _mm512_permutex2var_ps(a, xy, b);
            let p1 = _mm512_permutex2var_ps(a, zr, b);
            let q0 = _mm512_permutex2var_ps(c, xy, e);
            let q1 = _mm512_permutex2var_ps(c, zr, e);
            let cx = _mm512_shuffle_f32x4::<0b01_00_01_00>(p0, q0);
            let cy = _mm512_shuffle_f32x4::<0b11_10_11_10>(p0, q0);
            let cz = _mm512_shuffle_f32x4::<0b01_00_01_00>(p1, q1);
            let cr = _mm512_shuffle_f32x4::<0b11_10_11_10>(p1, q1);
            let (fx, fy, fz) = (
                _mm512_sub_ps(ox, cx),
                _mm512_sub_ps(oy, cy),
                _mm512_sub_ps(oz, cz),
            );
            let dot = _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(fx, dx), _mm512_mul_ps(fy, dy)),
                _mm512_mul_ps(fz, dz),
            );
            // The negation flips the sign bit, as the scalar `-` does.
            let b = _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(dot), sign));
            let lx = _mm512_add_ps(fx, _mm512_mul_ps(dx, b));
            let ly = _mm512_add_ps(fy, _mm512_mul_ps(dy, b));
            let lz = _mm512_add_ps(fz, _mm512_mul_ps(dz, b));
            let l2 = _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(lx, lx), _mm512_mul_ps(ly, ly)),
                _mm512_mul_ps(lz, lz),
            );
            let disc = _mm512_sub_ps(_mm512_mul_ps(cr, cr), l2);
            let hit = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(disc, zero);
            let valid = ((1u32 << m) - 1) as u16;
            pass |= u64::from(hit & valid) << k;
            k += 16;
        }
        pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Pcg32;

    /// The scalar discriminant test of [`crate::object::intersect_sphere`], sphere by
    /// sphere.
    fn scalar(o: Vec3, d: Vec3, s: &[Vec4]) -> u64 {
        s.iter().enumerate().fold(0, |m, (k, c)| {
            let f = o - c.truncate();
            let b = -f.dot(d);
            let disc = c.w * c.w - (f + d * b).length_squared();
            m | u64::from(disc >= 0.0) << k
        })
    }

    /// Every width gives the scalar test's bits for every run length from 0 to 64,
    /// with tangent, NaN, infinite and zero-radius spheres among random ones.
    #[test]
    fn every_width_screens_as_the_scalar_test_does() {
        let mut rng = Pcg32::new(17, 4);
        let (lo, hi) = (Vec3::splat(-5.0), Vec3::splat(5.0));
        let mut passed = 0;
        #[cfg(target_arch = "x86_64")]
        let avx512 = std::arch::is_x86_feature_detected!("avx512f");
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        for len in 0..=SCREEN_RUN {
            for _ in 0..200 {
                let o = rng.in_box(lo, hi);
                let d = rng.on_sphere();
                let s: Vec<Vec4> = (0..len)
                    .map(|k| match k % 13 {
                        // Tangent: the centre one radius off the line.
                        3 => {
                            let side = d.any_orthonormal_vector();
                            (o + d * 4.0 + side).extend(1.0)
                        }
                        5 => Vec4::NAN,
                        7 => Vec4::new(f32::INFINITY, 0.0, 0.0, 1.0),
                        11 => rng.in_box(lo, hi).extend(0.0),
                        _ => rng.in_box(lo, hi).extend(rng.next_f64() as f32 * 3.0),
                    })
                    .collect();
                let want = scalar(o, d, &s);
                assert_eq!(
                    screen_run_baseline(o, d, &s),
                    want,
                    "baseline, {len} spheres"
                );
                assert_eq!(
                    screen_run(o, d, &s),
                    want,
                    "{} wide, {len} spheres",
                    screen_width()
                );
                #[cfg(target_arch = "x86_64")]
                if avx512 {
                    // SAFETY: the CPU has AVX-512F, checked above.
                    let wide = unsafe { avx512::screen_run(o, d, &s) };
                    assert_eq!(wide, want, "AVX-512, {len} spheres");
                }
                passed += want.count_ones();
            }
        }
        assert!(passed > 30_000, "only {passed} spheres passed");
        if !avx512 {
            eprintln!("this CPU has no AVX-512: only the four-wide screen was compared");
        }
    }
}
