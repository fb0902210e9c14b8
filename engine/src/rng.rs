//! A seeded PCG32 generator (O'Neill 2014, `pcg32_random_r`), written out here so that a
//! seed gives the same scene and rays on every machine and with every dependency version.

use glam::Vec3;

/// PCG-XSH-RR 64/32.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MULT: u64 = 6364136223846793005;

    /// A generator for `seed` on stream `stream` (different streams are independent).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = Self {
            state: 0,
            inc: (stream << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`, with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() >> 5) as u64; // 27 bits
        let lo = (self.next_u32() >> 6) as u64; // 26 bits
        ((hi << 26) | lo) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[0, 1)` as f32.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range_f64(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform integer in `[0, n)` (Lemire's method without the rejection step's bias).
    pub fn below(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = self.next_u32() as u64 * n as u64;
            if (m as u32) >= threshold {
                return (m >> 32) as u32;
            }
        }
    }

    /// A point uniform in the box `[lo, hi]`.
    pub fn in_box(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        Vec3::new(
            self.range_f64(lo.x as f64, hi.x as f64) as f32,
            self.range_f64(lo.y as f64, hi.y as f64) as f32,
            self.range_f64(lo.z as f64, hi.z as f64) as f32,
        )
    }

    /// A direction uniform on the unit sphere.
    pub fn on_sphere(&mut self) -> Vec3 {
        let z = self.range_f64(-1.0, 1.0);
        let phi = self.range_f64(0.0, std::f64::consts::TAU);
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, z as f32)
    }

    /// A cosine-weighted direction around the unit normal `n`.
    pub fn cosine_hemisphere(&mut self, n: Vec3) -> Vec3 {
        let u1 = self.next_f64();
        let u2 = self.next_f64();
        let r = u1.sqrt();
        let phi = std::f64::consts::TAU * u2;
        let (x, y) = ((r * phi.cos()) as f32, (r * phi.sin()) as f32);
        let z = (1.0 - u1).max(0.0).sqrt() as f32;
        let (t, b) = n.any_orthonormal_pair();
        (t * x + b * y + n * z).normalize_or(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_reference_pcg32_output() {
        // pcg32-global demo, seed 42 stream 54: the first outputs printed by the
        // reference C implementation (pcg-c-basic, pcg32-demo).
        let mut rng = Pcg32::new(42, 54);
        let got: Vec<u32> = (0..6).map(|_| rng.next_u32()).collect();
        assert_eq!(
            got,
            [0xa15c02b7, 0x7b47f409, 0xba1d3330, 0x83d2f293, 0xbfa4784b, 0xcbed606e]
        );
    }

    #[test]
    fn unit_ranges() {
        let mut rng = Pcg32::new(1, 1);
        for _ in 0..10_000 {
            let x = rng.next_f64();
            assert!((0.0..1.0).contains(&x));
            let d = rng.on_sphere();
            assert!((d.length() - 1.0).abs() < 1e-5);
            assert!(rng.below(7) < 7);
        }
    }
}
