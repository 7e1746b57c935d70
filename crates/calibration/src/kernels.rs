//! Hand-written dense kernels for small MLPs over contiguous f64 buffers.
//!
//! Every kernel is written once as an `#[inline(always)]` body and compiled twice by
//! [`multiversion!`]: for the baseline x86-64 target (SSE2) and with AVX2 enabled, chosen at run
//! time. FMA is deliberately *not* enabled: a fused multiply-add rounds differently from a
//! multiply followed by an add, and the trainer promises bit-identical results for a seed on
//! every x86-64 machine. Summation orders are fixed by the code (explicit lane accumulators), not
//! by the vector width, so the SSE2 and AVX2 versions produce the same bits.
//!
//! Weight layout: layer `l` stores W^T as `[n_in, n_out]` row-major followed by the bias
//! `[n_out]`, so the forward pass and the weight gradient are AXPYs along contiguous output
//! rows, which vectorise without reassociating sums.

/// Which compiled version of the kernels a trainer runs. Results are bit-identical either way
/// (see the module documentation); only speed changes. A setting of the caller's workspace
/// ([`Trainer::with_simd`](crate::Trainer::with_simd)), never of the process, so a benchmark or
/// a test can run both side by side.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Simd {
    /// AVX2 where this CPU has it, else the baseline.
    #[default]
    Auto,
    /// The baseline x86-64 (SSE2) code everywhere.
    Baseline,
}

impl Simd {
    /// Whether kernels run with this setting use their AVX2 versions on this CPU.
    pub fn uses_avx2(self) -> bool {
        self == Simd::Auto && avx2_available()
    }
}

/// Whether this CPU can run the AVX2 versions of the kernels.
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `$name(simd, ..)` that runs `$body` compiled with AVX2 when `simd` allows it and the
/// CPU has it, else the baseline.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident;) => {
        $(#[$m])*
        $vis fn $name(simd: Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn with_avx2($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if simd.uses_avx2() {
                    // SAFETY: `uses_avx2` checked that this CPU supports AVX2.
                    return unsafe { with_avx2($($arg),*) };
                }
            }
            let _ = simd;
            $body($($arg),*)
        }
    };
}

/// Position and shape of one dense layer inside the flat parameter vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layer {
    pub(crate) n_in: usize,
    pub(crate) n_out: usize,
    /// Offset of W^T (`n_in * n_out` values).
    pub(crate) w: usize,
    /// Offset of the bias (`n_out` values).
    pub(crate) b: usize,
}

#[inline(always)]
fn relu(v: f64) -> f64 {
    if v > 0.0 {
        v
    } else {
        0.0
    }
}

/// What is applied to each element of a product before it is stored.
#[derive(Clone, Copy)]
pub(crate) enum Post<'a> {
    /// Nothing.
    Identity,
    /// max(v, 0).
    Relu,
    /// v where `mask > 0`, else 0 (the ReLU derivative; `mask` has the shape of C).
    Mask(&'a [f64]),
}

/// Applies `post` to results that will land at flat offset `at` of C.
#[inline(always)]
fn finish(row: &mut [f64], post: Post<'_>, at: usize) {
    match post {
        Post::Identity => {}
        Post::Relu => {
            for v in row.iter_mut() {
                *v = relu(*v);
            }
        }
        Post::Mask(mask) => {
            let len = row.len();
            for (v, mk) in row.iter_mut().zip(&mask[at..at + len]) {
                if *mk <= 0.0 {
                    *v = 0.0;
                }
            }
        }
    }
}

/// Four f64 lanes: one AVX2 register (two SSE2 registers). Each lane is computed with exactly
/// the scalar operations written here, so results are identical for any vector width.
#[derive(Clone, Copy)]
#[repr(align(32))]
struct V4([f64; 4]);

impl V4 {
    #[inline(always)]
    fn load(s: &[f64]) -> V4 {
        V4([s[0], s[1], s[2], s[3]])
    }

    #[inline(always)]
    fn splat(v: f64) -> V4 {
        V4([v; 4])
    }

    /// self + a * b, rounded twice (no fused multiply-add).
    #[inline(always)]
    fn mul_add(self, a: V4, b: V4) -> V4 {
        let (s, a, b) = (self.0, a.0, b.0);
        V4([
            s[0] + a[0] * b[0],
            s[1] + a[1] * b[1],
            s[2] + a[2] * b[2],
            s[3] + a[3] * b[3],
        ])
    }

    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        s[..4].copy_from_slice(&self.0);
    }
}

/// One R x (4 NV) tile of C = init + A B at rows `i0..`, columns `o..`, accumulated in
/// registers over the whole k dimension. The R values of A for step kk are
/// `a[a_off + kk * a_ks..][..R]` (a packed panel, or A^T stored row-major); B is `[k, n]`
/// row-major.
///
/// Every element is summed over `kk = 0..k` in order, starting from the bias (or 0), so the
/// result does not depend on the tile shape or the vector width.
#[inline(always)]
fn tile<const R: usize, const NV: usize>(
    i0: usize,
    o: usize,
    n: usize,
    k: usize,
    a: &[f64],
    a_off: usize,
    a_ks: usize,
    b: &[f64],
    bias: Option<&[f64]>,
    c: &mut [f64],
    post: Post<'_>,
) {
    let mut acc = [[V4::splat(0.0); NV]; R];
    if let Some(bias) = bias {
        for row in acc.iter_mut() {
            for (v, x) in row.iter_mut().enumerate() {
                *x = V4::load(&bias[o + 4 * v..o + 4 * v + 4]);
            }
        }
    }
    for kk in 0..k {
        let brow = &b[kk * n + o..kk * n + o + 4 * NV];
        let bv: [V4; NV] = std::array::from_fn(|v| V4::load(&brow[4 * v..4 * v + 4]));
        let at = a_off + kk * a_ks;
        let av = &a[at..at + R];
        for r in 0..R {
            let ar = V4::splat(av[r]);
            for v in 0..NV {
                acc[r][v] = acc[r][v].mul_add(ar, bv[v]);
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        let at = (i0 + r) * n + o;
        let mut out = [0.0f64; 32];
        for (v, x) in row.iter().enumerate() {
            x.store(&mut out[4 * v..4 * v + 4]);
        }
        let out = &mut out[..4 * NV];
        finish(out, post, at);
        c[at..at + 4 * NV].copy_from_slice(out);
    }
}

/// One R x 1 tile (a single column of C, for widths that are not multiples of 4). Each element
/// is summed in four interleaved partial sums (kk mod 4), combined in a fixed order, so that a
/// long dot product is not one serial chain of additions.
#[inline(always)]
fn tile_col<const R: usize>(
    i0: usize,
    o: usize,
    n: usize,
    k: usize,
    a: &[f64],
    a_off: usize,
    a_ks: usize,
    b: &[f64],
    bias: Option<&[f64]>,
    c: &mut [f64],
    post: Post<'_>,
) {
    let mut acc = [[0.0f64; 4]; R];
    let full = k / 4 * 4;
    let mut kk = 0;
    while kk < full {
        for l in 0..4 {
            let bv = b[(kk + l) * n + o];
            let at = a_off + (kk + l) * a_ks;
            let av = &a[at..at + R];
            for r in 0..R {
                acc[r][l] += av[r] * bv;
            }
        }
        kk += 4;
    }
    for (r, parts) in acc.iter().enumerate() {
        let mut v = bias.map_or(0.0, |b| b[o]) + ((parts[0] + parts[1]) + (parts[2] + parts[3]));
        for t in full..k {
            v += a[a_off + t * a_ks + r] * b[t * n + o];
        }
        let at = (i0 + r) * n + o;
        let mut one = [v];
        finish(&mut one, post, at);
        c[at] = one[0];
    }
}

/// The tiles of R rows starting at `i0`, across all n columns.
#[inline(always)]
fn panel<const R: usize>(
    i0: usize,
    n: usize,
    k: usize,
    a: &[f64],
    a_off: usize,
    a_ks: usize,
    b: &[f64],
    bias: Option<&[f64]>,
    c: &mut [f64],
    post: Post<'_>,
) {
    let mut o = 0;
    // Thin panels need wide tiles to have enough independent sums to hide the add latency.
    if R == 1 {
        while o + 32 <= n {
            tile::<R, 8>(i0, o, n, k, a, a_off, a_ks, b, bias, c, post);
            o += 32;
        }
    }
    if R <= 2 {
        while o + 16 <= n {
            tile::<R, 4>(i0, o, n, k, a, a_off, a_ks, b, bias, c, post);
            o += 16;
        }
    }
    while o + 8 <= n {
        tile::<R, 2>(i0, o, n, k, a, a_off, a_ks, b, bias, c, post);
        o += 8;
    }
    while o + 4 <= n {
        tile::<R, 1>(i0, o, n, k, a, a_off, a_ks, b, bias, c, post);
        o += 4;
    }
    while o < n {
        tile_col::<R>(i0, o, n, k, a, a_off, a_ks, b, bias, c, post);
        o += 1;
    }
}

/// Rows of C handled together: with AVX2 a 4 x 8 tile is 8 accumulator registers plus two
/// for B, one broadcast and one product (without FMA every multiply-add needs a temporary), so
/// nothing spills out of the 16 ymm registers, and each loaded B vector is used 4 times.
pub(crate) const PANEL_ROWS: usize = 4;

/// C `[m, n]` = post(bias + op(A) B) with B `[k, n]` row-major and op(A) `[m, k]`: A stored
/// `[m, k]` (TRANS = false; each panel of rows is first packed k-major into `pack`, which holds
/// `PANEL_ROWS * k` values) or A stored `[k, m]` (TRANS = true, read in place).
#[inline(always)]
pub(crate) fn gemm<const TRANS: bool>(
    m: usize,
    n: usize,
    k: usize,
    a: &[f64],
    b: &[f64],
    bias: Option<&[f64]>,
    c: &mut [f64],
    post: Post<'_>,
    pack: &mut [f64],
) {
    let mut i = 0;
    while i < m {
        let rows = (m - i).min(PANEL_ROWS);
        let (src, off, ks): (&[f64], usize, usize) = if TRANS {
            (a, i, m)
        } else if rows == 1 {
            (a, i * k, 1)
        } else {
            for kk in 0..k {
                for r in 0..rows {
                    pack[kk * rows + r] = a[(i + r) * k + kk];
                }
            }
            (&pack[..rows * k], 0, rows)
        };
        match rows {
            1 => panel::<1>(i, n, k, src, off, ks, b, bias, c, post),
            2 => panel::<2>(i, n, k, src, off, ks, b, bias, c, post),
            3 => panel::<3>(i, n, k, src, off, ks, b, bias, c, post),
            _ => panel::<4>(i, n, k, src, off, ks, b, bias, c, post),
        }
        i += rows;
    }
}

/// One RA x RB tile of C = A B^T (A `[m, k]`, B `[n, k]`, both row-major): dot products
/// along k with four lane accumulators each, summed in a fixed tree at the end.
#[inline(always)]
fn tile_nt<const RA: usize, const RB: usize>(
    i0: usize,
    o: usize,
    n: usize,
    k: usize,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    post: Post<'_>,
) {
    let a0 = i0 * k;
    let b0 = o * k;
    let mut acc = [[V4::splat(0.0); RB]; RA];
    let full = k / 4 * 4;
    let mut kk = 0;
    while kk < full {
        let bv: [V4; RB] =
            std::array::from_fn(|q| V4::load(&b[b0 + q * k + kk..b0 + q * k + kk + 4]));
        for r in 0..RA {
            let av = V4::load(&a[a0 + r * k + kk..a0 + r * k + kk + 4]);
            for q in 0..RB {
                acc[r][q] = acc[r][q].mul_add(av, bv[q]);
            }
        }
        kk += 4;
    }
    for r in 0..RA {
        let mut row = [0.0f64; RB];
        for q in 0..RB {
            let l = acc[r][q].0;
            let mut tail = 0.0;
            for t in full..k {
                tail += a[a0 + r * k + t] * b[b0 + q * k + t];
            }
            row[q] = ((l[0] + l[1]) + (l[2] + l[3])) + tail;
        }
        let at = (i0 + r) * n + o;
        finish(&mut row, post, at);
        c[at..at + RB].copy_from_slice(&row);
    }
}

/// C `[m, n]` = post(A B^T) with A `[m, k]` and B `[n, k]` row-major, in 3 x 3 tiles
/// (9 accumulator registers, 6 loads per 9 vector multiply-adds, no spills).
#[inline(always)]
pub(crate) fn gemm_nt(
    m: usize,
    n: usize,
    k: usize,
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    post: Post<'_>,
) {
    let mut i = 0;
    while i < m {
        let ra = (m - i).min(3);
        let mut o = 0;
        while o < n {
            let rb = (n - o).min(3);
            match (ra, rb) {
                (3, 3) => tile_nt::<3, 3>(i, o, n, k, a, b, c, post),
                (3, 2) => tile_nt::<3, 2>(i, o, n, k, a, b, c, post),
                (3, _) => tile_nt::<3, 1>(i, o, n, k, a, b, c, post),
                (2, 3) => tile_nt::<2, 3>(i, o, n, k, a, b, c, post),
                (2, 2) => tile_nt::<2, 2>(i, o, n, k, a, b, c, post),
                (2, _) => tile_nt::<2, 1>(i, o, n, k, a, b, c, post),
                (_, 3) => tile_nt::<1, 3>(i, o, n, k, a, b, c, post),
                (_, 2) => tile_nt::<1, 2>(i, o, n, k, a, b, c, post),
                (_, _) => tile_nt::<1, 1>(i, o, n, k, a, b, c, post),
            }
            o += rb;
        }
        i += ra;
    }
}

/// y[r, :] = act(bias + x[r, :] W^T) for every row r; `y.len() / n_out` rows.
#[inline(always)]
pub(crate) fn layer_forward(
    x: &[f64],
    n_in: usize,
    wt: &[f64],
    bias: &[f64],
    y: &mut [f64],
    n_out: usize,
    act: bool,
    pack: &mut [f64],
) {
    let rows = y.len() / n_out;
    let post = if act { Post::Relu } else { Post::Identity };
    gemm::<false>(rows, n_out, n_in, x, wt, Some(bias), y, post, pack);
}

/// Parameter gradients of one layer (overwritten, not accumulated):
/// gw = a^T dz as `[n_in, n_out]`, gb = column sums of dz.
#[inline(always)]
pub(crate) fn layer_grad_params(
    a: &[f64],
    n_in: usize,
    dz: &[f64],
    n_out: usize,
    rows: usize,
    gw: &mut [f64],
    gb: &mut [f64],
) {
    gemm::<true>(n_in, n_out, rows, a, dz, None, gw, Post::Identity, &mut []);
    gb.fill(0.0);
    for r in 0..rows {
        let d = &dz[r * n_out..(r + 1) * n_out];
        for (g, v) in gb.iter_mut().zip(d) {
            *g += v;
        }
    }
}

/// Gradient with respect to the previous layer's pre-activation:
/// dz_prev = (dz W) * [a_prev > 0] = (dz (W^T)^T) * [a_prev > 0], straight from the stored W^T.
#[inline(always)]
pub(crate) fn layer_grad_input(
    wt: &[f64],
    n_in: usize,
    n_out: usize,
    dz: &[f64],
    rows: usize,
    a_prev: &[f64],
    dz_prev: &mut [f64],
) {
    gemm_nt(rows, n_in, n_out, dz, wt, dz_prev, Post::Mask(a_prev));
}

#[inline(always)]
fn infer_body(
    layers: &[Layer],
    params: &[f64],
    x: &[f64],
    rows: usize,
    bufs: &mut [f64],
    pack: &mut [f64],
    y: &mut [f64],
) {
    let last = layers.len() - 1;
    let width = bufs.len() / 2;
    for (l, ly) in layers.iter().enumerate() {
        let wt = &params[ly.w..ly.w + ly.n_in * ly.n_out];
        let bias = &params[ly.b..ly.b + ly.n_out];
        // Ping-pong: layer l writes half l % 2 and reads the other half (or x).
        let (first, second) = bufs.split_at_mut(width);
        let (src_buf, dst_buf) = if l % 2 == 0 {
            (&*second, first)
        } else {
            (&*first, second)
        };
        let src = if l == 0 {
            x
        } else {
            &src_buf[..rows * ly.n_in]
        };
        let dst = if l == last {
            &mut *y
        } else {
            &mut dst_buf[..rows * ly.n_out]
        };
        layer_forward(src, ly.n_in, wt, bias, dst, ly.n_out, l != last, pack);
    }
}

/// Lanes of a padded output row ([`output_layers`]): two AVX2 registers, an arm of up to 8
/// joints.
pub(crate) const OUT_LANES: usize = 8;

#[inline(always)]
fn output_layers_body(
    rows: &[[f64; OUT_LANES]],
    hidden: &[f64],
    h1: usize,
    n: usize,
    outputs: &mut [f64],
) {
    for ((block, h), out) in rows
        .chunks_exact(h1 + 1)
        .zip(hidden.chunks_exact(h1))
        .zip(outputs.chunks_exact_mut(n))
    {
        let (w, bias) = block.split_at(h1);
        let mut acc = bias[0];
        for (hi, row) in h.iter().zip(w) {
            let a = relu(*hi);
            for (o, wv) in acc.iter_mut().zip(row) {
                *o += a * wv;
            }
        }
        out.copy_from_slice(&acc[..n]);
    }
}

multiversion! {
    /// K one-layer networks on their own inputs: `outputs[k]` (`n` values) = bias_k +
    /// relu(`hidden[k]`) W_k^T, for `hidden` `[K, h1]` and `rows` holding, per network, its
    /// `h1` rows of W^T and then its bias, each padded with zeros to [`OUT_LANES`]. Each output
    /// is the bias plus the products added in order of the hidden unit, rounded at every step
    /// (no fused multiply-add), so the result is that of the plain loop at any vector width.
    pub(crate) fn output_layers(
        rows: &[[f64; OUT_LANES]],
        hidden: &[f64],
        h1: usize,
        n: usize,
        outputs: &mut [f64],
    ) => output_layers_body;
}

multiversion! {
    /// Inference of `rows` samples: `x` is `[rows, n_in]`, `y` is `[rows, n_out]`, `bufs`
    /// holds two buffers of `rows * max hidden width`, `pack` `PANEL_ROWS * max width` values.
    pub(crate) fn infer(
        layers: &[Layer],
        params: &[f64],
        x: &[f64],
        rows: usize,
        bufs: &mut [f64],
        pack: &mut [f64],
        y: &mut [f64],
    ) => infer_body;
}

#[inline(always)]
fn forward_backward_body(
    layers: &[Layer],
    params: &[f64],
    acts: &mut [f64],
    act_off: &[usize],
    target: &[f64],
    rows: usize,
    dz_a: &mut [f64],
    dz_b: &mut [f64],
    grads: &mut [f64],
    pack: &mut [f64],
) -> f64 {
    let last = layers.len() - 1;
    // Forward, keeping every activation: region l of `acts` is the input of layer l.
    for (l, ly) in layers.iter().enumerate() {
        let (head, tail) = acts.split_at_mut(act_off[l + 1]);
        let src = &head[act_off[l]..act_off[l] + rows * ly.n_in];
        let dst = &mut tail[..rows * ly.n_out];
        layer_forward(
            src,
            ly.n_in,
            &params[ly.w..ly.w + ly.n_in * ly.n_out],
            &params[ly.b..ly.b + ly.n_out],
            dst,
            ly.n_out,
            l != last,
            pack,
        );
    }
    // MSE with PyTorch's mean reduction over every element, so learning rates carry over.
    let n_out = layers[last].n_out;
    let count = rows * n_out;
    let out = &acts[act_off[last + 1]..act_off[last + 1] + count];
    let scale = 2.0 / count as f64;
    let mut loss = 0.0;
    for k in 0..count {
        let e = out[k] - target[k];
        loss += e * e;
        dz_a[k] = scale * e;
    }
    let loss = loss / count as f64;
    // Backward: dz_a holds dL/dz of the current layer, dz_b receives that of the previous.
    let (mut cur, mut prev) = (dz_a, dz_b);
    for (l, ly) in layers.iter().enumerate().rev() {
        let a = &acts[act_off[l]..act_off[l] + rows * ly.n_in];
        let (gw_all, gb_all) = grads.split_at_mut(ly.b);
        layer_grad_params(
            a,
            ly.n_in,
            &cur[..rows * ly.n_out],
            ly.n_out,
            rows,
            &mut gw_all[ly.w..ly.w + ly.n_in * ly.n_out],
            &mut gb_all[..ly.n_out],
        );
        if l > 0 {
            layer_grad_input(
                &params[ly.w..ly.w + ly.n_in * ly.n_out],
                ly.n_in,
                ly.n_out,
                &cur[..rows * ly.n_out],
                rows,
                a,
                &mut prev[..rows * ly.n_in],
            );
            std::mem::swap(&mut cur, &mut prev);
        }
    }
    loss
}

multiversion! {
    /// Forward and backward pass of one batch: the loss (mean squared error over every
    /// output element) and the gradient of every parameter into `grads`. `acts` region 0 must
    /// hold the inputs; `target` is `[rows, n_out]`; `pack` holds `PANEL_ROWS * max width` values.
    pub(crate) fn forward_backward(
        layers: &[Layer],
        params: &[f64],
        acts: &mut [f64],
        act_off: &[usize],
        target: &[f64],
        rows: usize,
        dz_a: &mut [f64],
        dz_b: &mut [f64],
        grads: &mut [f64],
        pack: &mut [f64],
    ) -> f64 => forward_backward_body;
}

#[inline(always)]
fn adam_body(
    params: &mut [f64],
    grads: &[f64],
    m: &mut [f64],
    v: &mut [f64],
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    bias_c1: f64,
    bias_c2: f64,
) {
    // PyTorch's (non-fused) Adam: p -= lr / bc1 * m / (sqrt(v) / sqrt(bc2) + eps).
    let step = lr / bias_c1;
    let inv_sqrt_bc2 = 1.0 / bias_c2.sqrt();
    let (b1c, b2c) = (1.0 - beta1, 1.0 - beta2);
    for (((p, &g), mk), vk) in params
        .iter_mut()
        .zip(grads)
        .zip(m.iter_mut())
        .zip(v.iter_mut())
    {
        *mk = beta1 * *mk + b1c * g;
        *vk = beta2 * *vk + b2c * (g * g);
        *p -= step * *mk / (vk.sqrt() * inv_sqrt_bc2 + eps);
    }
}

multiversion! {
    /// One Adam update with bias corrections `bias_c1 = 1 - beta1^t`, `bias_c2 = 1 - beta2^t`.
    pub(crate) fn adam(
        params: &mut [f64],
        grads: &[f64],
        m: &mut [f64],
        v: &mut [f64],
        lr: f64,
        beta1: f64,
        beta2: f64,
        eps: f64,
        bias_c1: f64,
        bias_c2: f64,
    ) => adam_body;
}

#[inline(always)]
fn sgd_body(params: &mut [f64], grads: &[f64], velocity: &mut [f64], lr: f64, momentum: f64) {
    // PyTorch's SGD: buf = momentum * buf + g; p -= lr * buf (buf = g when momentum = 0).
    for ((p, &g), b) in params.iter_mut().zip(grads).zip(velocity.iter_mut()) {
        *b = momentum * *b + g;
        *p -= lr * *b;
    }
}

multiversion! {
    /// One SGD update with (optional) momentum.
    pub(crate) fn sgd(params: &mut [f64], grads: &[f64], velocity: &mut [f64], lr: f64, momentum: f64) => sgd_body;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mlp;

    /// Inference and SGD, which the training test (`tests/simd_paths.rs`) does not run in both
    /// versions: the same bits from each.
    #[test]
    fn inference_and_sgd_agree_bit_for_bit_in_both_versions() {
        let mlp = Mlp::new(&[5, 19, 13, 3], 3).unwrap();
        let rows = 37;
        let x: Vec<f64> = (0..rows * 5).map(|k| (k as f64 * 0.61).sin()).collect();
        let widest = 19;
        let run = |simd: Simd| {
            let mut bufs = vec![0.0; 2 * rows * mlp.max_hidden()];
            let mut pack = vec![0.0; PANEL_ROWS * widest];
            let mut y = vec![0.0; rows * 3];
            infer(
                simd,
                mlp.layers(),
                mlp.params(),
                &x,
                rows,
                &mut bufs,
                &mut pack,
                &mut y,
            );
            let mut params = mlp.params().to_vec();
            let grads: Vec<f64> = (0..params.len()).map(|k| (k as f64 * 0.37).cos()).collect();
            let mut velocity = vec![0.1; params.len()];
            sgd(simd, &mut params, &grads, &mut velocity, 1e-2, 0.9);
            y.iter()
                .chain(&params)
                .chain(&velocity)
                .map(|v| v.to_bits())
                .collect::<Vec<u64>>()
        };
        assert_eq!(run(Simd::Auto), run(Simd::Baseline));
    }
}
