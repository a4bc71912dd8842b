//! Quantised regular grids: the compact, fast look-up form of a learned field.

use crate::geometry::Vec2;
use alloc::vec::Vec;

/// A regular grid of `nx` × `ny` square cells of `cell_m`, its south-west corner at `origin`.
/// Values sit at cell centres; cells are stored row-major from the south-west.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    pub origin: [f64; 2],
    pub cell_m: f64,
    pub nx: u32,
    pub ny: u32,
}

impl GridSpec {
    /// The smallest grid of `cell_m` cells covering `[lo, hi]`.
    pub fn covering(lo: Vec2, hi: Vec2, cell_m: f64) -> GridSpec {
        let nx = libm::ceil(((hi.x - lo.x) / cell_m).max(1.0)) as u32;
        let ny = libm::ceil(((hi.y - lo.y) / cell_m).max(1.0)) as u32;
        GridSpec { origin: [lo.x, lo.y], cell_m, nx, ny }
    }

    pub fn cells(&self) -> usize {
        self.nx as usize * self.ny as usize
    }

    pub fn center(&self, ix: u32, iy: u32) -> [f64; 2] {
        [self.origin[0] + (ix as f64 + 0.5) * self.cell_m, self.origin[1] + (iy as f64 + 0.5) * self.cell_m]
    }

    pub fn contains(&self, p: Vec2) -> bool {
        let (x, y) = ((p.x - self.origin[0]) / self.cell_m, (p.y - self.origin[1]) / self.cell_m);
        x >= 0.0 && y >= 0.0 && x <= self.nx as f64 && y <= self.ny as f64
    }

    /// Whether the numbers describe a usable grid (finite, positive cell, non-empty).
    pub fn is_valid(&self) -> bool {
        self.origin.iter().all(|v| v.is_finite())
            && self.cell_m.is_finite()
            && self.cell_m > 0.0
            && self.nx > 0
            && self.ny > 0
    }

    /// Bilinear weights at `p`, clamped to the grid: the four cell indices and weights.
    #[inline]
    pub fn bilinear(&self, p: Vec2) -> ([usize; 4], [f32; 4]) {
        let inv = 1.0 / self.cell_m;
        self.weights((p.x - self.origin[0]) * inv, (p.y - self.origin[1]) * inv)
    }

    /// Weights at grid coordinates (cells from the origin corner). In f32: grid coordinates
    /// are small numbers, and f32 keeps them to well under a millimetre.
    #[inline]
    fn weights(&self, gx: f64, gy: f64) -> ([usize; 4], [f32; 4]) {
        self.weights_of(Self::axis(gx, self.nx), Self::axis(gy, self.ny))
    }

    /// One axis of [`weights`](Self::weights): the two cells around grid coordinate `g` on
    /// an axis of `n` cells, and the share of the second.
    #[inline]
    fn axis(g: f64, n: u32) -> (u32, u32, f32) {
        let f = (g as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let i0 = f as u32;
        (i0, (i0 + 1).min(n - 1), f - i0 as f32)
    }

    /// One axis (0: x, 1: y) of [`bilinear`](Self::bilinear) at coordinate `v`: its part of
    /// the weights, or `None` when `v` lies off the grid on that axis (a point is inside when
    /// it is inside on both; [`weights_of`](Self::weights_of) joins the two parts).
    #[inline]
    pub fn axis_inside(&self, v: f64, axis: usize) -> Option<(u32, u32, f32)> {
        let inv = 1.0 / self.cell_m;
        let n = if axis == 0 { self.nx } else { self.ny };
        let g = (v - self.origin[axis]) * inv;
        (g >= 0.0 && g <= n as f64).then(|| Self::axis(g, n))
    }

    /// The four cells and weights from the two axes' parts.
    #[inline]
    pub fn weights_of(
        &self,
        (x0, x1, tx): (u32, u32, f32),
        (y0, y1, ty): (u32, u32, f32),
    ) -> ([usize; 4], [f32; 4]) {
        let nx = self.nx as usize;
        let (r0, r1) = (y0 as usize * nx, y1 as usize * nx);
        (
            [r0 + x0 as usize, r0 + x1 as usize, r1 + x0 as usize, r1 + x1 as usize],
            [(1.0 - tx) * (1.0 - ty), tx * (1.0 - ty), (1.0 - tx) * ty, tx * ty],
        )
    }

    /// [`bilinear`](Self::bilinear) at the centres of every cell of `other`, row by row (in
    /// `other`'s cell order), to the same bits: the axes' parts are found once per column
    /// and once per row.
    pub fn bilinear_at_centres(&self, other: &GridSpec, mut f: impl FnMut([usize; 4], [f32; 4])) {
        let inv = 1.0 / self.cell_m;
        let cols: Vec<(u32, u32, f32)> = (0..other.nx)
            .map(|ix| Self::axis((other.center(ix, 0)[0] - self.origin[0]) * inv, self.nx))
            .collect();
        for iy in 0..other.ny {
            let row = Self::axis((other.center(0, iy)[1] - self.origin[1]) * inv, self.ny);
            for &col in &cols {
                let (idx, w) = self.weights_of(col, row);
                f(idx, w);
            }
        }
    }
}

/// A storage type of quantised values.
pub trait Quant: Copy + Default + core::fmt::Debug + PartialEq {
    const LEVELS: u32;
    fn from_level(l: u32) -> Self;
    fn level(self) -> f32;
}

impl Quant for u8 {
    const LEVELS: u32 = u8::MAX as u32;
    fn from_level(l: u32) -> Self {
        l.min(Self::LEVELS) as u8
    }
    #[inline]
    fn level(self) -> f32 {
        self as f32
    }
}

impl Quant for u16 {
    const LEVELS: u32 = u16::MAX as u32;
    fn from_level(l: u32) -> Self {
        l.min(Self::LEVELS) as u16
    }
    #[inline]
    fn level(self) -> f32 {
        self as f32
    }
}

/// Values `offset + step·level` on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantGrid<T: Quant> {
    pub spec: GridSpec,
    pub offset: f32,
    pub step: f32,
    pub data: Vec<T>,
}

impl<T: Quant> QuantGrid<T> {
    /// Quantises `values` (one per cell, row-major) with the given offset and step; values
    /// outside the representable range saturate, non-finite values become the offset.
    pub fn quantise(spec: GridSpec, values: &[f64], offset: f64, step: f64) -> QuantGrid<T> {
        let data = values
            .iter()
            .map(|v| {
                let l = (v - offset) / step;
                let l = if l.is_finite() { libm::round(l).clamp(0.0, T::LEVELS as f64) } else { 0.0 };
                T::from_level(l as u32)
            })
            .collect();
        QuantGrid { spec, offset: offset as f32, step: step as f32, data }
    }

    /// Quantises over the values' own range (`levels` steps between min and max).
    pub fn quantise_range(spec: GridSpec, values: &[f64]) -> QuantGrid<T> {
        let finite = values.iter().copied().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if lo.is_finite() { (lo, hi.max(lo + 1e-6)) } else { (0.0, 1.0) };
        Self::quantise(spec, values, lo, (hi - lo) / T::LEVELS as f64)
    }

    /// Bilinear interpolation at `p` (clamped to the grid's edge cells).
    #[inline]
    pub fn at(&self, p: Vec2) -> f64 {
        let (idx, w) = self.spec.bilinear(p);
        self.at_weights(&idx, &w)
    }

    /// Interpolation with weights from [`GridSpec::bilinear`] of this grid's spec (grids that
    /// share a spec share the weights).
    #[inline]
    pub fn at_weights(&self, idx: &[usize; 4], w: &[f32; 4]) -> f64 {
        let d = &self.data;
        let l = w[0] * d[idx[0]].level()
            + w[1] * d[idx[1]].level()
            + w[2] * d[idx[2]].level()
            + w[3] * d[idx[3]].level();
        (self.offset + self.step * l) as f64
    }

    /// The stored value of cell (ix, iy).
    pub fn cell(&self, ix: u32, iy: u32) -> f64 {
        let i = iy as usize * self.spec.nx as usize + ix as usize;
        (self.offset + self.step * self.data[i].level()) as f64
    }

    pub fn is_consistent(&self) -> bool {
        self.spec.is_valid()
            && self.data.len() == self.spec.cells()
            && self.offset.is_finite()
            && self.step.is_finite()
            && self.step > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_at_centres_is_bilinear_at_each_centre_bit_for_bit() {
        // A coarse grid and finer grids over and beyond it, aligned and not (the Wi-Fi
        // fields' fine cells are interpolated from their coarse planes this way).
        let coarse = GridSpec { origin: [3.3, -7.1], cell_m: 4.0, nx: 6, ny: 5 };
        for fine in [
            GridSpec { origin: [3.3, -7.1], cell_m: 2.0, nx: 12, ny: 10 },
            GridSpec { origin: [-1.7, -9.05], cell_m: 1.3, nx: 23, ny: 19 },
            GridSpec { origin: [10.0, 0.0], cell_m: 0.7, nx: 1, ny: 3 },
        ] {
            let mut got = Vec::new();
            coarse.bilinear_at_centres(&fine, |idx, w| got.push((idx, w.map(f32::to_bits))));
            let want: Vec<_> = (0..fine.cells() as u32)
                .map(|i| {
                    let c = fine.center(i % fine.nx, i / fine.nx);
                    let (idx, w) = coarse.bilinear(Vec2::new(c[0], c[1]));
                    (idx, w.map(f32::to_bits))
                })
                .collect();
            assert_eq!(got, want, "{fine:?}");
        }
    }

    #[test]
    fn bilinear_reproduces_a_plane_and_clamps() {
        let spec = GridSpec { origin: [10.0, 20.0], cell_m: 2.0, nx: 5, ny: 4 };
        let values: Vec<f64> = (0..spec.cells())
            .map(|c| {
                let p = spec.center(c as u32 % 5, c as u32 / 5);
                0.5 * p[0] - 0.25 * p[1]
            })
            .collect();
        let g: QuantGrid<u16> = QuantGrid::quantise_range(spec, &values);
        for (x, y) in [(12.3, 23.1), (15.0, 25.0), (18.9, 26.9)] {
            let want = 0.5 * x - 0.25 * y;
            assert!((g.at(Vec2::new(x, y)) - want).abs() < 1e-3, "{x},{y}");
        }
        // Outside: the edge value.
        assert!((g.at(Vec2::new(0.0, 21.0)) - g.cell(0, 0)).abs() < 1e-9);
        let q: QuantGrid<u8> = QuantGrid::quantise(spec, &[f64::NAN, 1e9, -5.0], 0.0, 1.0);
        assert_eq!(&q.data[..3], &[0, 255, 0]);
    }
}
