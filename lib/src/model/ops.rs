//! Hand-written CPU kernels for the FIND network, as candle custom ops.
//!
//! candle 0.11.1's CPU `Tensor::tanh` maps every element through scalar libm on one thread
//! (22–45 ms for a `[10000, 256]` tensor, `../shared/reference/rust-deps.md` §3), and its
//! autodiff builds the tanh backward 1 − y² out of three elementwise passes. [`tanh`] is a
//! `CustomOp1` instead:
//!
//! - **f32**: Eigen's rational approximation (`generic_fast_tanh_float`: a degree-13 odd
//!   numerator over a degree-6 even denominator, input clamped to ±7.90531, tanh(x) = x for
//!   |x| < 0.0004), branch-free so that it vectorises, split over rayon for large tensors.
//!   Max |error| against libm's tanh over a dense range including large |x|: see the test
//!   `fast_tanh_f32_is_close_to_libm`: measured 4.1e-7 at x ≈ −5.98, over 2M points in ±10
//!   plus ±20, ±1e4, ±1e30, ±∞, ±f32::MAX and tiny values.
//! - **f64**: libm's `f64::tanh` (exact, so that f64 finite-difference checks of the whole
//!   network hold), split over rayon.
//! - **backward**: g·(1 − y²) from the saved output y, in one fused pass ([`tanh_grad`]).
//! - **other devices or dtypes**: falls back to candle's `Tensor::tanh` (CUDA's is fast).

use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Shape, Tensor};
use rayon::prelude::*;

/// Elements per rayon task: below this a tensor is done on the calling thread.
const CHUNK: usize = 1 << 15;

/// Eigen's `generic_fast_tanh_float` for one f32.
#[inline(always)]
pub fn fast_tanh_f32(a: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A1: f32 = 4.893_524_6e-3;
    const A3: f32 = 6.372_619_3e-4;
    const A5: f32 = 1.485_722_4e-5;
    const A7: f32 = 5.122_297e-8;
    const A9: f32 = -8.604_672e-11;
    const A11: f32 = 2.000_188e-13;
    const A13: f32 = -2.760_768_5e-16;
    const B0: f32 = 4.893_525e-3;
    const B2: f32 = 2.268_434_6e-3;
    const B4: f32 = 1.185_347_1e-4;
    const B6: f32 = 1.198_258_4e-6;
    // clamp keeps NaN as NaN; the whole function is branch-free and vectorises.
    let x = a.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let p = (((((A13 * x2 + A11) * x2 + A9) * x2 + A7) * x2 + A5) * x2 + A3) * x2 + A1;
    let q = ((B6 * x2 + B4) * x2 + B2) * x2 + B0;
    let r = x * p / q;
    if a.abs() < 4e-4 {
        a
    } else {
        r
    }
}

/// Applies `f` to every element of `src` into a new vector, in parallel for large inputs.
fn map<T: Copy + Send + Sync + Default>(src: &[T], f: impl Fn(T) -> T + Sync) -> Vec<T> {
    let mut out = vec![T::default(); src.len()];
    if src.len() <= CHUNK {
        out.iter_mut().zip(src).for_each(|(o, &x)| *o = f(x));
    } else {
        out.par_chunks_mut(CHUNK).zip(src.par_chunks(CHUNK)).for_each(|(o, s)| {
            o.iter_mut().zip(s).for_each(|(o, &x)| *o = f(x));
        });
    }
    out
}

/// Like [`map`] with two inputs of the same length.
fn map2<T: Copy + Send + Sync + Default>(a: &[T], b: &[T], f: impl Fn(T, T) -> T + Sync) -> Vec<T> {
    let mut out = vec![T::default(); a.len()];
    if a.len() <= CHUNK {
        out.iter_mut().zip(a.iter().zip(b)).for_each(|(o, (&x, &y))| *o = f(x, y));
    } else {
        out.par_chunks_mut(CHUNK).zip(a.par_chunks(CHUNK).zip(b.par_chunks(CHUNK))).for_each(
            |(o, (a, b))| {
                o.iter_mut().zip(a.iter().zip(b)).for_each(|(o, (&x, &y))| *o = f(x, y));
            },
        );
    }
    out
}

/// The contiguous slice a layout covers.
fn contiguous<'a, T>(data: &'a [T], layout: &Layout, op: &str) -> candle_core::Result<&'a [T]> {
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => candle_core::bail!("{op}: the input must be contiguous"),
    }
}

struct FastTanh;

impl CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let out = match storage {
            CpuStorage::F32(v) => CpuStorage::F32(map(contiguous(v, layout, self.name())?, fast_tanh_f32)),
            CpuStorage::F64(v) => CpuStorage::F64(map(contiguous(v, layout, self.name())?, f64::tanh)),
            s => candle_core::bail!("fast-tanh: unsupported dtype {:?}", s.dtype()),
        };
        Ok((out, layout.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad_res: &Tensor) -> candle_core::Result<Option<Tensor>> {
        tanh_grad(grad_res, res).map(Some)
    }
}

struct TanhGrad;

impl CustomOp2 for TanhGrad {
    fn name(&self) -> &'static str {
        "tanh-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let n = self.name();
        let out = match (s1, s2) {
            (CpuStorage::F32(g), CpuStorage::F32(y)) => {
                CpuStorage::F32(map2(contiguous(g, l1, n)?, contiguous(y, l2, n)?, |g, y| g * (1.0 - y * y)))
            }
            (CpuStorage::F64(g), CpuStorage::F64(y)) => {
                CpuStorage::F64(map2(contiguous(g, l1, n)?, contiguous(y, l2, n)?, |g, y| g * (1.0 - y * y)))
            }
            _ => candle_core::bail!("tanh-grad: unsupported dtypes {:?}, {:?}", s1.dtype(), s2.dtype()),
        };
        Ok((out, l1.shape().clone()))
    }
}

fn cpu_float(x: &Tensor) -> bool {
    x.device().is_cpu() && matches!(x.dtype(), DType::F32 | DType::F64)
}

/// tanh, differentiable: the fast CPU kernel for f32/f64 on the CPU, `Tensor::tanh` elsewhere.
pub fn tanh(x: &Tensor) -> candle_core::Result<Tensor> {
    if !cpu_float(x) {
        return x.tanh();
    }
    x.contiguous()?.apply_op1(FastTanh)
}

/// g·(1 − y²), the tanh backward from its output y, in one pass (not differentiable).
pub fn tanh_grad(g: &Tensor, y: &Tensor) -> candle_core::Result<Tensor> {
    if !cpu_float(g) || g.dtype() != y.dtype() {
        return g * (1.0 - y.sqr()?)?;
    }
    if g.dims() != y.dims() {
        candle_core::bail!("tanh-grad: gradient {:?} and output {:?} differ in shape", g.dims(), y.dims());
    }
    g.contiguous()?.apply_op2_no_bwd(&y.contiguous()?, &TanhGrad)
}

/// The activation fused into [`linear_act`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Act {
    /// No activation: x·Wᵀ + b.
    Identity,
    /// max(0, ·).
    Relu,
    /// tanh (the fast f32 kernel, libm in f64).
    Tanh,
}

struct LinearAct(Act);

/// y = act(x·Wᵀ + b) for contiguous x `[N,in]`, W `[out,in]`, b `[out]`, on one gemm call
/// whose destination starts as the bias rows; then the activation in place.
fn linear_act_cpu<T>(
    x: &[T],
    w: &[T],
    b: &[T],
    n: usize,
    inp: usize,
    out: usize,
    f: impl Fn(T) -> T + Sync,
) -> Vec<T>
where
    T: Copy + Send + Sync + Default + 'static + num_one::One,
{
    let mut y = vec![T::default(); n * out];
    if out > 0 {
        y.par_chunks_mut(out * 64).for_each(|rows| {
            for row in rows.chunks_mut(out) {
                row.copy_from_slice(b);
            }
        });
    }
    let threads = candle_core::utils::get_num_threads();
    let par = if threads > 1 { gemm::Parallelism::Rayon(threads) } else { gemm::Parallelism::None };
    if n > 0 && out > 0 && inp > 0 {
        // SAFETY: y is n×out row-major, x n×inp row-major, W out×inp row-major read as Wᵀ
        // (inp×out with row stride 1 and column stride inp); the slices have exactly these sizes.
        unsafe {
            gemm::gemm(
                n,
                out,
                inp,
                y.as_mut_ptr(),
                1,
                out as isize,
                true,
                x.as_ptr(),
                1,
                inp as isize,
                w.as_ptr(),
                inp as isize,
                1,
                T::one(),
                T::one(),
                false,
                false,
                false,
                par,
            )
        }
    }
    if y.len() <= CHUNK {
        y.iter_mut().for_each(|v| *v = f(*v));
    } else {
        y.par_chunks_mut(CHUNK).for_each(|c| c.iter_mut().for_each(|v| *v = f(*v)));
    }
    y
}

mod num_one {
    /// The multiplicative identity of the float types the fused kernels take.
    pub trait One {
        fn one() -> Self;
    }
    impl One for f32 {
        fn one() -> Self {
            1.0
        }
    }
    impl One for f64 {
        fn one() -> Self {
            1.0
        }
    }
}

impl CustomOp3 for LinearAct {
    fn name(&self) -> &'static str {
        "linear-act"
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
        let name = self.name();
        let (&[n, inp], &[out, inp2], &[out2]) = (l1.dims(), l2.dims(), l3.dims()) else {
            candle_core::bail!(
                "{name}: want x [N,in], W [out,in], b [out], got {:?} {:?} {:?}",
                l1.dims(),
                l2.dims(),
                l3.dims()
            )
        };
        if inp != inp2 || out != out2 {
            candle_core::bail!(
                "{name}: x {:?}, W {:?} and b {:?} do not fit",
                l1.dims(),
                l2.dims(),
                l3.dims()
            );
        }
        let act = self.0;
        let y = match (s1, s2, s3) {
            (CpuStorage::F32(x), CpuStorage::F32(w), CpuStorage::F32(b)) => {
                let (x, w, b) =
                    (contiguous(x, l1, name)?, contiguous(w, l2, name)?, contiguous(b, l3, name)?);
                CpuStorage::F32(match act {
                    Act::Identity => linear_act_cpu(x, w, b, n, inp, out, |v| v),
                    Act::Relu => linear_act_cpu(x, w, b, n, inp, out, |v: f32| v.max(0.0)),
                    Act::Tanh => linear_act_cpu(x, w, b, n, inp, out, fast_tanh_f32),
                })
            }
            (CpuStorage::F64(x), CpuStorage::F64(w), CpuStorage::F64(b)) => {
                let (x, w, b) =
                    (contiguous(x, l1, name)?, contiguous(w, l2, name)?, contiguous(b, l3, name)?);
                CpuStorage::F64(match act {
                    Act::Identity => linear_act_cpu(x, w, b, n, inp, out, |v| v),
                    Act::Relu => linear_act_cpu(x, w, b, n, inp, out, |v: f64| v.max(0.0)),
                    Act::Tanh => linear_act_cpu(x, w, b, n, inp, out, f64::tanh),
                })
            }
            _ => candle_core::bail!("{name}: want three f32 or three f64 tensors"),
        };
        Ok((y, Shape::from((n, out))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        y: &Tensor,
        gy: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        // dz and db from one pass (the op runs on the CPU only, so gy and y are CPU tensors).
        let n = y.dim(0)?;
        let both = gy.contiguous()?.apply_op2_no_bwd(&y.contiguous()?, &ActGrad(self.0))?;
        let dz = both.narrow(0, 0, n)?;
        let dx = if x.track_op() { Some(dz.matmul(w)?) } else { None };
        let dw = if w.track_op() { Some(dz.t()?.matmul(x)?) } else { None };
        let db = if b.track_op() { Some(both.narrow(0, n, 1)?.squeeze(0)?) } else { None };
        Ok((dx, dw, db))
    }
}

/// Rows per task of [`ActGrad`]; fixed, so that the column sums are added in the same
/// order whatever the number of threads (reproducible training).
const GRAD_ROWS: usize = 128;

/// dz = g·act′(y) and db = Σₙ dz in one pass, as one `[N+1, M]` tensor (the last row is db).
struct ActGrad(Act);

fn act_grad_cpu<T>(g: &[T], y: &[T], m: usize, d: impl Fn(T, T) -> T + Sync) -> Vec<T>
where
    T: Copy + Send + Sync + Default + std::ops::Add<Output = T>,
{
    let n = g.len().checked_div(m).unwrap_or(0);
    let mut out = vec![T::default(); (n + 1) * m];
    let (dz, db) = out.split_at_mut(n * m);
    let block = GRAD_ROWS * m.max(1);
    let partial: Vec<Vec<T>> = dz
        .par_chunks_mut(block)
        .zip(g.par_chunks(block).zip(y.par_chunks(block)))
        .map(|(o, (g, y))| {
            let mut sum = vec![T::default(); m];
            for ((o, g), y) in o.chunks_mut(m).zip(g.chunks(m)).zip(y.chunks(m)) {
                for j in 0..m {
                    let v = d(g[j], y[j]);
                    o[j] = v;
                    sum[j] = sum[j] + v;
                }
            }
            sum
        })
        .collect();
    for p in partial {
        db.iter_mut().zip(p).for_each(|(a, b)| *a = *a + b);
    }
    out
}

impl CustomOp2 for ActGrad {
    fn name(&self) -> &'static str {
        "act-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let name = self.name();
        let (&[n, m], true) = (l1.dims(), l1.dims() == l2.dims()) else {
            candle_core::bail!(
                "{name}: gradient {:?} and output {:?} must be the same [N,M]",
                l1.dims(),
                l2.dims()
            )
        };
        let out = match (s1, s2) {
            (CpuStorage::F32(g), CpuStorage::F32(y)) => {
                let (g, y) = (contiguous(g, l1, name)?, contiguous(y, l2, name)?);
                CpuStorage::F32(match self.0 {
                    Act::Identity => act_grad_cpu(g, y, m, |g, _| g),
                    Act::Relu => act_grad_cpu(g, y, m, |g, y| if y > 0.0 { g } else { 0.0 }),
                    Act::Tanh => act_grad_cpu(g, y, m, |g, y| g * (1.0 - y * y)),
                })
            }
            (CpuStorage::F64(g), CpuStorage::F64(y)) => {
                let (g, y) = (contiguous(g, l1, name)?, contiguous(y, l2, name)?);
                CpuStorage::F64(match self.0 {
                    Act::Identity => act_grad_cpu(g, y, m, |g, _| g),
                    Act::Relu => act_grad_cpu(g, y, m, |g, y| if y > 0.0 { g } else { 0.0 }),
                    Act::Tanh => act_grad_cpu(g, y, m, |g, y| g * (1.0 - y * y)),
                })
            }
            _ => candle_core::bail!("{name}: want two f32 or two f64 tensors"),
        };
        Ok((out, Shape::from((n + 1, m))))
    }
}

/// act(x·Wᵀ + b) for x `[N,in]`, W `[out,in]` (PyTorch's layout), b `[out]`, differentiable
/// in all three: on the CPU in f32/f64 one custom op (the bias rows seed the gemm output, the
/// activation runs in place, and its backward is hand-written: dz = g·act′, dx = dz·W,
/// dW = dzᵀ·x, db = Σₙ dz); elsewhere candle's own ops.
pub fn linear_act(x: &Tensor, w: &Tensor, b: &Tensor, act: Act) -> candle_core::Result<Tensor> {
    let same = x.dtype() == w.dtype() && x.dtype() == b.dtype();
    if !cpu_float(x) || !same || x.rank() != 2 {
        let z = x.broadcast_matmul(&w.t()?)?.broadcast_add(b)?;
        return match act {
            Act::Identity => Ok(z),
            Act::Relu => z.relu(),
            Act::Tanh => tanh(&z),
        };
    }
    x.contiguous()?.apply_op3(&w.contiguous()?, &b.contiguous()?, LinearAct(act))
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn fast_tanh_f32_is_close_to_libm() {
        // Every 1e-5 over [−10, 10] (2M points), then large, tiny, signed-zero and infinite inputs.
        let mut xs: Vec<f32> = (-1_000_000..=1_000_000).map(|i| i as f32 * 1e-5).collect();
        xs.extend([20.0, -20.0, 1e4, -1e4, 1e30, -1e30, 3e-4, -3e-4, 1e-30, 0.0, -0.0]);
        xs.extend([f32::INFINITY, f32::NEG_INFINITY, f32::MAX, f32::MIN]);
        let t = Tensor::new(xs.as_slice(), &Device::Cpu).unwrap();
        let got = tanh(&t).unwrap().to_vec1::<f32>().unwrap();
        let mut worst = (0.0f64, 0.0f32);
        for (&x, &y) in xs.iter().zip(&got) {
            let e = (y as f64 - (x as f64).tanh()).abs();
            if e > worst.0 {
                worst = (e, x);
            }
            assert!(y.abs() <= 1.0, "tanh({x}) = {y}");
        }
        eprintln!("fast tanh: max |error| vs libm {:e} at x = {}", worst.0, worst.1);
        assert!(worst.0 < 5e-7, "max error {:e} at {}", worst.0, worst.1);
        assert!(tanh(&Tensor::new(&[f32::NAN], &Device::Cpu).unwrap()).unwrap().to_vec1::<f32>().unwrap()[0]
            .is_nan());
    }

    #[test]
    fn f64_tanh_is_libm_and_its_gradient_matches_finite_differences() {
        let xs: Vec<f64> = (-40..=40).map(|i| i as f64 * 0.11).collect();
        let v = Var::new(xs.as_slice(), &Device::Cpu).unwrap();
        let y = tanh(v.as_tensor()).unwrap();
        let w: Vec<f64> = (0..xs.len()).map(|i| 1.0 + 0.01 * i as f64).collect();
        let w = Tensor::new(w.as_slice(), &Device::Cpu).unwrap();
        let loss = (&y * &w).unwrap().sum_all().unwrap();
        let grad = loss.backward().unwrap().get(&v).unwrap().to_vec1::<f64>().unwrap();
        let got = y.to_vec1::<f64>().unwrap();
        for (i, &x) in xs.iter().enumerate() {
            assert_eq!(got[i], x.tanh());
            let wi = 1.0 + 0.01 * i as f64;
            let fd = crate::testing::central_difference(&|v: &[f64]| wi * v[0].tanh(), &[x], 0, 1e-6);
            assert!((grad[i] - fd).abs() < 1e-8, "x = {x}: {} vs {fd}", grad[i]);
        }
    }

    #[test]
    fn f32_gradient_matches_candles_own_tanh_backward() {
        // Non-contiguous input (a transpose) and a non-trivial upstream gradient.
        let dev = Device::Cpu;
        let data: Vec<f32> = (0..600).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.07).collect();
        let v = Var::from_tensor(&Tensor::from_vec(data, (20, 30), &dev).unwrap()).unwrap();
        let w = Tensor::arange(0f32, 600.0, &dev).unwrap().reshape((30, 20)).unwrap();
        let grad = |f: &dyn Fn(&Tensor) -> Tensor| {
            let loss = (f(&v.t().unwrap()) * &w).unwrap().sqr().unwrap().sum_all().unwrap();
            loss.backward().unwrap().get(&v).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        let ours = grad(&|x| tanh(x).unwrap());
        let theirs = grad(&|x| x.tanh().unwrap());
        let scale = theirs.iter().fold(0f32, |m, g| m.max(g.abs()));
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() <= 1e-5 * scale, "{a} vs {b} (scale {scale})");
        }
    }

    #[test]
    fn linear_act_value_and_gradients_equal_candles_own_ops() {
        // f64, every activation, N = 300 rows (three row blocks of the backward), all three
        // inputs trained, against x.matmul(Wᵀ) + b and candle's activation.
        use rand::{Rng, SeedableRng};
        let dev = Device::Cpu;
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let mut var = |dims: &[usize]| {
            let v: Vec<f64> = (0..dims.iter().product()).map(|_| rng.random_range(-1.0..1.0)).collect();
            Var::from_vec(v, dims, &dev).unwrap()
        };
        let (x, w, b) = (var(&[300, 7]), var(&[5, 7]), var(&[5]));
        let r = var(&[300, 5]).as_tensor().detach();
        for act in [Act::Identity, Act::Relu, Act::Tanh] {
            let run = |fused: bool| {
                let y = if fused {
                    linear_act(&x, &w, &b, act).unwrap()
                } else {
                    let z = x.matmul(&w.t().unwrap()).unwrap().broadcast_add(&b).unwrap();
                    match act {
                        Act::Identity => z,
                        Act::Relu => z.relu().unwrap(),
                        Act::Tanh => z.tanh().unwrap(),
                    }
                };
                let grads = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
                let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                let mut all = flat(&y);
                for v in [&x, &w, &b] {
                    all.extend(flat(grads.get(v).unwrap()));
                }
                all
            };
            let (ours, theirs) = (run(true), run(false));
            assert_eq!(ours.len(), theirs.len());
            for (a, b) in ours.iter().zip(&theirs) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{act:?}: {a} vs {b}");
            }
        }
    }
}
