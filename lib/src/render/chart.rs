//! Line charts of training and fitting curves (`MODEL/curves.png` beside `log.csv`): each
//! loss term against the step, on a log scale, with the stage boundaries marked.
//!
//! Hand-written rather than with `plotters`: its bitmap backend needs a system font or an
//! embedded TrueType font for any text, and a few polylines with decade ticks and a legend
//! in the 8×8 labels of [`super::text`] need neither (nor plotters' dependency tree).

use super::text::{draw_label, label_size};

/// One curve: a name for the legend and its points `(x, y)`; points with a non-finite or
/// (on a log scale) non-positive `y` are gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's name.
    pub name: String,
    /// The points, in order of `x`.
    pub points: Vec<(f64, f64)>,
}

/// What a chart says in words: a title over it, the x axis's name (with its unit) under its
/// ticks, and the y axis's over the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Labels<'a> {
    /// The title, top left.
    pub title: &'a str,
    /// The x axis: what and in what unit.
    pub x: &'a str,
    /// The y axis: what and in what unit.
    pub y: &'a str,
}

const MARGIN_LEFT: usize = 64;
const MARGIN_RIGHT: usize = 150;
const MARGIN_TOP: usize = 40;
const MARGIN_BOTTOM: usize = 42;
const INK: [u8; 3] = [0, 0, 0];
const PAPER: [u8; 3] = [255, 255, 255];

/// A `width` × `height` RGB chart (row-major bytes) of `series` on a log₁₀ y axis with a
/// tick and label at every decade (at least the range's two ends), x from the smallest to
/// the largest x with 5 labelled ticks, a dashed vertical line at each of `marks` (stage
/// boundaries), a legend on the right in Tableau-10 colours, and `labels`: the title at the
/// top, the y axis's name over it, the x axis's under its ticks. Series with no drawable
/// point are left out of the legend. `None` when no series has a drawable point.
pub fn log_chart(
    series: &[Series],
    marks: &[f64],
    labels: &Labels<'_>,
    width: usize,
    height: usize,
) -> Option<Vec<u8>> {
    let width = width.max(MARGIN_LEFT + MARGIN_RIGHT + 40);
    let height = height.max(MARGIN_TOP + MARGIN_BOTTOM + 40);
    let ok = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && y > 0.0;
    let drawn: Vec<&Series> = series.iter().filter(|s| s.points.iter().any(ok)).collect();
    let all = || drawn.iter().flat_map(|s| s.points.iter().copied().filter(ok));
    let (x0, x1) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if !x0.is_finite() {
        return None;
    }
    let (x1, mut d0, mut d1) = (if x1 > x0 { x1 } else { x0 + 1.0 }, y0.log10().floor(), y1.log10().ceil());
    if d1 <= d0 {
        d0 -= 1.0;
        d1 += 1.0;
    }
    let mut px = vec![255u8; width * height * 3];
    let (left, right, top, bottom) = (MARGIN_LEFT, width - MARGIN_RIGHT, MARGIN_TOP, height - MARGIN_BOTTOM);
    let sx = |x: f64| left as f64 + (x - x0) / (x1 - x0) * (right - left) as f64;
    let sy = |y: f64| bottom as f64 - (y.log10() - d0) / (d1 - d0) * (bottom - top) as f64;
    let dot = |px: &mut [u8], x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
            let i = (y as usize * width + x as usize) * 3;
            px[i..i + 3].copy_from_slice(&c);
        }
    };
    // The words: title, the y axis's name over the axis, the x axis's under its ticks.
    draw_label(&mut px, width, height, 6, 4, labels.title, 1, INK, PAPER);
    draw_label(&mut px, width, height, 6, top - 14, labels.y, 1, INK, PAPER);
    let (xw, _) = label_size(labels.x, 1);
    draw_label(
        &mut px,
        width,
        height,
        (left + right).saturating_sub(xw) / 2,
        bottom + 20,
        labels.x,
        1,
        INK,
        PAPER,
    );
    // Axes, decade grid lines and labels.
    for x in left..=right {
        dot(&mut px, x as i64, bottom as i64, INK);
    }
    for y in top..=bottom {
        dot(&mut px, left as i64, y as i64, INK);
    }
    let decades = (d1 - d0) as i64;
    let step = ((decades as f64) / 8.0).ceil().max(1.0) as i64;
    for k in (0..=decades).step_by(step as usize) {
        let d = d0 + k as f64;
        let y = sy(10f64.powf(d)).round() as i64;
        for x in (left + 1..=right).step_by(3) {
            dot(&mut px, x as i64, y, [205, 205, 205]);
        }
        let label = format!("1e{}", d as i64);
        let (lw, lh) = label_size(&label, 1);
        draw_label(
            &mut px,
            width,
            height,
            left.saturating_sub(lw + 2),
            (y.max(0) as usize).saturating_sub(lh / 2),
            &label,
            1,
            INK,
            PAPER,
        );
    }
    for k in 0..=4 {
        let x = x0 + (x1 - x0) * k as f64 / 4.0;
        let xs = sx(x).round() as i64;
        for y in bottom..bottom + 4 {
            dot(&mut px, xs, y as i64, INK);
        }
        let label = format!("{}", x.round() as i64);
        let (lw, _) = label_size(&label, 1);
        let at = (xs.max(0) as usize).saturating_sub(lw / 2).min(width.saturating_sub(lw));
        draw_label(&mut px, width, height, at, bottom + 5, &label, 1, INK, PAPER);
    }
    for &m in marks.iter().filter(|m| m.is_finite() && **m > x0 && **m < x1) {
        let xs = sx(m).round() as i64;
        for y in (top..bottom).filter(|y| y % 6 < 3) {
            dot(&mut px, xs, y as i64, [120, 120, 120]);
        }
    }
    // The curves, and the legend.
    for (k, s) in drawn.iter().enumerate() {
        let c = colorous::TABLEAU10[k % 10];
        let colour = [c.r, c.g, c.b];
        let mut last: Option<(f64, f64)> = None;
        for p in &s.points {
            if !ok(p) {
                last = None;
                continue;
            }
            let here = (sx(p.0), sy(p.1));
            let from = last.unwrap_or(here);
            let n = ((here.0 - from.0).abs().max((here.1 - from.1).abs()).ceil() as usize).max(1);
            for i in 0..=n {
                let t = i as f64 / n as f64;
                let (x, y) = (from.0 + (here.0 - from.0) * t, from.1 + (here.1 - from.1) * t);
                dot(&mut px, x.round() as i64, y.round() as i64, colour);
                dot(&mut px, x.round() as i64, y.round() as i64 + 1, colour);
            }
            last = Some(here);
        }
        let ly = top + 4 + 16 * k;
        for y in ly + 2..ly + 10 {
            for x in right + 10..right + 26 {
                dot(&mut px, x as i64, y as i64, colour);
            }
        }
        draw_label(&mut px, width, height, right + 28, ly, &s.name, 1, INK, PAPER);
    }
    Some(px)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve falling over 3 decades starts near the top-left and ends near the bottom-right
    /// of the plot area in its colour; a series of zeros is left out; nothing drawable is
    /// `None`.
    #[test]
    fn a_falling_curve_runs_from_the_top_left_to_the_bottom_right() {
        let (w, h) = (500, 300);
        let falling = Series {
            name: "chamfer".into(),
            points: (0..=100).map(|i| (i as f64, 10f64.powf(-3.0 - 0.03 * i as f64))).collect(),
        };
        let zeros =
            Series { name: "contrastive".into(), points: (0..=100).map(|i| (i as f64, 0.0)).collect() };
        let labels = Labels { title: "a falling curve", x: "step", y: "loss (m²)" };
        let px = log_chart(&[zeros.clone(), falling], &[50.0], &labels, w, h).unwrap();
        let c = colorous::TABLEAU10[0];
        let coloured: Vec<(usize, usize)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| px[(y * w + x) * 3..(y * w + x) * 3 + 3] == [c.r, c.g, c.b])
            .filter(|&(x, _)| x > MARGIN_LEFT && x < w - MARGIN_RIGHT)
            .collect();
        let first = coloured.iter().min_by_key(|p| p.0).unwrap();
        let last = coloured.iter().max_by_key(|p| p.0).unwrap();
        assert!(first.0 <= MARGIN_LEFT + 2 && first.1 <= MARGIN_TOP + 3, "{first:?}");
        assert!(last.0 >= w - MARGIN_RIGHT - 2 && last.1 >= h - MARGIN_BOTTOM - 3, "{last:?}");
        assert!(log_chart(&[zeros], &[], &labels, w, h).is_none());
        // The words are drawn: ink in the title's row, over the plot, and under the x ticks.
        let inked = |y0: usize, y1: usize| {
            (y0..y1).any(|y| (0..w).any(|x| px[(y * w + x) * 3..(y * w + x) * 3 + 3] == INK))
        };
        assert!(inked(4, 12), "no title");
        assert!(inked(MARGIN_TOP - 14, MARGIN_TOP - 6), "no y axis name");
        assert!(inked(h - MARGIN_BOTTOM + 20, h - MARGIN_BOTTOM + 28), "no x axis name");
    }
}
