//! A chain of fused layers (the trunk, a head) as one candle node with a hand-written
//! backward.
//!
//! One [`linear_act`] node per layer leaves candle's autodiff three
//! costs per layer that have nothing to do with the arithmetic: its gradient store seeds every
//! input's gradient with `zeros_like` and then `add`s the layer's contribution (two more
//! passes over an `[N,256]` tensor and two more allocations, ~100 MB each at 100K points),
//! the activation's derivative is a pass of its own, and every intermediate is a fresh
//! allocation (the kernel zeroing fresh pages was a quarter of a 100K-point forward and
//! backward). [`linear_chain`] runs the whole chain as one `CustomOp3`:
//!
//! - **arguments**: the input x `[N,in]`, the first layer's bias `[out₀]` (so that a head's
//!   folded codes, `b₀ + W_z·z`, stay in candle's graph and get their gradients there) and
//!   every other parameter flattened into one vector (`W₀, W₁, b₁, W₂, b₂, …`; a
//!   `Tensor::cat` of the variables, so their gradients come back through candle's `cat`
//!   and `reshape` backward, which touch only the 0.7M parameters);
//! - **forward**: rows in fixed blocks, each task filling its block with the bias rows,
//!   running a one-thread gemm onto it and applying the activation while the block is in
//!   cache; the hidden outputs are kept in the node for the backward, or, when no argument
//!   needs a gradient, two buffers are reused from layer to layer;
//! - **backward**: from the top, dz = g·act′(y) with the bias gradient summed in the same
//!   pass, dW = dzᵀ·x as partial products over fixed row chunks added in chunk order, and
//!   g ← dz·W by row blocks with the layer below's act′ and bias sums in the same task, into
//!   the other of two reused buffers: one allocation per chain instead of several per layer,
//!   and candle's accumulation only at the chain's input. Every sum runs over blocks fixed by
//!   the row count, so no result depends on the thread count.
//!
//! On devices other than the CPU, or for dtypes other than f32/f64, it is the per-layer ops.
//! Tests: value and every gradient against the per-layer ops (f64, every activation, the input
//! trained or not), and the whole network against finite differences (network.rs).

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp3, Layout, Shape, Storage, Tensor, WithDType};
use rayon::prelude::*;

use super::ops::{fast_tanh_f32, linear_act, Act};

/// One layer of a chain: y = act(x·Wᵀ + b), W `[out,in]` (PyTorch's layout), b `[out]`.
#[derive(Debug, Clone, Copy)]
pub struct ChainLayer<'a> {
    /// The weight `[out,in]`.
    pub weight: &'a Tensor,
    /// The bias `[out]`.
    pub bias: &'a Tensor,
    /// The activation after it.
    pub act: Act,
}

/// Rows per task of a layer's forward and of its input gradient: fixed (so that no result
/// depends on the thread count), a multiple of [`GRAD_ROWS`], and small enough that a block
/// of a 256-wide layer (256 KiB in f32) stays in a core's L2 cache between its gemm and its
/// activation. Splitting rows over one-thread gemm calls measured faster than gemm's own
/// threading on two cores (10K × 256 × 256: 154–198 against 126–164 GFLOP/s).
const ROWS: usize = 256;

/// Rows per task of the activation-gradient pass; fixed, so that the bias gradient's column
/// sums are added in the same order whatever the number of threads (reproducible training).
const GRAD_ROWS: usize = 128;

/// The float types the chain runs in, with their activations.
trait Float: WithDType + Default {
    fn act(a: Act, v: Self) -> Self;
    /// g·act′ from the activation's output y.
    #[inline(always)]
    fn dact(a: Act, g: Self, y: Self) -> Self {
        match a {
            Act::Identity => g,
            Act::Relu => {
                if y > Self::zero() {
                    g
                } else {
                    Self::zero()
                }
            }
            Act::Tanh => g * (Self::one() - y * y),
        }
    }
}

impl Float for f32 {
    #[inline(always)]
    fn act(a: Act, v: f32) -> f32 {
        match a {
            Act::Identity => v,
            Act::Relu => v.max(0.0),
            Act::Tanh => fast_tanh_f32(v),
        }
    }
}

impl Float for f64 {
    #[inline(always)]
    fn act(a: Act, v: f64) -> f64 {
        match a {
            Act::Identity => v,
            Act::Relu => v.max(0.0),
            Act::Tanh => v.tanh(),
        }
    }
}

/// The shapes of a chain and where each parameter sits in the flattened vector.
#[derive(Debug, Clone)]
struct Plan {
    /// (in, out, act) per layer.
    layers: Vec<(usize, usize, Act)>,
    /// The first layer's product x·W₀ᵀ is the input itself (in₀ = out₀, no W₀): the chain
    /// starts at act(x + b₀) ([`prepared_chain`]).
    given: bool,
}

impl Plan {
    /// Offset of layer i's weight and of its bias (layer 0's bias is an argument of its own).
    fn offsets(&self) -> Vec<(usize, Option<usize>)> {
        let mut at = 0;
        let mut out = Vec::with_capacity(self.layers.len());
        for (i, &(inp, o, _)) in self.layers.iter().enumerate() {
            let w = at;
            at += self.weight_len(i, inp, o);
            let b = if i == 0 {
                None
            } else {
                at += o;
                Some(at - o)
            };
            out.push((w, b));
        }
        out
    }

    fn params(&self) -> usize {
        self.layers
            .iter()
            .enumerate()
            .map(|(i, &(inp, o, _))| self.weight_len(i, inp, o) + if i == 0 { 0 } else { o })
            .sum()
    }

    /// The length of layer i's weight in the flattened parameters (0 for a given product).
    fn weight_len(&self, i: usize, inp: usize, out: usize) -> usize {
        if i == 0 && self.given {
            0
        } else {
            inp * out
        }
    }

    /// The widest layer input or output.
    fn widest(&self) -> usize {
        self.layers.iter().map(|&(i, o, _)| i.max(o)).max().unwrap_or(0)
    }
}

/// dst `[m,n]` (row-major, row stride `dst_rs`) = (read ? dst : 0) + lhs·rhs, with lhs and rhs
/// given by their (column stride, row stride).
///
/// # Safety
/// Every index the strides reach must be inside the slices' allocations.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_into<T: Float>(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [T],
    dst_rs: usize,
    read: bool,
    lhs: &[T],
    (lhs_cs, lhs_rs): (usize, usize),
    rhs: &[T],
    (rhs_cs, rhs_rs): (usize, usize),
    par: gemm::Parallelism,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !read {
            dst.iter_mut().for_each(|v| *v = T::zero());
        }
        return;
    }
    gemm::gemm(
        m,
        n,
        k,
        dst.as_mut_ptr(),
        1,
        dst_rs as isize,
        read,
        lhs.as_ptr(),
        lhs_cs as isize,
        lhs_rs as isize,
        rhs.as_ptr(),
        rhs_cs as isize,
        rhs_rs as isize,
        T::one(),
        T::one(),
        false,
        false,
        false,
        par,
    )
}

/// y `[n,out]` = act(x·Wᵀ + b) into `y` (exactly n·out long), by row blocks: each task fills
/// its block with the bias rows, runs a one-thread gemm onto it and applies the activation
/// while the block is still in cache.
#[allow(clippy::too_many_arguments)]
fn layer_into<T: Float>(y: &mut [T], x: &[T], w: &[T], b: &[T], inp: usize, out: usize, act: Act) {
    y.par_chunks_mut(ROWS * out).zip(x.par_chunks(ROWS * inp)).for_each(|(yb, xb)| {
        let r = xb.len() / inp;
        for row in yb.chunks_mut(out) {
            row.copy_from_slice(b);
        }
        // SAFETY: yb is r×out, xb r×inp, W out×inp read as Wᵀ (column stride inp, row stride 1).
        unsafe { gemm_into(r, out, inp, yb, out, true, xb, (1, inp), w, (inp, 1), gemm::Parallelism::None) };
        if !matches!(act, Act::Identity) {
            yb.iter_mut().for_each(|v| *v = T::act(act, *v));
        }
    });
}

/// y `[n,out]` = act(x + b) into `y` (x `[n,out]`), by row blocks: a layer whose product
/// x·Wᵀ is given ([`prepared_chain`]).
fn bias_act_into<T: Float>(y: &mut [T], x: &[T], b: &[T], out: usize, act: Act) {
    y.par_chunks_mut(ROWS * out).zip(x.par_chunks(ROWS * out)).for_each(|(yb, xb)| {
        for (row, xr) in yb.chunks_mut(out).zip(xb.chunks(out)) {
            for ((v, &x), &b) in row.iter_mut().zip(xr).zip(b) {
                *v = T::act(act, x + b);
            }
        }
    });
}

/// dz = dz·act′(y) in place over a block of rows, with the column sums of each
/// [`GRAD_ROWS`] rows (in order: the bias gradient's partial sums).
fn act_grad_rows<T: Float>(dz: &mut [T], y: &[T], m: usize, act: Act) -> Vec<Vec<T>> {
    dz.chunks_mut(GRAD_ROWS * m)
        .zip(y.chunks(GRAD_ROWS * m))
        .map(|(d, y)| {
            let mut sum = vec![T::zero(); m];
            for (dr, yr) in d.chunks_mut(m).zip(y.chunks(m)) {
                for j in 0..m {
                    let v = T::dact(act, dr[j], yr[j]);
                    dr[j] = v;
                    sum[j] += v;
                }
            }
            sum
        })
        .collect()
}

/// The bias gradient: the partial column sums of `m` columns added in order.
fn sum_partials<T: Float>(partial: Vec<Vec<T>>, m: usize) -> Vec<T> {
    let mut db = vec![T::zero(); m];
    for p in partial {
        db.iter_mut().zip(p).for_each(|(a, b)| *a += b);
    }
    db
}

/// The forward: the output `[n, out_last]` and, with `keep`, every hidden output.
fn forward<T: Float>(plan: &Plan, x: &[T], b0: &[T], p: &[T], n: usize, keep: bool) -> (Vec<T>, Vec<Vec<T>>) {
    let offsets = plan.offsets();
    let last = plan.layers.len() - 1;
    let mut saved: Vec<Vec<T>> = Vec::new();
    // Without `keep`, two buffers reused from layer to layer (the output gets its own).
    let mut spare: [Vec<T>; 2] = [Vec::new(), Vec::new()];
    let mut input: Option<usize> = None; // which spare holds the current input (None: x or saved)
    for (i, &(inp, out, act)) in plan.layers.iter().enumerate() {
        let (wo, bo) = offsets[i];
        let w = if i == 0 && plan.given { &p[..0] } else { &p[wo..wo + inp * out] };
        let b = match bo {
            Some(bo) => &p[bo..bo + out],
            None => b0,
        };
        let mut y = if i == last || keep {
            vec![T::zero(); n * out]
        } else {
            let k = input.map_or(0, |k| 1 - k);
            let mut buf = std::mem::take(&mut spare[k]);
            buf.resize(n * out, T::zero());
            buf
        };
        {
            let xin: &[T] = match (i, input) {
                (0, _) => x,
                (_, Some(k)) => &spare[k],
                (_, None) => &saved[i - 1],
            };
            if i == 0 && plan.given {
                bias_act_into(&mut y, xin, b, out, act);
            } else {
                layer_into(&mut y, xin, w, b, inp, out, act);
            }
        }
        if i == last {
            return (y, saved);
        }
        if keep {
            saved.push(y);
        } else {
            let k = input.map_or(0, |k| 1 - k);
            spare[k] = y;
            input = Some(k);
        }
    }
    unreachable!("a chain has at least one layer")
}

/// What the backward gives: dx `[n,in₀]`, db₀ `[out₀]`, the flattened parameters' gradient.
type Grads<T> = (Option<Vec<T>>, Option<Vec<T>>, Option<Vec<T>>);

/// Most row chunks a weight gradient is split into, and the fewest rows per chunk.
const DW_CHUNKS: usize = 16;
const DW_MIN_ROWS: usize = 512;

/// Elements per task of the partial-sum pass.
const CHUNK_SUM: usize = 1 << 14;

/// dW `[out,inp]` = dzᵀ·x over n rows, as partial products over row chunks (one-thread gemm
/// each, in parallel) added in chunk order. The chunks depend on n only, so the result does
/// not depend on the thread count. gemm's own threading of this shape (a 256 × 256 output
/// summed over 10⁴–10⁵ rows) ran at 68–108 GFLOP/s on two cores against 120–142 split by rows.
fn weight_grad<T: Float>(dst: &mut [T], dz: &[T], x: &[T], n: usize, out: usize, inp: usize) {
    let chunks = n.div_ceil(DW_MIN_ROWS).clamp(1, DW_CHUNKS);
    let rows = n.div_ceil(chunks).max(1);
    // dzᵀ(r,k) = dz[k·out + r]: column stride out, row stride 1.
    if chunks == 1 {
        // SAFETY: dz is n×out, x n×inp, dst out×inp.
        unsafe {
            gemm_into(out, inp, n, dst, inp, false, dz, (out, 1), x, (1, inp), gemm::Parallelism::None)
        };
        return;
    }
    let parts: Vec<Vec<T>> = dz
        .par_chunks(rows * out)
        .zip(x.par_chunks(rows * inp))
        .map(|(d, xb)| {
            let r = xb.len() / inp;
            let mut part = vec![T::zero(); out * inp];
            // SAFETY: d is r×out, xb r×inp, part out×inp.
            unsafe {
                gemm_into(
                    out,
                    inp,
                    r,
                    &mut part,
                    inp,
                    false,
                    d,
                    (out, 1),
                    xb,
                    (1, inp),
                    gemm::Parallelism::None,
                )
            };
            part
        })
        .collect();
    dst.par_chunks_mut(CHUNK_SUM).enumerate().for_each(|(c, d)| {
        let at = c * CHUNK_SUM;
        for (j, v) in d.iter_mut().enumerate() {
            let mut sum = T::zero();
            for p in &parts {
                sum += p[at + j];
            }
            *v = sum;
        }
    });
}

/// The backward from the output gradient `g` `[n, out_last]`.
#[allow(clippy::too_many_arguments)]
fn backward<T: Float>(
    plan: &Plan,
    x: &[T],
    p: &[T],
    saved: &[&[T]],
    y_last: &[T],
    g: &[T],
    n: usize,
    want: (bool, bool, bool),
) -> Grads<T> {
    let (want_dx, want_db0, want_dp) = want;
    let offsets = plan.offsets();
    let widest = plan.widest();
    let mut dp = if want_dp { vec![T::zero(); plan.params()] } else { Vec::new() };
    let mut db0 = None;
    // Two buffers, n × widest each: dz of this layer in one, g of the layer below into the other.
    let mut cur = vec![T::zero(); n * widest];
    let mut next = vec![T::zero(); n * widest];
    let layers = plan.layers.len();
    let (_, out_last, act_last) = plan.layers[layers - 1];
    // The top layer's dz = g·act′(y), from a copy of g, by row blocks as below.
    let top = &mut cur[..n * out_last];
    top.copy_from_slice(g);
    let partial: Vec<Vec<T>> = top
        .par_chunks_mut(ROWS * out_last)
        .zip(y_last.par_chunks(ROWS * out_last))
        .flat_map_iter(|(d, y)| act_grad_rows(d, y, out_last, act_last))
        .collect();
    let mut db = sum_partials(partial, out_last);
    for i in (0..layers).rev() {
        let (inp, out, _) = plan.layers[i];
        let dz = &cur[..n * out];
        let (wo, bo) = offsets[i];
        match bo {
            Some(bo) => {
                if want_dp {
                    dp[bo..bo + out].copy_from_slice(&db);
                }
            }
            None => db0 = Some(std::mem::take(&mut db)),
        }
        if i == 0 && plan.given {
            // The input is the layer's product: its gradient is dz itself.
            if want_dx {
                next[..n * inp].copy_from_slice(dz);
                std::mem::swap(&mut cur, &mut next);
            }
            continue;
        }
        let xin: &[T] = if i == 0 { x } else { saved[i - 1] };
        if want_dp {
            weight_grad(&mut dp[wo..wo + out * inp], dz, xin, n, out, inp);
        }
        if i > 0 || want_dx {
            // g [n,inp] = dz·W (W [out,inp] row-major) by row blocks, and in the same task the
            // layer below's dz = g·act′(y) and its bias-gradient partial sums.
            let w = &p[wo..wo + out * inp];
            let below = (i > 0).then(|| (plan.layers[i - 1].2, saved[i - 1]));
            let partial: Vec<Vec<T>> = next[..n * inp]
                .par_chunks_mut(ROWS * inp)
                .zip(dz.par_chunks(ROWS * out))
                .enumerate()
                .map(|(k, (gb, dzb))| {
                    let r = dzb.len() / out;
                    // SAFETY: dzb is r×out, W out×inp, gb r×inp.
                    unsafe {
                        gemm_into(
                            r,
                            inp,
                            out,
                            gb,
                            inp,
                            false,
                            dzb,
                            (1, out),
                            w,
                            (1, inp),
                            gemm::Parallelism::None,
                        )
                    };
                    match below {
                        Some((act, y)) => {
                            let yb = &y[k * ROWS * inp..k * ROWS * inp + r * inp];
                            act_grad_rows(gb, yb, inp, act)
                        }
                        None => Vec::new(),
                    }
                })
                .flatten()
                .collect();
            if i > 0 {
                db = sum_partials(partial, inp);
            }
            std::mem::swap(&mut cur, &mut next);
        }
    }
    let dx = if want_dx {
        let inp = plan.layers[0].0;
        cur.truncate(n * inp);
        Some(cur)
    } else {
        None
    };
    (dx, if want_db0 { db0 } else { None }, if want_dp { Some(dp) } else { None })
}

struct Chain {
    plan: Plan,
    /// Keep the hidden outputs for the backward (some argument needs a gradient).
    keep: bool,
    saved: Mutex<Vec<CpuStorage>>,
}

fn slice<'a, T: WithDType>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [T]> {
    let data = T::cpu_storage_as_slice(s)?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => candle_core::bail!("linear-chain: {what} must be contiguous"),
    }
}

impl Chain {
    fn fwd<T: Float>(
        &self,
        x: (&CpuStorage, &Layout),
        b0: (&CpuStorage, &Layout),
        p: (&CpuStorage, &Layout),
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, inp) = x.1.shape().dims2()?;
        let (in0, out0, _) = self.plan.layers[0];
        if inp != in0 || b0.1.shape().elem_count() != out0 || p.1.shape().elem_count() != self.plan.params() {
            candle_core::bail!(
                "linear-chain: x {:?}, first bias {:?} and parameters {:?} do not fit the chain {:?}",
                x.1.dims(),
                b0.1.dims(),
                p.1.dims(),
                self.plan.layers
            );
        }
        let (xs, bs, ps) =
            (slice::<T>(x.0, x.1, "x")?, slice::<T>(b0.0, b0.1, "bias")?, slice::<T>(p.0, p.1, "params")?);
        let (y, saved) = forward(&self.plan, xs, bs, ps, n, self.keep);
        if self.keep {
            *self.saved.lock().expect("the chain's saved outputs") =
                saved.into_iter().map(T::to_cpu_storage_owned).collect();
        }
        let out = self.plan.layers.last().expect("a layer").1;
        Ok((T::to_cpu_storage_owned(y), Shape::from((n, out))))
    }

    fn bwd_typed<T: Float>(
        &self,
        x: &Tensor,
        b0: &Tensor,
        p: &Tensor,
        res: &Tensor,
        g: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let g = g.contiguous()?;
        let n = x.dim(0)?;
        let (xs, xl) = x.storage_and_layout();
        let (ps, pl) = p.storage_and_layout();
        let (rs, rl) = res.storage_and_layout();
        let (gs, gl) = g.storage_and_layout();
        let (Storage::Cpu(xc), Storage::Cpu(pc), Storage::Cpu(rc), Storage::Cpu(gc)) =
            (&*xs, &*ps, &*rs, &*gs)
        else {
            candle_core::bail!("linear-chain: the backward runs on the CPU only")
        };
        let saved = self.saved.lock().expect("the chain's saved outputs");
        let saved: Vec<&[T]> =
            saved.iter().map(T::cpu_storage_as_slice).collect::<candle_core::Result<_>>()?;
        let want = (x.track_op(), b0.track_op(), p.track_op());
        let (dx, db0, dp) = backward(
            &self.plan,
            slice::<T>(xc, xl, "x")?,
            slice::<T>(pc, pl, "params")?,
            &saved,
            slice::<T>(rc, rl, "output")?,
            slice::<T>(gc, gl, "gradient")?,
            n,
            want,
        );
        let dev = x.device();
        let (in0, out0, _) = self.plan.layers[0];
        Ok((
            dx.map(|v| Tensor::from_vec(v, (n, in0), dev)).transpose()?,
            db0.map(|v| Tensor::from_vec(v, out0, dev)).transpose()?,
            dp.map(|v| Tensor::from_vec(v, self.plan.params(), dev)).transpose()?,
        ))
    }
}

impl CustomOp3 for Chain {
    fn name(&self) -> &'static str {
        "linear-chain"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        match (s1, s2, s3) {
            (CpuStorage::F32(_), CpuStorage::F32(_), CpuStorage::F32(_)) => {
                self.fwd::<f32>((s1, l1), (s2, l2), (s3, l3))
            }
            (CpuStorage::F64(_), CpuStorage::F64(_), CpuStorage::F64(_)) => {
                self.fwd::<f64>((s1, l1), (s2, l2), (s3, l3))
            }
            _ => candle_core::bail!("linear-chain: want three f32 or three f64 tensors"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        b0: &Tensor,
        p: &Tensor,
        res: &Tensor,
        g: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        match x.dtype() {
            candle_core::DType::F32 => self.bwd_typed::<f32>(x, b0, p, res, g),
            candle_core::DType::F64 => self.bwd_typed::<f64>(x, b0, p, res, g),
            d => candle_core::bail!("linear-chain: unsupported dtype {d:?}"),
        }
    }
}

/// The layers applied in turn to x `[N,in]`, differentiable in x, every weight and every bias:
/// one node on the CPU in f32/f64 (module doc), the per-layer [`linear_act`] elsewhere.
pub fn linear_chain(x: &Tensor, layers: &[ChainLayer<'_>]) -> candle_core::Result<Tensor> {
    let Some(first) = layers.first() else { return Ok(x.clone()) };
    let dtype = x.dtype();
    let cpu = x.device().is_cpu() && matches!(dtype, candle_core::DType::F32 | candle_core::DType::F64);
    let same = layers.iter().all(|l| l.weight.dtype() == dtype && l.bias.dtype() == dtype);
    if !cpu || !same || x.rank() != 2 {
        let mut h = x.clone();
        for l in layers {
            h = linear_act(&h, l.weight, l.bias, l.act)?;
        }
        return Ok(h);
    }
    chain_op(x, first.bias, None, layers)
}

/// A chain whose first layer's product is given: act₀(`pre` + `bias`) `pre` `[N,out₀]`,
/// then `rest` as [`linear_chain`] — a head run at many codes on the same points, whose
/// first-layer product g·W_gᵀ is computed once ([`super::network::Network::prepare`]).
/// Differentiable in `pre`, `bias` and every weight of `rest`.
pub fn prepared_chain(
    pre: &Tensor,
    bias: &Tensor,
    act: Act,
    rest: &[ChainLayer<'_>],
) -> candle_core::Result<Tensor> {
    let dtype = pre.dtype();
    let cpu = pre.device().is_cpu() && matches!(dtype, candle_core::DType::F32 | candle_core::DType::F64);
    let same =
        bias.dtype() == dtype && rest.iter().all(|l| l.weight.dtype() == dtype && l.bias.dtype() == dtype);
    if !cpu || !same || pre.rank() != 2 {
        let h = pre.broadcast_add(bias)?;
        let mut h = match act {
            Act::Identity => h,
            Act::Relu => h.relu()?,
            Act::Tanh => super::ops::tanh(&h)?,
        };
        for l in rest {
            h = linear_act(&h, l.weight, l.bias, l.act)?;
        }
        return Ok(h);
    }
    let out0 = pre.dim(1)?;
    if bias.dims1()? != out0 || out0 == 0 {
        candle_core::bail!(
            "prepared chain: a product {:?} and a first bias {:?} (want [N,out] and [out], out above 0)",
            pre.dims(),
            bias.dims()
        );
    }
    chain_op(pre, bias, Some(act), rest)
}

/// The chain as one node: with `given` the input is the first layer's product (act given),
/// `layers` the rest; else `layers` are all the layers, `b0` the first's bias.
fn chain_op(
    x: &Tensor,
    b0: &Tensor,
    given: Option<Act>,
    layers: &[ChainLayer<'_>],
) -> candle_core::Result<Tensor> {
    let mut plan = Vec::with_capacity(layers.len() + 1);
    let mut parts = Vec::with_capacity(2 * layers.len());
    let mut width = x.dim(1)?;
    if let Some(act) = given {
        plan.push((width, width, act));
    }
    for (i, l) in layers.iter().enumerate() {
        let (out, inp) = l.weight.dims2()?;
        if inp != width || l.bias.dims1()? != out || inp == 0 || out == 0 {
            candle_core::bail!(
                "linear-chain: layer {i} has weight {:?} and bias {:?} after an input of width {width} \
                 (want [out,{width}] and [out], out and the width above 0)",
                l.weight.dims(),
                l.bias.dims()
            );
        }
        plan.push((inp, out, l.act));
        parts.push(l.weight.contiguous()?.flatten_all()?);
        if i > 0 || given.is_some() {
            parts.push(l.bias.contiguous()?);
        }
        width = out;
    }
    // A chain with no parameter (a given product alone) still passes a vector.
    let params =
        if parts.is_empty() { Tensor::zeros(0, x.dtype(), x.device())? } else { Tensor::cat(&parts, 0)? };
    let b0 = b0.contiguous()?;
    let x = x.contiguous()?;
    let keep = x.track_op() || b0.track_op() || params.track_op();
    let plan = Plan { layers: plan, given: given.is_some() };
    x.apply_op3(&b0, &params, Chain { plan, keep, saved: Mutex::new(Vec::new()) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use rand::{Rng, SeedableRng};

    fn vars(rng: &mut rand::rngs::StdRng, dims: &[&[usize]]) -> Vec<Var> {
        dims.iter()
            .map(|d| {
                let v: Vec<f64> = (0..d.iter().product()).map(|_| rng.random_range(-0.8..0.8)).collect();
                Var::from_vec(v, *d, &Device::Cpu).unwrap()
            })
            .collect()
    }

    /// The widths of a 3-layer chain (7 → 9 → 5 → 4) and its variables, random: the input
    /// `[n,7]`, then each layer's weight and bias.
    fn three_layers(rng: &mut rand::rngs::StdRng, n: usize) -> ([usize; 4], Vec<Var>) {
        let widths = [7usize, 9, 5, 4];
        let mut dims: Vec<Vec<usize>> = vec![vec![n, widths[0]]];
        for k in 0..3 {
            dims.push(vec![widths[k + 1], widths[k]]);
            dims.push(vec![widths[k + 1]]);
        }
        let dims_ref: Vec<&[usize]> = dims.iter().map(|d| d.as_slice()).collect();
        (widths, vars(rng, &dims_ref))
    }

    /// Value and every gradient of a 3-layer chain equal the per-layer ops', f64, each
    /// activation, with the input trained or constant; N = 300 (a full and a partial row
    /// block, one weight-gradient chunk) and N = 1300 (six row blocks, three chunks).
    #[test]
    fn chain_value_and_gradients_equal_the_per_layer_ops() {
        for n in [300usize, 1300] {
            chain_matches_per_layer(n);
        }
    }

    fn chain_matches_per_layer(n: usize) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11 + n as u64);
        let (widths, v) = three_layers(&mut rng, n);
        let r = vars(&mut rng, &[&[n, widths[3]]])[0].as_tensor().detach();
        for act in [Act::Identity, Act::Relu, Act::Tanh] {
            for x_trained in [true, false] {
                let x = if x_trained { v[0].as_tensor().clone() } else { v[0].as_tensor().detach() };
                let acts = [act, act, Act::Tanh];
                let layers: Vec<ChainLayer> = (0..3)
                    .map(|k| ChainLayer {
                        weight: v[1 + 2 * k].as_tensor(),
                        bias: v[2 + 2 * k].as_tensor(),
                        act: acts[k],
                    })
                    .collect();
                let run = |chained: bool| {
                    let y = if chained {
                        linear_chain(&x, &layers).unwrap()
                    } else {
                        let mut h = x.clone();
                        for l in &layers {
                            h = linear_act(&h, l.weight, l.bias, l.act).unwrap();
                        }
                        h
                    };
                    let grads = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
                    let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                    let mut all = flat(&y);
                    for (k, var) in v.iter().enumerate() {
                        match grads.get(var.as_tensor()) {
                            Some(g) => all.extend(flat(g)),
                            None => assert!(k == 0 && !x_trained, "no gradient for argument {k}"),
                        }
                    }
                    all
                };
                let (ours, theirs) = (run(true), run(false));
                assert_eq!(ours.len(), theirs.len());
                for (a, b) in ours.iter().zip(&theirs) {
                    assert!(
                        (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                        "{act:?}, x trained {x_trained}: {a} vs {b}"
                    );
                }
            }
        }
    }

    /// A chain whose first product is given equals the chain with that layer in it: value and
    /// the gradients of the given product, the first bias and every later parameter, f64,
    /// each activation, N = 300 and 1300; a given product alone (no later layer) too.
    #[test]
    fn prepared_chain_equals_the_chain_with_its_first_layer() {
        for n in [300usize, 1300] {
            let mut rng = rand::rngs::StdRng::seed_from_u64(41 + n as u64);
            let (widths, v) = three_layers(&mut rng, n);
            let x = v[0].as_tensor().detach();
            for act in [Act::Identity, Act::Relu, Act::Tanh] {
                for depth in [1usize, 3] {
                    let acts = [act, act, Act::Tanh];
                    let layers: Vec<ChainLayer> = (0..depth)
                        .map(|k| ChainLayer {
                            weight: v[1 + 2 * k].as_tensor(),
                            bias: v[2 + 2 * k].as_tensor(),
                            act: acts[k],
                        })
                        .collect();
                    let out = widths[depth];
                    let r = vars(&mut rng, &[&[n, out]])[0].as_tensor().detach();
                    // The product as a variable of its own, so its gradient can be compared with
                    // the first layer's input gradient pulled through W₀.
                    let pre = Var::from_tensor(&x.matmul(&v[1].as_tensor().t().unwrap()).unwrap()).unwrap();
                    let y_given =
                        prepared_chain(pre.as_tensor(), v[2].as_tensor(), act, &layers[1..]).unwrap();
                    let y_whole = linear_chain(&x, &layers).unwrap();
                    let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                    let close = |a: &[f64], b: &[f64], what: &str| {
                        assert_eq!(a.len(), b.len(), "{what}");
                        for (p, q) in a.iter().zip(b) {
                            assert!(
                                (p - q).abs() < 1e-12 * (1.0 + q.abs()),
                                "{act:?} depth {depth} {what}: {p} vs {q}"
                            );
                        }
                    };
                    close(&flat(&y_given), &flat(&y_whole), "value");
                    let gg = (&y_given * &r).unwrap().sum_all().unwrap().backward().unwrap();
                    let gw = (&y_whole * &r).unwrap().sum_all().unwrap().backward().unwrap();
                    for k in 2..1 + 2 * depth {
                        close(
                            &flat(gg.get(v[k].as_tensor()).unwrap()),
                            &flat(gw.get(v[k].as_tensor()).unwrap()),
                            "parameter",
                        );
                    }
                    assert!(gg.get(v[1].as_tensor()).is_none(), "W₀ is not in a prepared chain");
                    // ∂L/∂pre: the first layer's pre-activation gradient, checked by finite
                    // differences on a few entries.
                    let dpre = flat(gg.get(pre.as_tensor()).unwrap());
                    let loss_at = |pre: &Tensor| {
                        let y = prepared_chain(pre, v[2].as_tensor(), act, &layers[1..]).unwrap();
                        (&y * &r).unwrap().sum_all().unwrap().to_scalar::<f64>().unwrap()
                    };
                    let base = flat(pre.as_tensor());
                    for &e in &[0usize, 13, widths[1] * n - 1] {
                        let h = 1e-6;
                        let at = |d: f64| {
                            let mut p = base.clone();
                            p[e] += d;
                            loss_at(&Tensor::from_vec(p, (n, widths[1]), &Device::Cpu).unwrap())
                        };
                        let fd = (at(h) - at(-h)) / (2.0 * h);
                        assert!(
                            (fd - dpre[e]).abs() < 1e-6 * (1.0 + fd.abs()),
                            "{act:?} depth {depth} ∂pre[{e}]: {fd} vs {}",
                            dpre[e]
                        );
                    }
                }
            }
        }
    }

    /// A chain with nothing to train keeps no hidden outputs and gives the same values in f32.
    #[test]
    fn untracked_chain_equals_tracked_in_f32() {
        let dev = Device::Cpu;
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut t = |d: &[usize]| {
            let v: Vec<f32> = (0..d.iter().product()).map(|_| rng.random_range(-0.5f32..0.5)).collect();
            Tensor::from_vec(v, d, &dev).unwrap()
        };
        let (x, w0, b0, w1, b1, w2, b2) =
            (t(&[1000, 63]), t(&[256, 63]), t(&[256]), t(&[256, 256]), t(&[256]), t(&[3, 256]), t(&[3]));
        let layers = [
            ChainLayer { weight: &w0, bias: &b0, act: Act::Tanh },
            ChainLayer { weight: &w1, bias: &b1, act: Act::Tanh },
            ChainLayer { weight: &w2, bias: &b2, act: Act::Tanh },
        ];
        let plain = linear_chain(&x, &layers).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let xv = Var::from_tensor(&x).unwrap();
        let tracked =
            linear_chain(xv.as_tensor(), &layers).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(plain, tracked);
        let mut h = x.clone();
        for l in &layers {
            h = linear_act(&h, l.weight, l.bias, l.act).unwrap();
        }
        assert_eq!(plain, h.flatten_all().unwrap().to_vec1::<f32>().unwrap());
    }
}
