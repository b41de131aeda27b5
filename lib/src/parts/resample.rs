//! Box resampling between an image and the network's S×S grid, and its adjoint (for the
//! part loss's gradient back to the image).

/// The input pixels each output pixel of a `w`×`h` → `s`×`s` box filter averages: those
/// whose centres fall in its footprint, or the nearest one when none does.
pub fn footprints(w: usize, h: usize, s: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::with_capacity(s * s);
    for oy in 0..s {
        let (y0, y1) = (oy as f64 * h as f64 / s as f64, (oy + 1) as f64 * h as f64 / s as f64);
        for ox in 0..s {
            let (x0, x1) = (ox as f64 * w as f64 / s as f64, (ox + 1) as f64 * w as f64 / s as f64);
            let ys = ((y0 - 0.5).ceil().max(0.0) as usize)..((y1 - 0.5).ceil().min(h as f64) as usize);
            let xs = ((x0 - 0.5).ceil().max(0.0) as usize)..((x1 - 0.5).ceil().min(w as f64) as usize);
            let mut f: Vec<usize> = ys.flat_map(|y| xs.clone().map(move |x| y * w + x)).collect();
            if f.is_empty() {
                let y = (((y0 + y1) / 2.0) as usize).min(h - 1);
                let x = (((x0 + x1) / 2.0) as usize).min(w - 1);
                f.push(y * w + x);
            }
            out.push(f);
        }
    }
    out
}

/// Resamples an image of `c` channels (W×H×c, row-major) to `s`×`s` by the box filter of
/// [`footprints`].
pub fn resample(values: &[f64], w: usize, h: usize, c: usize, s: usize) -> Vec<f64> {
    resample_with(&footprints(w, h, s), values, c)
}

/// [`resample`] through precomputed footprints.
pub fn resample_with(footprints: &[Vec<usize>], values: &[f64], c: usize) -> Vec<f64> {
    let mut out = vec![0.0; footprints.len() * c];
    for (o, f) in out.chunks_exact_mut(c).zip(footprints) {
        for &i in f {
            for (k, v) in o.iter_mut().enumerate() {
                *v += values[i * c + k];
            }
        }
        o.iter_mut().for_each(|v| *v /= f.len() as f64);
    }
    out
}

/// The adjoint of [`resample_with`]: the gradient of the input image (`n` pixels of `c`)
/// from the gradient of the output.
pub fn resample_adjoint(footprints: &[Vec<usize>], grad_out: &[f64], n: usize, c: usize) -> Vec<f64> {
    let mut g = vec![0.0; n * c];
    for (o, f) in grad_out.chunks_exact(c).zip(footprints) {
        let wgt = 1.0 / f.len() as f64;
        for &i in f {
            for k in 0..c {
                g[i * c + k] += o[k] * wgt;
            }
        }
    }
    g
}
