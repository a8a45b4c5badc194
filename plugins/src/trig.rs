//! sin and cos together, written so that a batch of them vectorizes.
//!
//! libm's `sin_cos` is an opaque call per value: a batch of trajectories
//! integrated in lockstep (see [`crate::pip::reversal_velocities_batch_generic`])
//! would still evaluate its surface one lane at a time. This is the classic
//! construction in branch-free, plain-arithmetic form (no FMA, no lookup
//! tables), so LLVM turns the lane loops into packed SSE2/AVX code:
//!
//! - range reduction x = k·π/2 + r, |r| ≲ π/4, with k from the
//!   round-to-nearest "magic number" trick and π/2 split Cody-Waite style in
//!   four parts (musl's `pio2_1`, `pio2_2`, `pio2_3`, `pio2_3t`: the first
//!   three have 33 significant bits, so k·part is exact for |k| < 2²⁰ and the
//!   cancelling subtractions are exact by Sterbenz' lemma);
//! - the minimax polynomials of musl/FreeBSD's `__sin` and `__cos` kernels
//!   (< 1 ulp on |r| ≤ π/4);
//! - quadrant selection with integer bit operations.
//!
//! Arguments with |x| > [`REDUCTION_LIMIT`] or non-finite fall back to libm.
//! Against libm the results differ by at most 2 ulp (the test below sweeps
//! 1e-300 … 1e6 and the neighbourhoods of multiples of π/2). The scalar
//! [`sin_cos`] and each lane of [`sin_cos_batch`] compute exactly the same
//! operations, so they agree bit for bit. One difference from libm that the
//! ulp count does not see: sin(−0) is +0 here.

/// Largest |x| reduced here (|k| = |x|·2/π stays below 2²⁰); beyond, libm.
pub const REDUCTION_LIMIT: f64 = 1.0e6;

// musl's constants, by bit pattern (decimal in the comments).
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
const MAGIC: f64 = 6_755_399_441_055_744.0;
const PIO2_1: f64 = f64::from_bits(0x3FF921FB_54400000); // 1.57079632673412561417e+00
const PIO2_2: f64 = f64::from_bits(0x3DD0B461_1A600000); // 6.07710050630396597660e-11
const PIO2_3: f64 = f64::from_bits(0x3BA3198A_2E000000); // 2.02226624871116645580e-21
const PIO2_3T: f64 = f64::from_bits(0x397B839A_252049C1); // 8.47842766036889956997e-32

const S1: f64 = f64::from_bits(0xBFC55555_55555549); // -1.66666666666666324348e-01
const S2: f64 = f64::from_bits(0x3F811111_1110F8A6); // 8.33333333332248946124e-03
const S3: f64 = f64::from_bits(0xBF2A01A0_19C161D5); // -1.98412698298579493134e-04
const S4: f64 = f64::from_bits(0x3EC71DE3_57B1FE7D); // 2.75573137070700676789e-06
const S5: f64 = f64::from_bits(0xBE5AE5E6_8A2B9CEB); // -2.50507602534068634195e-08
const S6: f64 = f64::from_bits(0x3DE5D93A_5ACFD57C); // 1.58969099521155010221e-10

const C1: f64 = f64::from_bits(0x3FA55555_5555554C); // 4.16666666666666019037e-02
const C2: f64 = f64::from_bits(0xBF56C16C_16C15177); // -1.38888888888741095749e-03
const C3: f64 = f64::from_bits(0x3EFA01A0_19CB1590); // 2.48015872894767294178e-05
const C4: f64 = f64::from_bits(0xBE927E4F_809C52AD); // -2.75573143513906633035e-07
const C5: f64 = f64::from_bits(0x3E21EE9E_BDB4B1C4); // 2.08757232129817482790e-09
const C6: f64 = f64::from_bits(0xBDA8FAE9_BE8838D4); // -1.13596475577881948265e-11

/// The kernel on one value already known to be in range: (sin x, cos x).
#[inline(always)]
fn kernel(x: f64) -> (f64, f64) {
    let t = x * FRAC_2_PI + MAGIC;
    let k = t - MAGIC;
    let quadrant = t.to_bits();
    let r = (((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3) - k * PIO2_3T;
    let z = r * r;
    let w = z * z;
    // __sin(r, 0, 0)
    let p = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let sn = r + z * r * (S1 + z * p);
    // __cos(r, 0)
    let q = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let one_minus = 1.0 - hz;
    let cs = one_minus + (((1.0 - one_minus) - hz) + z * q);
    // sin x = [s, c, −s, −c][k mod 4], cos x = [c, −s, −c, s][k mod 4].
    let swap = 0u64.wrapping_sub(quadrant & 1);
    let (sb, cb) = (sn.to_bits(), cs.to_bits());
    let s_sel = (sb & !swap) | (cb & swap);
    let c_sel = (cb & !swap) | (sb & swap);
    let s_sign = (quadrant & 2) << 62;
    let c_sign = (quadrant.wrapping_add(1) & 2) << 62;
    (f64::from_bits(s_sel ^ s_sign), f64::from_bits(c_sel ^ c_sign))
}

#[inline(always)]
fn in_range(x: f64) -> bool {
    x.abs() <= REDUCTION_LIMIT
}

/// (sin x, cos x), within 2 ulp of libm.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if in_range(x) { kernel(x) } else { x.sin_cos() }
}

/// [`sin_cos`] of every lane; vectorizes when all lanes are in range.
#[inline(always)]
pub fn sin_cos_batch<const N: usize>(x: &[f64; N]) -> ([f64; N], [f64; N]) {
    let mut s = [0.0; N];
    let mut c = [0.0; N];
    // Non-short-circuiting so that the test vectorizes too.
    if x.iter().fold(true, |ok, &v| ok & in_range(v)) {
        for i in 0..N {
            (s[i], c[i]) = kernel(x[i]);
        }
    } else {
        for i in 0..N {
            (s[i], c[i]) = sin_cos(x[i]);
        }
    }
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Distance in units in the last place, through the ordered integer
    /// representation of the doubles (so it works across zero).
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |v: f64| {
            let i = v.to_bits() as i64;
            if i < 0 { i64::MIN - i } else { i }
        };
        key(a).abs_diff(key(b))
    }

    /// A tiny xorshift generator, so the sweep needs no dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn check(x: f64, worst: &mut u64) {
        let (s, c) = sin_cos(x);
        let e = ulps(s, x.sin()).max(ulps(c, x.cos()));
        assert!(e <= 2, "x = {x:e}: sin {s:e} vs {:e}, cos {c:e} vs {:e}", x.sin(), x.cos());
        *worst = (*worst).max(e);
    }

    /// ≤ 2 ulp against libm for |x| from 1e-300 to 1e6 (log-uniform), on both
    /// signs, and within a few ulp of the multiples of π/2 up to 1e6, where
    /// the reduction cancels.
    #[test]
    fn within_two_ulp_of_libm() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut worst = 0;
        for _ in 0..2_000_000 {
            let mag = 10f64.powf(-300.0 + 306.0 * rng.next());
            let x = if rng.next() < 0.5 { -mag } else { mag };
            check(x.clamp(-REDUCTION_LIMIT, REDUCTION_LIMIT), &mut worst);
        }
        for _ in 0..2_000_000 {
            check((rng.next() - 0.5) * 40.0, &mut worst);
        }
        for k in (-636_000i64..636_000).step_by(7) {
            let m = k as f64 * FRAC_PI_2;
            let mut x = m;
            for _ in 0..4 {
                check(x, &mut worst);
                x = x.next_up();
            }
            x = m;
            for _ in 0..4 {
                x = x.next_down();
                check(x, &mut worst);
            }
        }
        for x in [0.0, -0.0, f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 5e-324, REDUCTION_LIMIT] {
            check(x, &mut worst);
        }
        eprintln!("worst difference from libm: {worst} ulp");
    }

    #[test]
    fn out_of_range_and_non_finite_fall_back_to_libm() {
        for x in [1.0e6 + 0.5, -3.0e7, 1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            assert!(s.to_bits() == ls.to_bits() || (s.is_nan() && ls.is_nan()), "{x}");
            assert!(c.to_bits() == lc.to_bits() || (c.is_nan() && lc.is_nan()), "{x}");
        }
    }

    /// Each lane of the batch is the scalar function, bit for bit, also when
    /// one lane forces the libm fallback.
    #[test]
    fn batch_lanes_equal_scalar_bitwise() {
        let mut rng = Rng(7);
        for round in 0..10_000 {
            let mut x = [0.0; 4];
            for v in &mut x {
                *v = (rng.next() - 0.5) * 200.0;
            }
            if round % 10 == 0 {
                x[round % 4] = 2.5e6;
            }
            let (s, c) = sin_cos_batch(&x);
            for i in 0..4 {
                let (ss, cc) = sin_cos(x[i]);
                assert_eq!((s[i].to_bits(), c[i].to_bits()), (ss.to_bits(), cc.to_bits()));
            }
        }
    }
}
