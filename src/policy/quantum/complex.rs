//! The two value types the simulator needs: a complex `f64` and a 2×2 complex matrix.
//!
//! Hand-written rather than taken from a crate so the hot loops see plain `f64`
//! arithmetic with nothing generic in between.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// A complex number `re + i·im`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct C64 {
    pub re: f64,
    pub im: f64,
}

impl C64 {
    pub const ZERO: C64 = C64::new(0.0, 0.0);
    pub const ONE: C64 = C64::new(1.0, 0.0);

    #[inline(always)]
    pub const fn new(re: f64, im: f64) -> Self {
        C64 { re, im }
    }

    #[inline(always)]
    pub fn conj(self) -> Self {
        C64::new(self.re, -self.im)
    }

    #[inline(always)]
    pub fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }

    #[inline(always)]
    pub fn scale(self, s: f64) -> Self {
        C64::new(self.re * s, self.im * s)
    }

    /// `conj(self) · other`, without materialising the conjugate.
    #[inline(always)]
    pub fn conj_mul(self, o: C64) -> Self {
        C64::new(
            self.re * o.re + self.im * o.im,
            self.re * o.im - self.im * o.re,
        )
    }

    /// `−i · self`.
    #[inline(always)]
    pub fn mul_neg_i(self) -> Self {
        C64::new(self.im, -self.re)
    }
}

impl Add for C64 {
    type Output = C64;
    #[inline(always)]
    fn add(self, o: C64) -> C64 {
        C64::new(self.re + o.re, self.im + o.im)
    }
}

impl AddAssign for C64 {
    #[inline(always)]
    fn add_assign(&mut self, o: C64) {
        self.re += o.re;
        self.im += o.im;
    }
}

impl Sub for C64 {
    type Output = C64;
    #[inline(always)]
    fn sub(self, o: C64) -> C64 {
        C64::new(self.re - o.re, self.im - o.im)
    }
}

impl Mul for C64 {
    type Output = C64;
    #[inline(always)]
    fn mul(self, o: C64) -> C64 {
        C64::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}

impl Neg for C64 {
    type Output = C64;
    #[inline(always)]
    fn neg(self) -> C64 {
        C64::new(-self.re, -self.im)
    }
}

/// A 2×2 complex matrix, row-major: `m = [m00, m01, m10, m11]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Mat2 {
    pub m: [C64; 4],
}

impl Mat2 {
    pub const IDENTITY: Mat2 = Mat2 {
        m: [C64::ONE, C64::ZERO, C64::ZERO, C64::ONE],
    };
    pub const PAULI_X: Mat2 = Mat2 {
        m: [C64::ZERO, C64::ONE, C64::ONE, C64::ZERO],
    };
    pub const PAULI_Y: Mat2 = Mat2 {
        m: [
            C64::ZERO,
            C64::new(0.0, -1.0),
            C64::new(0.0, 1.0),
            C64::ZERO,
        ],
    };
    pub const PAULI_Z: Mat2 = Mat2 {
        m: [C64::ONE, C64::ZERO, C64::ZERO, C64::new(-1.0, 0.0)],
    };

    /// RX(θ) = exp(−iθX/2), from `c = cos(θ/2)`, `s = sin(θ/2)`.
    #[inline]
    pub fn rx(c: f64, s: f64) -> Mat2 {
        Mat2 {
            m: [
                C64::new(c, 0.0),
                C64::new(0.0, -s),
                C64::new(0.0, -s),
                C64::new(c, 0.0),
            ],
        }
    }

    /// RY(θ) = exp(−iθY/2), from `c = cos(θ/2)`, `s = sin(θ/2)`.
    #[inline]
    pub fn ry(c: f64, s: f64) -> Mat2 {
        Mat2 {
            m: [
                C64::new(c, 0.0),
                C64::new(-s, 0.0),
                C64::new(s, 0.0),
                C64::new(c, 0.0),
            ],
        }
    }

    /// RZ(θ) = exp(−iθZ/2) = diag(e^{−iθ/2}, e^{iθ/2}), from `c = cos(θ/2)`, `s = sin(θ/2)`.
    #[inline]
    pub fn rz(c: f64, s: f64) -> Mat2 {
        Mat2 {
            m: [C64::new(c, -s), C64::ZERO, C64::ZERO, C64::new(c, s)],
        }
    }

    /// Matrix product `self · o`.
    #[inline]
    pub fn mul(&self, o: &Mat2) -> Mat2 {
        let [a, b, c, d] = self.m;
        let [e, f, g, h] = o.m;
        Mat2 {
            m: [a * e + b * g, a * f + b * h, c * e + d * g, c * f + d * h],
        }
    }

    /// Conjugate transpose.
    #[inline]
    pub fn adjoint(&self) -> Mat2 {
        let [a, b, c, d] = self.m;
        Mat2 {
            m: [a.conj(), c.conj(), b.conj(), d.conj()],
        }
    }

    /// The real Bloch vector n of a traceless Hermitian `self = n·σ`.
    #[inline]
    pub fn bloch(&self) -> [f64; 3] {
        [self.m[2].re, self.m[2].im, self.m[0].re]
    }

    /// n·σ = n_x X + n_y Y + n_z Z.
    #[inline]
    pub fn from_bloch(n: [f64; 3]) -> Mat2 {
        let [x, y, z] = n;
        Mat2 {
            m: [
                C64::new(z, 0.0),
                C64::new(x, -y),
                C64::new(x, y),
                C64::new(-z, 0.0),
            ],
        }
    }

    /// exp(−i·sign·(π/4)·A) = (I − i·sign·A)/√2 for a Hermitian involution A
    /// (A² = I), the gate a ±π/2 parameter shift inserts.
    #[inline]
    pub fn quarter_turn(a: &Mat2, sign: f64) -> Mat2 {
        let k = std::f64::consts::FRAC_1_SQRT_2;
        let mut out = Mat2::IDENTITY;
        for (o, x) in out.m.iter_mut().zip(a.m) {
            *o = (*o + x.mul_neg_i().scale(sign)).scale(k);
        }
        out
    }
}
