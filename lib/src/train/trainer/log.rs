//! The per-step log of a run: [`LogRow`], `log.csv` and `curves.png`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Result;

/// One row of `log.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// Stage (2 or 3).
    pub stage: u8,
    /// Step within the stage, from 1.
    pub step: usize,
    /// Chamfer (m², squared distances, both directions), the batch mean.
    pub chamfer: f64,
    /// Laplacian term.
    pub laplacian: f64,
    /// Mean squared edge length (m²).
    pub edge: f64,
    /// Texture term.
    pub texture: f64,
    /// Contrastive term (0 unless pose supervision).
    pub contrastive: f64,
    /// Code prior (stage 3 with [`super::Trainer::set_code_prior`], else 0): the batch mean of
    /// `Σ_kinds mean_k c_k²`, `c_k` a code's coordinate along the distribution's k-th
    /// direction in σ.
    pub prior: f64,
    /// The weighted total that was minimised.
    pub total: f64,
}

impl LogRow {
    /// The CSV header.
    pub const HEADER: &'static str = "step,stage,chamfer,laplacian,edge,texture,contrastive,prior,total";

    pub(super) fn csv(&self) -> String {
        format!(
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            self.step,
            self.stage,
            self.chamfer,
            self.laplacian,
            self.edge,
            self.texture,
            self.contrastive,
            self.prior,
            self.total
        )
    }

    /// One CSV row: nine fields, or the eight of logs written before the prior column.
    pub(super) fn parse(line: &str) -> Option<LogRow> {
        let f: Vec<&str> = line.split(',').collect();
        let n = |i: usize| f[i].parse::<f64>().ok();
        let (prior, total) = match f.len() {
            8 => (0.0, n(7)?),
            9 => (n(7)?, n(8)?),
            _ => return None,
        };
        Some(LogRow {
            step: f[0].parse().ok()?,
            stage: f[1].parse().ok()?,
            chamfer: n(2)?,
            laplacian: n(3)?,
            edge: n(4)?,
            texture: n(5)?,
            contrastive: n(6)?,
            prior,
            total,
        })
    }
}

/// The log as CSV text.
pub fn log_csv(rows: &[LogRow]) -> String {
    let mut s = String::from(LogRow::HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    s
}

/// Writes `curves.png` in `dir`: each loss term of `rows` (and the total) against the step,
/// stage 3's steps after stage 2's, on a log scale, the stage boundary dashed
/// ([`crate::render::chart::log_chart`]). Terms that are zero throughout are left out;
/// nothing is written for an empty log.
pub fn write_curves(dir: &Path, rows: &[LogRow]) -> Result<()> {
    let Some((w, h, px)) =
        loss_curves(rows, "find-train: every loss term per step, the stages in turn (dashed: a new stage)")
    else {
        return Ok(());
    };
    let path = dir.join("curves.png");
    crate::io::atomic::write_atomic(&path, |tmp| crate::render::png::write_png8(tmp, w, h, 3, &px))
}

/// `rows` drawn as `curves.png` shows them (800 × 400 RGB: width, height, pixels) under
/// `title`: each term and the total against the step, one stage after the other (a dashed
/// line where a stage starts), log scale; `None` when no term has a positive value.
pub fn loss_curves(rows: &[LogRow], title: &str) -> Option<(usize, usize, Vec<u8>)> {
    use crate::render::chart::{log_chart, Labels, Series};
    let mut offset = 0usize;
    let mut stage = None;
    let mut marks = Vec::new();
    let mut x = Vec::with_capacity(rows.len());
    let mut last_step = 0usize;
    for r in rows {
        if stage != Some(r.stage) {
            if stage.is_some() {
                offset += last_step;
                marks.push(offset as f64);
            }
            stage = Some(r.stage);
        }
        last_step = r.step;
        x.push((offset + r.step) as f64);
    }
    let term = |name: &str, f: fn(&LogRow) -> f64| Series {
        name: name.into(),
        points: x.iter().zip(rows).map(|(&x, r)| (x, f(r))).collect(),
    };
    let series = [
        term("total", |r| r.total),
        term("chamfer", |r| r.chamfer),
        term("laplacian", |r| r.laplacian),
        term("edge", |r| r.edge),
        term("texture", |r| r.texture),
        term("contrastive", |r| r.contrastive),
        term("prior", |r| r.prior),
    ];
    let labels = Labels {
        title,
        x: "step",
        y: "loss term, log scale (as log.csv: the raw terms, chamfer in m^2; the total weighted)",
    };
    let (w, h) = (800, 400);
    log_chart(&series, &marks, &labels, w, h).map(|px| (w, h, px))
}
