//! Rays and robust spawning of secondary rays off surfaces.

use glam::Vec3;

/// A ray o + t d, d unit length, t in metres.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3) -> Ray {
        Ray { o, d }
    }

    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Moves a surface point off the surface to the side of `w`, far enough to clear the
/// rounding error `p_err` (per axis, metres) of the point (after pbrt-v4's OffsetRayOrigin),
/// and one more ulp outward on each axis.
#[inline]
pub fn offset_origin(p: Vec3, p_err: Vec3, ng: Vec3, w: Vec3) -> Vec3 {
    let d = ng.abs().dot(p_err);
    let mut offset = ng * d;
    if w.dot(ng) < 0.0 {
        offset = -offset;
    }
    let po = p + offset;
    Vec3::new(
        ulp_towards(po.x, offset.x),
        ulp_towards(po.y, offset.y),
        ulp_towards(po.z, offset.z),
    )
}

/// `x.next_up()` where `dir > 0`, `x.next_down()` where `dir < 0`, else `x`, bit for bit
/// (NaN, infinities and both zeros included), without the branches: which of the three
/// applies is a coin toss per axis, and the mispredictions cost more than the arithmetic.
#[inline(always)]
fn ulp_towards(x: f32, dir: f32) -> f32 {
    const ABS: u32 = 0x7fff_ffff;
    const INF: u32 = 0x7f80_0000;
    let bits = x.to_bits();
    let abs = bits & ABS;
    let down = u32::from(dir < 0.0);
    // Away from zero (bits + 1) when x has the sign of the step, towards it (bits - 1)
    // otherwise; from a zero, the smallest subnormal of the step's sign.
    let away = (bits >> 31) == down;
    let stepped = if abs == 0 {
        (down << 31) | 1
    } else if away {
        bits.wrapping_add(u32::from(abs < INF))
    } else {
        bits.wrapping_sub(u32::from(abs <= INF))
    };
    // Neither a zero nor a NaN step moves x.
    let moves = dir.abs() > 0.0;
    f32::from_bits(if moves { stepped } else { bits })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(x: f32, dir: f32) -> f32 {
        if dir > 0.0 {
            x.next_up()
        } else if dir < 0.0 {
            x.next_down()
        } else {
            x
        }
    }

    #[test]
    fn ulp_towards_is_next_up_and_next_down_bit_for_bit() {
        let special = [
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            f32::from_bits(1),
            f32::from_bits(0x8000_0001),
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            1.0,
            -1.0,
            3.5e-20,
            -7.25e12,
        ];
        let dirs = [1.0, -1.0, 0.0, -0.0, 1e-30, -1e-30, f32::NAN, f32::INFINITY];
        // Random bit patterns: every exponent, subnormals and NaNs among them.
        let mut rng = crate::math::rng::SampleRng::new(7, 8, 9);
        let mut xs: Vec<f32> = special.to_vec();
        for _ in 0..100_000 {
            xs.push(f32::from_bits((rng.f64() * 4_294_967_296.0) as u32));
        }
        for &x in &xs {
            for &d in &dirs {
                let (a, b) = (ulp_towards(x, d), reference(x, d));
                assert!(
                    a.to_bits() == b.to_bits(),
                    "x {x:e} ({:#x}) dir {d}: {a:e} against {b:e}",
                    x.to_bits()
                );
            }
        }
    }
}
