//! The kernels of [`super::density`]: one-qubit superoperators on the 2×2
//! blocks of ρ, fused channels, CNOT permutations, and their adjoints (the
//! Heisenberg-picture maps the adjoint gradient sweeps an observable back with).

use super::complex::{C64, Mat2};
use super::density::{Op, Param};
use super::noise::Channel;

/// A one-qubit superoperator: the linear map on a 2×2 block of ρ, with the
/// block's entries ordered (ρ00, ρ01, ρ10, ρ11) — index 2·row + column.
#[derive(Debug, Clone, Copy)]
pub(super) struct Super(pub(super) [[C64; 4]; 4]);

impl Super {
    pub(super) const IDENTITY: Super = {
        let (o, z) = (C64::ONE, C64::ZERO);
        Super([[o, z, z, z], [z, o, z, z], [z, z, o, z], [z, z, z, o]])
    };

    /// B ↦ U B U†: entry ((i, j), (k, l)) is U_ik · conj(U_jl).
    pub(super) fn unitary(u: &Mat2) -> Super {
        let mut s = Super::IDENTITY;
        for (r, row) in s.0.iter_mut().enumerate() {
            let (i, j) = (r >> 1, r & 1);
            for (c, e) in row.iter_mut().enumerate() {
                let (k, l) = (c >> 1, c & 1);
                *e = u.m[2 * i + k] * u.m[2 * j + l].conj();
            }
        }
        s
    }

    /// `self · o`: first `o`, then `self`.
    pub(super) fn mul(&self, o: &Super) -> Super {
        let mut out = Super([[C64::ZERO; 4]; 4]);
        for (r, row) in out.0.iter_mut().enumerate() {
            for (c, e) in row.iter_mut().enumerate() {
                for k in 0..4 {
                    *e += self.0[r][k] * o.0[k][c];
                }
            }
        }
        out
    }

    /// The derivative of [`Super::unitary`] along a path U(a) with dU/da =
    /// `du`: B ↦ dU B U† + U B dU†.
    pub(super) fn unitary_derivative(u: &Mat2, du: &Mat2) -> Super {
        let mut s = Super::IDENTITY;
        for (r, row) in s.0.iter_mut().enumerate() {
            let (i, j) = (r >> 1, r & 1);
            for (c, e) in row.iter_mut().enumerate() {
                let (k, l) = (c >> 1, c & 1);
                *e = du.m[2 * i + k] * u.m[2 * j + l].conj()
                    + u.m[2 * i + k] * du.m[2 * j + l].conj();
            }
        }
        s
    }

    /// The conjugate transpose: the adjoint of the block map under the
    /// Hilbert–Schmidt inner product Σ conj(E)·ρ, so Tr(E·S(ρ)) = Tr(S†(E)·ρ).
    pub(super) fn adjoint(&self) -> Super {
        let mut out = Super::IDENTITY;
        for (r, row) in out.0.iter_mut().enumerate() {
            for (c, e) in row.iter_mut().enumerate() {
                *e = self.0[c][r].conj();
            }
        }
        out
    }

    /// Re Σᵢⱼ selfᵢⱼ·tᵢⱼ: the change of Tr(E·ρ′) when the wire's map moves by
    /// `self`, given the sensitivity `t` of [`sensitivity`].
    pub(super) fn contract(&self, t: &[[C64; 4]; 4]) -> f64 {
        let mut acc = 0.0;
        for (srow, trow) in self.0.iter().zip(t) {
            for (a, b) in srow.iter().zip(trow) {
                acc += a.re * b.re - a.im * b.im;
            }
        }
        acc
    }

    /// `self`, then the channel `ch` (see [`Channel`]).
    pub(super) fn then_channel(&self, ch: &Channel) -> Super {
        let [a, b, c, d] = self.0;
        let mix =
            |x: f64, y: f64| -> [C64; 4] { std::array::from_fn(|k| a[k].scale(x) + d[k].scale(y)) };
        let off = |row: [C64; 4]| row.map(|e| e.scale(ch.off));
        Super([mix(ch.aa, ch.ad), off(b), off(c), mix(ch.da, ch.dd)])
    }
}

/// Indices of ρ with bits q (column) and q + d (row) clear, in order: every
/// 2×2 block of wire q starts at one.
pub(super) fn block_starts(len: usize, d: usize, q: usize) -> impl Iterator<Item = usize> {
    let insert = |t: usize, bit: usize| ((t >> bit) << (bit + 1)) | (t & ((1 << bit) - 1));
    (0..len / 4).map(move |t| insert(insert(t, q), q + d))
}

/// Applies a one-qubit superoperator on wire `q` to every 2×2 block of ρ.
pub(super) fn apply_super(rho: &mut [C64], d: usize, q: usize, s: &Super) {
    let (cb, rb) = (1usize << q, 1usize << (q + d));
    for j in block_starts(rho.len(), d, q) {
        let idx = [j, j | cb, j | rb, j | cb | rb];
        let v = idx.map(|i| rho[i]);
        for (row, &i) in s.0.iter().zip(&idx) {
            rho[i] = row[0] * v[0] + row[1] * v[1] + row[2] * v[2] + row[3] * v[3];
        }
    }
}

/// Applies a fused one-qubit [`Channel`] on wire `q` to every 2×2 block of ρ.
pub(super) fn apply_channel(rho: &mut [C64], d: usize, q: usize, ch: &Channel) {
    if *ch == Channel::IDENTITY {
        return;
    }
    let (cb, rb) = (1usize << q, 1usize << (q + d));
    for j in block_starts(rho.len(), d, q) {
        let (a, z) = (rho[j], rho[j | cb | rb]);
        rho[j] = a.scale(ch.aa) + z.scale(ch.ad);
        rho[j | cb | rb] = a.scale(ch.da) + z.scale(ch.dd);
        rho[j | cb] = rho[j | cb].scale(ch.off);
        rho[j | rb] = rho[j | rb].scale(ch.off);
    }
}

/// ρ ↦ CρC† for CNOT(control, target): the same basis permutation on rows
/// and columns, an involution, so it is a set of swaps.
pub(super) fn apply_cnot(rho: &mut [C64], d: usize, control: usize, target: usize) {
    let flip = |j: usize| {
        let mut k = j;
        if j >> (control + d) & 1 == 1 {
            k ^= 1 << (target + d);
        }
        if j >> control & 1 == 1 {
            k ^= 1 << target;
        }
        k
    };
    for j in 0..rho.len() {
        let k = flip(j);
        if k > j {
            rho.swap(j, k);
        }
    }
}

/// The adjoint of [`apply_channel`]: the channel's real 4×4 block map transposed.
pub(super) fn apply_channel_adjoint(e: &mut [C64], d: usize, q: usize, ch: &Channel) {
    let t = Channel {
        ad: ch.da,
        da: ch.ad,
        ..*ch
    };
    apply_channel(e, d, q, &t);
}

/// `tᵢⱼ = Σ_blocks conj(E[bᵢ])·ρ[bⱼ]` over the 2×2 blocks of wire `q`: then
/// for any one-qubit block map M on that wire, Tr(E·M(ρ)) = Re Σᵢⱼ Mᵢⱼ tᵢⱼ,
/// so one pass gives the derivative of every rotation on the wire.
pub(super) fn sensitivity(e: &[C64], rho: &[C64], d: usize, q: usize) -> [[C64; 4]; 4] {
    let (cb, rb) = (1usize << q, 1usize << (q + d));
    let mut t = [[C64::ZERO; 4]; 4];
    for j in block_starts(rho.len(), d, q) {
        let idx = [j, j | cb, j | rb, j | cb | rb];
        let ev = idx.map(|i| e[i].conj());
        let rv = idx.map(|i| rho[i]);
        for (trow, ei) in t.iter_mut().zip(ev) {
            for (tij, rj) in trow.iter_mut().zip(rv) {
                *tij += ei * rj;
            }
        }
    }
    t
}

/// A readout bit flip of probability `r` on every wire of a distribution (or,
/// the flip matrix being symmetric, of an observable's diagonal).
pub(super) fn flip_bits(v: &mut [f64], d: usize, r: f64) {
    if r == 0.0 {
        return;
    }
    for q in 0..d {
        let bit = 1usize << q;
        for j in (0..v.len()).filter(|j| j & bit == 0) {
            let (p0, p1) = (v[j], v[j | bit]);
            v[j] = (1.0 - r) * p0 + r * p1;
            v[j | bit] = r * p0 + (1.0 - r) * p1;
        }
    }
}

/// The rotations of one wire in one layer, each followed by the one-qubit
/// channel: their fused map and what the adjoint sweep needs to
/// differentiate it.
pub(super) struct WireMaps {
    /// C·R_m ⋯ C·R_1.
    pub(super) total: Super,
    /// Per rotation k: C·R_k, and C·(dR_k/dθ)·2 (the ½ of dU/dθ = −½iPU is
    /// applied by the caller).
    steps: Vec<(Super, Super)>,
    pub(super) params: Vec<Param>,
}

impl WireMaps {
    pub(super) fn new(
        ops: &[Op],
        w: usize,
        angles: &[f64],
        theta: &[f64],
        after: &Channel,
    ) -> Self {
        let mut total = Super::IDENTITY;
        let mut steps = Vec::with_capacity(4);
        let mut params = Vec::with_capacity(4);
        for op in ops {
            let Op::Rot { wire, axis, param } = *op else {
                continue;
            };
            if wire != w {
                continue;
            }
            let a = match param {
                Param::Angle(j) => angles[j],
                Param::Theta(j) => theta[j],
            };
            let (s, c) = (0.5 * a).sin_cos();
            // d/dθ of R(θ) from (c, s) = (cos θ/2, sin θ/2) is ½·R built
            // from (−s, c), for each of RX, RY, RZ.
            let (u, du) = match axis {
                0 => (Mat2::rx(c, s), Mat2::rx(-s, c)),
                1 => (Mat2::ry(c, s), Mat2::ry(-s, c)),
                _ => (Mat2::rz(c, s), Mat2::rz(-s, c)),
            };
            let step = Super::unitary(&u).then_channel(after);
            let dstep = Super::unitary_derivative(&u, &du).then_channel(after);
            total = step.mul(&total);
            steps.push((step, dstep));
            params.push(param);
        }
        WireMaps {
            total,
            steps,
            params,
        }
    }

    /// For each rotation k: C·R_m ⋯ (C·dR_k) ⋯ C·R_1.
    pub(super) fn derivatives(&self) -> impl Iterator<Item = Super> + '_ {
        (0..self.steps.len()).map(move |k| {
            let mut m = Super::IDENTITY;
            for (j, (step, dstep)) in self.steps.iter().enumerate() {
                m = if j == k { dstep } else { step }.mul(&m);
            }
            m
        })
    }
}
