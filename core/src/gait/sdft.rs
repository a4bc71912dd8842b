//! Sliding DFT over a fixed window, for an arbitrary set of analysis frequencies (thesis
//! §6.1.2): each new sample updates every bin in O(1), so a stream costs O(bins) per sample
//! instead of an FFT over the buffer per sample.
//!
//! For a window of the last N samples `x[n−N+1..=n]` (oldest first), bin ω (rad/sample) is
//! `X(n) = Σ_{m=0}^{N−1} x[n−N+1+m]·e^{−jωm}`, and it obeys the recursion
//! `X(n) = e^{jω}·(X(n−1) − x[n−N] + x[n]·e^{−jωN})`. For ω = 2πk/N this is the classic sliding
//! DFT and the bins equal the FFT of the window.
//!
//! **Stability.** The recursion is only marginally stable: rounding errors are never damped,
//! and the rotation e^{jω} accumulates error over hours. This implementation re-anchors: every
//! N samples each bin is recomputed exactly from the ring buffer, an O(N·bins) step every N
//! samples, so the amortized cost stays O(bins) per sample and the error never builds up
//! beyond one window's worth of rounding.

use alloc::vec;
use alloc::vec::Vec;

/// A complex number (re, im); kept minimal to stay dependency-free in the hot loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    pub re: f64,
    pub im: f64,
}

impl Complex {
    pub const fn new(re: f64, im: f64) -> Self {
        Complex { re, im }
    }
    pub fn from_polar(r: f64, theta: f64) -> Self {
        Complex::new(r * libm::cos(theta), r * libm::sin(theta))
    }
    pub fn times(self, o: Complex) -> Complex {
        Complex::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    pub fn conj(self) -> Complex {
        Complex::new(self.re, -self.im)
    }
    pub fn norm(self) -> f64 {
        libm::sqrt(self.re * self.re + self.im * self.im)
    }
    pub fn arg(self) -> f64 {
        libm::atan2(self.im, self.re)
    }
    pub fn scale(self, s: f64) -> Complex {
        Complex::new(self.re * s, self.im * s)
    }
    pub fn plus(self, o: Complex) -> Complex {
        Complex::new(self.re + o.re, self.im + o.im)
    }
}

/// Sliding DFT of one real signal.
#[derive(Debug, Clone)]
pub struct SlidingDft {
    n: usize,
    /// e^{jω} per bin.
    rot: Vec<Complex>,
    /// e^{−jωN} per bin.
    tail: Vec<Complex>,
    omega: Vec<f64>,
    bins: Vec<Complex>,
    buf: Vec<f64>,
    /// Index of the oldest sample in `buf`.
    head: usize,
    /// Samples seen since the last reset (saturates at N).
    filled: usize,
    since_anchor: usize,
}

impl SlidingDft {
    /// A transform over windows of `n` samples at the angular frequencies `omega` (rad/sample).
    pub fn new(n: usize, omega: &[f64]) -> SlidingDft {
        let n = n.max(1);
        SlidingDft {
            n,
            rot: omega.iter().map(|&w| Complex::from_polar(1.0, w)).collect(),
            tail: omega.iter().map(|&w| Complex::from_polar(1.0, -w * n as f64)).collect(),
            omega: omega.to_vec(),
            bins: vec![Complex::default(); omega.len()],
            buf: vec![0.0; n],
            head: 0,
            filled: 0,
            since_anchor: 0,
        }
    }

    /// Bins for frequencies `hz` at sample rate `fs`.
    pub fn with_hz(n: usize, fs: f64, hz: &[f64]) -> SlidingDft {
        let omega: Vec<f64> = hz.iter().map(|f| 2.0 * core::f64::consts::PI * f / fs).collect();
        SlidingDft::new(n, &omega)
    }

    /// Window length in samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether no sample has been pushed since the last reset.
    pub fn is_empty(&self) -> bool {
        self.filled == 0
    }

    /// Samples in the window since the last reset (at most N).
    pub fn filled(&self) -> usize {
        self.filled
    }

    /// Whether the window is full (bins describe N real samples).
    pub fn is_full(&self) -> bool {
        self.filled >= self.n
    }

    /// Forgets the window (after a gap): all bins and samples become zero.
    pub fn reset(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = Complex::default());
        self.buf.iter_mut().for_each(|x| *x = 0.0);
        self.head = 0;
        self.filled = 0;
        self.since_anchor = 0;
    }

    /// Pushes one sample: O(bins), plus an exact re-anchoring every N samples.
    pub fn push(&mut self, x: f64) {
        let old = self.buf[self.head];
        self.buf[self.head] = x;
        self.head = (self.head + 1) % self.n;
        self.filled = (self.filled + 1).min(self.n);
        for ((b, r), t) in self.bins.iter_mut().zip(&self.rot).zip(&self.tail) {
            let v = Complex::new(b.re - old + x * t.re, b.im + x * t.im);
            *b = v.times(*r);
        }
        self.since_anchor += 1;
        if self.since_anchor >= self.n {
            self.since_anchor = 0;
            for k in 0..self.bins.len() {
                self.bins[k] = self.direct(self.omega[k]);
            }
        }
    }

    /// The current bins (same order as the frequencies given at construction).
    pub fn bins(&self) -> &[Complex] {
        &self.bins
    }

    /// The DFT of the current window at any angular frequency, computed directly (O(N)).
    pub fn direct(&self, omega: f64) -> Complex {
        self.direct_recent(omega, self.n)
    }

    /// The DFT of only the last `m` samples of the window (m ≤ N), computed directly (O(m)).
    pub fn direct_recent(&self, omega: f64, m: usize) -> Complex {
        let m = m.clamp(1, self.n);
        let mut acc = Complex::default();
        let step = Complex::from_polar(1.0, -omega);
        let mut w = Complex::new(1.0, 0.0);
        // The ring's last m samples, oldest first, as one or two slices (no modulo per sample).
        let first = (self.head + self.n - m) % self.n;
        let (older, newer) = if first + m <= self.n {
            (&self.buf[first..first + m], &self.buf[..0])
        } else {
            (&self.buf[first..], &self.buf[..first + m - self.n])
        };
        for &x in older.iter().chain(newer) {
            acc = acc.plus(w.scale(x));
            w = w.times(step);
        }
        acc
    }

    /// [`direct_recent`](Self::direct_recent) of several transforms at once, with one phasor
    /// recursion for all of them (the same values, bit for bit). Transforms whose rings are not
    /// aligned with the first one's (another length or head) are computed on their own.
    pub fn direct_recent_each<const K: usize>(dfts: [&SlidingDft; K], omega: f64, m: usize) -> [Complex; K] {
        let Some(first) = dfts.first() else { return [Complex::default(); K] };
        let aligned = dfts.iter().all(|d| d.n == first.n && d.head == first.head);
        if !aligned {
            return dfts.map(|d| d.direct_recent(omega, m));
        }
        let n = first.n;
        let m = m.clamp(1, n);
        let start = (first.head + n - m) % n;
        let mut acc = [Complex::default(); K];
        let step = Complex::from_polar(1.0, -omega);
        let mut w = Complex::new(1.0, 0.0);
        // The ring's last m samples, oldest first, as one or two index ranges.
        let (older, newer) =
            if start + m <= n { (start..start + m, 0..0) } else { (start..n, 0..start + m - n) };
        for i in older.chain(newer) {
            for (a, d) in acc.iter_mut().zip(dfts.iter()) {
                *a = a.plus(w.scale(d.buf[i]));
            }
            w = w.times(step);
        }
        acc
    }

    /// The window's samples, oldest first.
    pub fn window(&self) -> impl Iterator<Item = f64> + '_ {
        // The ring from its head on, then its start: no division per sample.
        let (newer, older) = self.buf.split_at(self.head);
        older.iter().chain(newer).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use rustfft::FftPlanner;
    use rustfft::num_complex::Complex as C;

    fn signal(i: usize) -> f64 {
        let t = i as f64 / 50.0;
        9.81 + 2.0 * libm::cos(2.0 * PI * 1.9 * t)
            + 0.7 * libm::sin(2.0 * PI * 0.95 * t + 0.3)
            + 0.1 * libm::sin(i as f64 * 1.7)
    }

    #[test]
    fn direct_recent_each_equals_direct_recent_bit_for_bit() {
        let mut a = SlidingDft::with_hz(100, 50.0, &[1.0, 2.0]);
        let mut b = SlidingDft::with_hz(100, 50.0, &[1.0, 2.0]);
        let mut c = SlidingDft::with_hz(100, 50.0, &[1.0, 2.0]);
        let mut other = SlidingDft::with_hz(100, 50.0, &[1.0]);
        for i in 0..257 {
            a.push(signal(i));
            b.push(signal(i + 7) - 9.0);
            c.push(-signal(i + 3));
            // Pushed one sample less: its window is not aligned with the others'.
            if i > 0 {
                other.push(signal(i));
            }
            for m in [1, 2, 37, 99, 100, 250] {
                for omega in [0.0, 0.24, 1.3] {
                    let got = SlidingDft::direct_recent_each([&a, &b, &c], omega, m);
                    assert_eq!(
                        got,
                        [a.direct_recent(omega, m), b.direct_recent(omega, m), c.direct_recent(omega, m)]
                    );
                    let mixed = SlidingDft::direct_recent_each([&a, &other], omega, m);
                    assert_eq!(mixed, [a.direct_recent(omega, m), other.direct_recent(omega, m)]);
                }
            }
        }
    }

    #[test]
    fn every_bin_equals_rustfft_on_the_same_window() {
        let n = 128;
        let omega: Vec<f64> = (0..n).map(|k| 2.0 * PI * k as f64 / n as f64).collect();
        let mut s = SlidingDft::new(n, &omega);
        for i in 0..1000 {
            s.push(signal(i));
            if i > n && i % 37 == 0 {
                let mut w: Vec<C<f64>> = s.window().map(|x| C::new(x, 0.0)).collect();
                FftPlanner::new().plan_fft_forward(n).process(&mut w);
                for (k, (a, b)) in s.bins().iter().zip(&w).enumerate() {
                    let err = ((a.re - b.re).powi(2) + (a.im - b.im).powi(2)).sqrt();
                    assert!(err < 1e-9 * (1.0 + b.norm()), "sample {i}, bin {k}: {a:?} vs {b:?}");
                }
            }
        }
    }

    #[test]
    fn arbitrary_frequencies_match_the_direct_sum() {
        let (n, fs) = (125, 50.0);
        let hz: Vec<f64> = (0..51).map(|i| 0.5 + 0.05 * i as f64).collect();
        let mut s = SlidingDft::with_hz(n, fs, &hz);
        for i in 0..700 {
            s.push(signal(i));
            if i > n && i % 13 == 0 {
                for (k, f) in hz.iter().enumerate() {
                    let want = s.direct(2.0 * PI * f / fs);
                    let got = s.bins()[k];
                    assert!((got.re - want.re).abs() < 1e-9 && (got.im - want.im).abs() < 1e-9);
                }
            }
        }
    }

    /// The DFT of the last m samples equals the plain sum over the window's tail, wherever
    /// the ring's head is (the tail in one piece or split at the ring's end).
    #[test]
    fn recent_dft_is_the_sum_over_the_windows_tail() {
        let n = 50;
        let mut s = SlidingDft::new(n, &[0.3]);
        for i in 0..173 {
            s.push(signal(i));
            for m in [1, 7, 25, 49, 50] {
                let omega = 0.41;
                let mut want = Complex::default();
                for (j, x) in s.window().skip(n - m).enumerate() {
                    want = want.plus(Complex::from_polar(x, -omega * j as f64));
                }
                let got = s.direct_recent(omega, m);
                assert!((got.re - want.re).abs() < 1e-9 && (got.im - want.im).abs() < 1e-9, "{i} {m}");
            }
        }
    }

    #[test]
    fn stays_exact_over_hours_of_samples() {
        // 20 hours at 50 Hz through the recursion: re-anchoring keeps the bins exact; the plain
        // recursion (run alongside) accumulates rounding error that is never damped.
        let (n, fs) = (125, 50.0);
        let hz = [1.0, 1.9, 2.7];
        let mut s = SlidingDft::with_hz(n, fs, &hz);
        let mut plain = SlidingDft::with_hz(n, fs, &hz);
        let samples = 20 * 3600 * 50;
        for i in 0..samples {
            let x = signal(i);
            s.push(x);
            // The same recursion with re-anchoring disabled.
            let old = plain.buf[plain.head];
            plain.buf[plain.head] = x;
            plain.head = (plain.head + 1) % plain.n;
            for ((b, r), t) in plain.bins.iter_mut().zip(&plain.rot).zip(&plain.tail) {
                *b = Complex::new(b.re - old + x * t.re, b.im + x * t.im).times(*r);
            }
        }
        let (mut plain_err, mut anchored_err) = (0.0f64, 0.0f64);
        for (k, f) in hz.iter().enumerate() {
            let want = s.direct(2.0 * PI * f / fs);
            let got = s.bins()[k];
            anchored_err = anchored_err.max((got.re - want.re).abs()).max((got.im - want.im).abs());
            let p = plain.bins()[k];
            plain_err = plain_err.max((p.re - want.re).abs()).max((p.im - want.im).abs());
        }
        // Bins are ~1e3 in size (the window holds 125 samples around 9.81): the anchored ones
        // stay at one window's rounding, the plain recursion has accumulated 20 hours of it.
        assert!(anchored_err < 1e-10, "anchored error {anchored_err}");
        assert!(plain_err > anchored_err, "plain {plain_err} vs anchored {anchored_err}");
    }

    #[test]
    fn reset_clears_the_window() {
        let mut s = SlidingDft::with_hz(10, 20.0, &[2.0]);
        (0..30).for_each(|i| s.push(i as f64));
        assert!(s.is_full());
        s.reset();
        assert!(!s.is_full() && s.is_empty());
        assert_eq!(s.bins()[0], Complex::default());
        s.push(1.0);
        assert!((s.bins()[0].norm() - 1.0).abs() < 1e-12);
    }
}
