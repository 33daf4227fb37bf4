//! Path guiding: a density of continuation directions learnt, before the render, from
//! where light came from at each place of the scene (`guiding`).
//!
//! Why: after the light-aimed techniques, the noise of a scene like the showcase is its
//! ordinary interreflections (the terrain lit by the spot's pool, the ball, fog lit by lit
//! surfaces): no single pole to aim at, but at every place a few directions bring most of
//! the light. Learning them is the idea of practical path guiding (Mueller, Gross and
//! Novak 2017), here in its simplest form:
//!
//! - Training: before the render, every pixel takes `training_spp` samples of a separate
//!   random stream (the same for every shard and thread count), and each continuation
//!   records where it left from, its direction, the density it was drawn with, and the
//!   radiance the path then gathered divided by the throughput after the continuation's
//!   weight: an unbiased estimate of the radiance arriving along the direction.
//! - The guide: a k-d tree over the records' vertices, split at the median of the longest
//!   axis until a cell holds at most [`RECORDS_PER_CELL`] (so cells are small where paths
//!   go often), and in each cell with at least [`MIN_RECORDS`] records a histogram over
//!   [`BINS`] equal-area bins of the sphere (the equal-area octahedral map of Clarberg
//!   2008), each bin weighted by the sum of (luminance / density) of its records, mixed
//!   with a uniform floor of [`UNIFORM_FLOOR`].
//! - Sampling: at a surface, the cell's distribution times the cosine about the normal
//!   at each bin's centre, plus a floor, renormalised (in a medium the cell's own): a bin
//!   by that, a point uniform in the bin's square, mapped to
//!   the sphere. The density is the bin's probability times BINS / (4 pi), uniform in
//!   solid angle within the bin (the map preserves area).
//!
//! The guide is one more technique of the one-sample mixture (integrator::path): the
//! estimator stays unbiased whatever the guide learnt, a poor guide only costs variance.
//! The training's records are gathered per image row and merged in row order, so the guide
//! and the image are the same bits on any number of threads.

use std::f32::consts::PI;

use glam::Vec3;

/// Directional bins per side of the equal-area square.
pub const RES: usize = 8;
/// Directional bins per cell.
pub const BINS: usize = RES * RES;
/// The fewest records that make a cell's histogram (fewer: no guide there).
pub const MIN_RECORDS: usize = 32;
/// The share of each cell's distribution spread uniformly over the sphere.
pub const UNIFORM_FLOOR: f32 = 0.1;
/// The most records in a cell.
pub const RECORDS_PER_CELL: usize = 1000;

/// One training continuation.
#[derive(Clone, Copy, Debug)]
pub struct Record {
    /// The vertex the continuation left from.
    pub x: Vec3,
    /// Its unit direction.
    pub w: Vec3,
    /// The estimate of the radiance arriving along w, divided by the density w was drawn
    /// with (luminance: the mean of the channels).
    pub value: f32,
}

/// The learnt directions: a k-d tree over the training's vertices whose leaves (cells)
/// hold at most [`RECORDS_PER_CELL`] records each (finer where paths go often), each leaf
/// with a distribution over the bins.
#[derive(Clone, Debug)]
pub struct Guide {
    nodes: Vec<Node>,
    /// Per cell: the cumulative distribution over the bins (the last entry 1), or none.
    cdfs: Vec<Option<Box<[f32; BINS]>>>,
}

/// A node of the tree: a split (points with x[axis] < at go to `left`, the others to
/// `right`) or a cell.
#[derive(Clone, Copy, Debug)]
enum Node {
    Split {
        axis: u8,
        at: f32,
        left: u32,
        right: u32,
    },
    Cell(u32),
}

/// The deepest a cell may lie (2^24 cells: never reached by a training's records).
const MAX_DEPTH: u32 = 24;

impl Guide {
    /// The guide the records make (None when no cell has enough of them).
    pub fn build(records: &[Record]) -> Option<Guide> {
        let mut rs: Vec<Record> = records
            .iter()
            .copied()
            .filter(|r| r.value.is_finite() && r.value >= 0.0 && r.x.is_finite())
            .collect();
        if rs.len() < MIN_RECORDS {
            return None;
        }
        let mut g = Guide {
            nodes: Vec::new(),
            cdfs: Vec::new(),
        };
        g.split(&mut rs, 0);
        g.cdfs.iter().any(Option::is_some).then_some(g)
    }

    /// Builds the subtree of `rs` and returns its node's index: the median of the longest
    /// axis of the records' box splits them until a cell holds at most RECORDS_PER_CELL.
    fn split(&mut self, rs: &mut [Record], depth: u32) -> u32 {
        let index = self.nodes.len() as u32;
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for r in rs.iter() {
            lo = lo.min(r.x);
            hi = hi.max(r.x);
        }
        let extent = hi - lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let m = rs.len() / 2;
        if rs.len() <= RECORDS_PER_CELL || depth >= MAX_DEPTH || !(extent[axis] > 0.0) {
            self.nodes.push(Node::Cell(self.cdfs.len() as u32));
            self.cdfs.push(distribution(rs));
            return index;
        }
        rs.select_nth_unstable_by(m, |a, b| a.x[axis].total_cmp(&b.x[axis]));
        let at = rs[m].x[axis];
        self.nodes.push(Node::Cell(0));
        let (left, right) = rs.split_at_mut(m);
        let l = self.split(left, depth + 1);
        let r = self.split(right, depth + 1);
        self.nodes[index as usize] = Node::Split {
            axis: axis as u8,
            at,
            left: l,
            right: r,
        };
        index
    }

    /// The cell of point x.
    #[inline]
    fn cell(&self, x: Vec3) -> usize {
        let mut n = 0usize;
        loop {
            match self.nodes[n] {
                Node::Cell(c) => return c as usize,
                Node::Split {
                    axis,
                    at,
                    left,
                    right,
                } => n = if x[axis as usize] < at { left } else { right } as usize,
            }
        }
    }

    /// The distribution of the cell of x, if that cell learnt one.
    #[inline]
    pub fn at(&self, x: Vec3) -> Option<&[f32; BINS]> {
        self.cdfs[self.cell(x)].as_deref()
    }
}

/// A cell's distribution over the bins from its records: each bin weighted by the mean of
/// value over the cell's records (each record estimates L / p, so a bin's sum over n
/// records estimates n times the integral of L over the bin), mixed with the uniform
/// floor; None with fewer than MIN_RECORDS records or nothing gathered.
fn distribution(rs: &[Record]) -> Option<Box<[f32; BINS]>> {
    if rs.len() < MIN_RECORDS {
        return None;
    }
    let mut sums = [0.0f64; BINS];
    for r in rs {
        sums[bin_of(r.w)] += f64::from(r.value);
    }
    let total: f64 = sums.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return None;
    }
    let mut cdf = [0.0f32; BINS];
    let mut acc = 0.0f64;
    for (c, w) in cdf.iter_mut().zip(&sums) {
        acc += f64::from(1.0 - UNIFORM_FLOOR) * w / total + f64::from(UNIFORM_FLOOR) / BINS as f64;
        *c = acc as f32;
    }
    cdf[BINS - 1] = 1.0;
    Some(Box::new(cdf))
}

/// The unit direction at the centre of each bin.
fn centres() -> &'static [Vec3; BINS] {
    static CENTRES: std::sync::OnceLock<[Vec3; BINS]> = std::sync::OnceLock::new();
    CENTRES.get_or_init(|| {
        std::array::from_fn(|b| {
            let (i, j) = (b % RES, b / RES);
            square_to_sphere([(i as f32 + 0.5) / RES as f32, (j as f32 + 0.5) / RES as f32])
        })
    })
}

/// A cell's distribution times a weight per bin, the weight of the bin's centre direction
/// (the cosine about a surface's normal): the
/// piecewise-constant product, as a cumulative distribution in `out`. False (and `out`
/// unusable) when the product vanishes.
#[inline]
pub fn product(cdf: &[f32; BINS], weight: impl Fn(Vec3) -> f32, out: &mut [f32; BINS]) -> bool {
    let mut acc = 0.0f32;
    for (b, (o, c)) in out.iter_mut().zip(centres()).enumerate() {
        acc += bin_probability(cdf, b) * weight(*c).max(0.0);
        *o = acc;
    }
    if !(acc > 0.0 && acc.is_finite()) {
        return false;
    }
    for o in out.iter_mut() {
        *o /= acc;
    }
    out[BINS - 1] = 1.0;
    true
}

/// The probability of bin b in a cumulative distribution.
#[inline]
fn bin_probability(cdf: &[f32; BINS], b: usize) -> f32 {
    if b == 0 { cdf[0] } else { cdf[b] - cdf[b - 1] }
}

/// A unit direction from a cell's distribution: `u_bin` picks the bin, (u1, u2) the point
/// in it.
#[inline]
pub fn sample(cdf: &[f32; BINS], u_bin: f32, u1: f32, u2: f32) -> Vec3 {
    let b = cdf.partition_point(|&c| c <= u_bin).min(BINS - 1);
    let (i, j) = (b % RES, b / RES);
    let p = [(i as f32 + u1) / RES as f32, (j as f32 + u2) / RES as f32];
    square_to_sphere(p)
}

/// The density per steradian of [`sample`] at the unit direction w.
#[inline]
pub fn pdf(cdf: &[f32; BINS], w: Vec3) -> f32 {
    bin_probability(cdf, bin_of(w)) * BINS as f32 / (4.0 * PI)
}

/// The bin of a unit direction.
#[inline]
pub fn bin_of(w: Vec3) -> usize {
    let p = sphere_to_square(w);
    let i = ((p[0] * RES as f32) as usize).min(RES - 1);
    let j = ((p[1] * RES as f32) as usize).min(RES - 1);
    j * RES + i
}

/// The equal-area octahedral map (Clarberg 2008) from the unit square to the sphere.
pub fn square_to_sphere(p: [f32; 2]) -> Vec3 {
    let u = 2.0 * p[0] - 1.0;
    let v = 2.0 * p[1] - 1.0;
    let (up, vp) = (u.abs(), v.abs());
    let signed_distance = 1.0 - (up + vp);
    let d = signed_distance.abs();
    let r = 1.0 - d;
    let phi = if r == 0.0 { 1.0 } else { (vp - up) / r + 1.0 } * (PI / 4.0);
    let z = (1.0 - r * r).copysign(signed_distance);
    let cos_phi = phi.cos().copysign(u);
    let sin_phi = phi.sin().copysign(v);
    let s = r * (2.0 - r * r).max(0.0).sqrt();
    Vec3::new(cos_phi * s, sin_phi * s, z).normalize()
}

/// The inverse of [`square_to_sphere`].
pub fn sphere_to_square(d: Vec3) -> [f32; 2] {
    let (x, y, z) = (d.x.abs(), d.y.abs(), d.z.abs());
    let r = (1.0 - z).max(0.0).sqrt();
    let a = x.max(y);
    let b = if a == 0.0 { 0.0 } else { x.min(y) / a };
    let mut phi = b.atan() * (2.0 / PI);
    if x < y {
        phi = 1.0 - phi;
    }
    let mut v = phi * r;
    let mut u = r - v;
    if d.z < 0.0 {
        std::mem::swap(&mut u, &mut v);
        u = 1.0 - u;
        v = 1.0 - v;
    }
    let u = u.copysign(d.x);
    let v = v.copysign(d.y);
    [(u + 1.0) * 0.5, (v + 1.0) * 0.5]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rng::SampleRng;

    fn uniform_sphere(r: &mut SampleRng) -> Vec3 {
        let z = 1.0 - 2.0 * r.f32();
        let phi = 2.0 * PI * r.f32();
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    #[test]
    fn the_map_round_trips_and_is_unit() {
        let mut r = SampleRng::new(1, 2, 3);
        for _ in 0..100_000 {
            let p = [r.f32(), r.f32()];
            let w = square_to_sphere(p);
            assert!((w.length() - 1.0).abs() < 1e-5);
            let q = sphere_to_square(w);
            assert!(
                (q[0] - p[0]).abs() < 1e-4 && (q[1] - p[1]).abs() < 1e-4,
                "{p:?} {q:?}"
            );
        }
    }

    /// Equal area: directions uniform on the sphere fall uniformly into the bins
    /// (chi-square, 63 degrees of freedom: the 1e-4 tail is at about 111).
    #[test]
    fn the_bins_have_equal_solid_angles() {
        let mut r = SampleRng::new(4, 5, 6);
        let n = 640_000;
        let mut counts = [0u64; BINS];
        for _ in 0..n {
            counts[bin_of(uniform_sphere(&mut r))] += 1;
        }
        let e = n as f64 / BINS as f64;
        let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
        assert!(chi2 < 111.0, "chi2 {chi2}");
    }

    /// The product with a cosine: its bins' probabilities are the cell's times the weight
    /// at their centres, renormalised, and its density integrates to 1.
    #[test]
    fn the_product_with_a_cosine_reweights_the_bins_and_stays_normalised() {
        let mut cdf = [0.0f32; BINS];
        for (b, c) in cdf.iter_mut().enumerate() {
            *c = (b + 1) as f32 / BINS as f32;
        }
        let n = Vec3::new(0.3, 0.9, -0.2).normalize();
        let weight = |w: Vec3| w.dot(n).max(0.0) + 0.05;
        let mut out = [0.0f32; BINS];
        assert!(product(&cdf, weight, &mut out));
        let total: f32 = centres().iter().map(|&c| weight(c)).sum();
        for (b, &c) in centres().iter().enumerate() {
            let expect = weight(c) / total;
            assert!((bin_probability(&out, b) - expect).abs() < 1e-5, "bin {b}");
        }
        let mut r = SampleRng::new(2, 4, 6);
        let m = 200_000;
        let mean: f64 = (0..m)
            .map(|_| f64::from(pdf(&out, uniform_sphere(&mut r))) * 4.0 * std::f64::consts::PI)
            .sum::<f64>()
            / m as f64;
        assert!((mean - 1.0).abs() < 0.02, "{mean}");
        assert!(!product(&cdf, |_| 0.0, &mut out));
    }

    /// A learnt distribution: its density integrates to 1 over the sphere (Monte Carlo with
    /// uniform directions, z-score) and its sampler follows it (chi-square over the bins).
    #[test]
    fn a_cells_density_integrates_to_one_and_its_sampler_follows_it() {
        // Records concentrated around +y and a weaker lobe towards -x.
        let mut r = SampleRng::new(7, 8, 9);
        let mut records = Vec::new();
        for _ in 0..4000 {
            let w = uniform_sphere(&mut r);
            let value = 10.0 * w.y.max(0.0).powi(8) + 0.3 * (-w.x).max(0.0);
            records.push(Record {
                x: Vec3::new(r.f32(), r.f32(), r.f32()),
                w,
                value,
            });
        }
        let g = Guide::build(&records).expect("enough records");
        let cdf = g.at(Vec3::splat(0.5)).expect("a trained cell");
        let n = 400_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let p = f64::from(pdf(cdf, uniform_sphere(&mut r))) * 4.0 * std::f64::consts::PI;
            sum += p;
            sum2 += p * p;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        assert!(((mean - 1.0) / se).abs() < 4.0, "integral {mean} +- {se}");
        let mut counts = [0u64; BINS];
        for _ in 0..n {
            let w = sample(cdf, r.f32(), r.f32(), r.f32());
            assert!((w.length() - 1.0).abs() < 1e-5);
            counts[bin_of(w)] += 1;
        }
        let chi2: f64 = (0..BINS)
            .map(|b| {
                let e = n as f64 * f64::from(bin_probability(cdf, b));
                (counts[b] as f64 - e).powi(2) / e
            })
            .sum();
        assert!(chi2 < 111.0, "chi2 {chi2}");
        // The lobe was learnt: the bin of +y is far likelier than the bin of -y.
        let (up, down) = (bin_of(Vec3::Y), bin_of(-Vec3::Y));
        assert!(bin_probability(cdf, up) > 5.0 * bin_probability(cdf, down));
    }
}
