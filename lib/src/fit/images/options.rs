//! What an image fit takes and gives: its options, starts, loss terms, log rows, events
//! and result.

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::model::CodeSet;
use crate::register::Params;
use crate::render::{BlendOptions, Light};

/// Where the registration starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Searched from the masks (the foot may be anywhere in the cameras' view).
    Search,
    /// From these parameters (e.g. the identity when the cameras are in the template's frame).
    Given(Params),
}

/// How to fit to images.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageFitOptions {
    /// Registration-only steps first (codes at their means).
    pub register_steps: usize,
    /// Steps over codes and registration together.
    pub steps: usize,
    /// Adam's rate for the codes.
    pub lr_codes: f64,
    /// Adam's rate for the registration (radians, scale units and metres alike).
    pub lr_registration: f64,
    /// The soft silhouette's σ at the first step (NDC²; FIND 1e-4 throughout).
    pub sigma: f64,
    /// σ at the last step: σ falls geometrically from [`ImageFitOptions::sigma`] to this
    /// (coarse to fine: a wide basin first, then a silhouette that is not dilated — at
    /// σ = 1e-4 the true foot's own soft silhouette has IoU 0.91 with its mask at 128²,
    /// and the MSE optimum is a shrunken foot).
    pub sigma_end: f64,
    /// Weight of the silhouette MSE (FIND 5).
    pub weight_silhouette: f64,
    /// Faces whose coverage `D` of a pixel is below this are left out of it (PyTorch3D's
    /// and FIND's 1e-4; the blur radius is `ln(1/cut − 1)·σ`). A cut-off is a small jump in
    /// the part loss (its mask factor and the blend's normalisation see the face arrive).
    pub blur_cutoff: f64,
    /// Weight of the RGB loss (used when the target has images).
    pub weight_rgb: f64,
    /// Weight of the part loss (used when the target has part labels; FIND 1).
    pub weight_parts: f64,
    /// Weight of the perceptual term (used with [`super::Problem::with_perceptual`]).
    pub weight_perceptual: f64,
    /// Whether the part loss's mask factor `A` passes gradients to the silhouette (FIND:
    /// yes — high-CE pixels then pull the silhouette in); without, `A` only weighs pixels.
    pub parts_mask_gradient: bool,
    /// The light the target images were lit by (find-render's Lambertian model: the
    /// network's colours times `ambient + diffuse·|n·l|`, per vertex).
    pub light: Light,
    /// The soft colour blend's depth temperature and range.
    pub blend: BlendOptions,
    /// Weight of the code prior.
    pub weight_prior: f64,
    /// Weight of the scale's anisotropy `Σ (ln s_i − mean ln s)²` (in the prior term).
    pub weight_anisotropy: f64,
    /// Keep the registration at its start.
    pub fix_registration: bool,
    /// Keep the scale at its start.
    pub fix_scale: bool,
    /// The registration's start.
    pub start: Start,
    /// With [`Start::Search`]: how many distinct orientations (40° apart) each run the
    /// first [`PROBE_STEPS`] registration steps; the one with the lowest loss goes on (two
    /// silhouettes often fit a flipped foot nearly as well at the start).
    pub starts: usize,
    /// The foot is a right foot: the left-foot model is mirrored in y into the cameras' frame.
    pub right: bool,
    /// Coarse to fine in image size ([`Coarse`]; [`ImageFitOptions::levels`]): by default
    /// chosen from the masks' size, so that most steps run at 64–128 px a side and the
    /// last ones at the masks' own size.
    pub coarse: Coarse,
    /// With [`Coarse::Factor`]: the fraction of the steps (registration and codes
    /// together) at the coarse level. The part and perceptual terms need labels and
    /// features at the target's own size: they join at the fine level.
    pub coarse_until: f64,
    /// Fit on the template decimated to about this many faces when it has more than twice
    /// as many ([`crate::fit::coarse::coarse_template`]), then evaluate the network at the
    /// template's own vertices for the result (FIND is a field: the codes fitted at 2,000
    /// faces describe the same foot at 88,000); 0: fit at the template's own resolution.
    /// With part labels or the perceptual term (made for the template's own vertices) the
    /// fit runs at the template's resolution.
    pub fit_faces: usize,
}

/// Coarse to fine in image size: which steps fit the target at a fraction of its
/// resolution ([`super::ImageTarget::downsampled`]: each camera scaled, masks and images
/// averaged over blocks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coarse {
    /// Chosen from the masks' size: the start search and the first
    /// [`AUTO_COARSE_UNTIL`] of the steps at no more than [`AUTO_COARSE_SIDE`] pixels a
    /// side, then up to [`AUTO_FULL_FROM`] of them at no more than [`AUTO_SIDE`], the rest
    /// at the masks' own size (each level a power-of-two factor; a level at which a mask
    /// would be lost is left out). With part labels or the perceptual term every step runs
    /// at the masks' size: those terms do not average over blocks, and a coarse level
    /// would leave them a tenth of the steps.
    Auto,
    /// The start search and the first [`ImageFitOptions::coarse_until`] of the steps at
    /// `1/F` the size, the rest at the masks' own; `Factor(1)`: every step at full size
    /// (the default before 2026-12-25).
    Factor(usize),
}

/// [`Coarse::Auto`]: the largest side of the start search's and the first steps' level.
pub const AUTO_COARSE_SIDE: u32 = 64;
/// [`Coarse::Auto`]: the fraction of the steps at the coarsest level.
pub const AUTO_COARSE_UNTIL: f64 = 0.5;
/// [`Coarse::Auto`]: the largest side of the middle level.
pub const AUTO_SIDE: u32 = 128;
/// [`Coarse::Auto`]: the fraction of the steps after which every step is at the masks' size.
pub const AUTO_FULL_FROM: f64 = 0.9;

impl std::fmt::Display for Coarse {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Coarse::Auto => f.write_str("auto"),
            Coarse::Factor(k) => write!(f, "{k}"),
        }
    }
}

impl std::str::FromStr for Coarse {
    type Err = Error;
    /// `auto` or a whole factor of at least 1.
    fn from_str(s: &str) -> Result<Coarse> {
        match s.trim() {
            "auto" => Ok(Coarse::Auto),
            t => match t.parse::<usize>() {
                Ok(k) if k >= 1 => Ok(Coarse::Factor(k)),
                _ => Err(Error::usage(format!("--coarse must be auto or a whole factor ≥ 1, not {s:?}"))),
            },
        }
    }
}

/// One coarse level of a fit: the factor its target is shrunk by, and the step (of the
/// registration and code steps counted together) before which the fit runs at it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Level {
    /// The image size is `1/factor` the masks' (⌊W/F⌋ × ⌊H/F⌋).
    pub factor: usize,
    /// Width and height of the largest camera at this level, pixels.
    pub size: [u32; 2],
    /// Steps before this one run at this level (or a coarser one).
    pub until_step: usize,
}

impl Default for ImageFitOptions {
    fn default() -> Self {
        ImageFitOptions {
            register_steps: 100,
            steps: 300,
            lr_codes: 0.01,
            lr_registration: 0.001,
            sigma: 1e-4,
            sigma_end: 1e-6,
            weight_silhouette: 5.0,
            blur_cutoff: 1e-4,
            weight_rgb: 1.0,
            weight_parts: 1.0,
            parts_mask_gradient: true,
            weight_perceptual: 1.0,
            light: Light::default(),
            blend: BlendOptions::default(),
            weight_prior: 1e-2,
            weight_anisotropy: 1.0,
            fix_registration: false,
            fix_scale: false,
            start: Start::Search,
            starts: 4,
            right: false,
            coarse: Coarse::Auto,
            coarse_until: 0.5,
            fit_faces: 2000,
        }
    }
}

impl ImageFitOptions {
    /// The coarse levels of a fit to masks whose largest side is `side` pixels, coarsest
    /// first, with the fraction of the `steps` (registration and codes together) before
    /// which each runs; the steps after the last run at the masks' size. `fine_terms`: the
    /// fit has part labels or the perceptual term ([`Coarse::Auto`] then has no levels).
    pub fn levels(&self, side: u32, fine_terms: bool) -> Vec<(usize, f64)> {
        match self.coarse {
            Coarse::Factor(f) if f > 1 => vec![(f, self.coarse_until)],
            Coarse::Factor(_) => Vec::new(),
            Coarse::Auto if fine_terms => Vec::new(),
            Coarse::Auto => {
                // The smallest power of two that brings the side to at most `max`.
                let factor = |max: u32| {
                    let mut f = 1usize;
                    while side as usize > max as usize * f {
                        f *= 2;
                    }
                    f
                };
                let (coarsest, middle) = (factor(AUTO_COARSE_SIDE), factor(AUTO_SIDE));
                let mut levels = Vec::new();
                if coarsest > 1 {
                    levels.push((coarsest, AUTO_COARSE_UNTIL));
                }
                if middle > 1 && middle < coarsest {
                    levels.push((middle, AUTO_FULL_FROM));
                }
                levels
            }
        }
    }

    /// Refuses options no fit can run with, as a usage error naming the flag (the
    /// package's keywords are the flags' names): rates and weights finite and not
    /// negative, σ and the silhouette weight positive, some step to take, at least one
    /// start, a coarse factor of at least 1 over a fraction of the steps, and a start to
    /// keep when the registration is fixed.
    pub fn check(&self) -> Result<()> {
        let not_negative = |x: f64| x.is_finite() && x >= 0.0;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let rates = [
            ("--lr", self.lr_codes),
            ("--lr-registration", self.lr_registration),
            ("--weight-rgb", self.weight_rgb),
            ("--weight-parts", self.weight_parts),
            ("--weight-perceptual", self.weight_perceptual),
            ("--weight-prior", self.weight_prior),
            ("--weight-anisotropy", self.weight_anisotropy),
        ];
        if let Some((flag, x)) = rates.iter().find(|(_, x)| !not_negative(*x)) {
            return Err(Error::usage(format!("{flag} must be a finite number ≥ 0, not {x}")));
        }
        let positives = [
            ("--sigma", self.sigma),
            ("--sigma-end", self.sigma_end),
            ("--weight-silhouette", self.weight_silhouette),
        ];
        if let Some((flag, x)) = positives.iter().find(|(_, x)| !positive(*x)) {
            return Err(Error::usage(format!("{flag} must be a positive number, not {x}")));
        }
        if self.steps + self.register_steps == 0 {
            return Err(Error::usage(
                "--steps and --register-steps cannot both be 0: there would be nothing to fit",
            ));
        }
        if self.starts == 0 {
            return Err(Error::usage("--starts must be at least 1"));
        }
        if self.coarse == Coarse::Factor(0) || !(0.0..=1.0).contains(&self.coarse_until) {
            return Err(Error::usage(format!(
                "--coarse must be auto or at least 1 (got {}) and --coarse-until a fraction in [0, 1] (got {})",
                self.coarse, self.coarse_until
            )));
        }
        if self.fix_registration && self.start == Start::Search {
            return Err(Error::usage("--fix-registration needs a start: --identity or --registration FILE"));
        }
        Ok(())
    }
}

/// The loss terms at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Terms {
    /// `w_sil · mean (A − M)²`.
    pub silhouette: f64,
    /// `w_rgb · mean over views of the masked mean squared colour error` (0 without images).
    pub rgb: f64,
    /// `w_parts · mean over views and pixels of A · CE(parts)` (0 without parts).
    pub parts: f64,
    /// `w_perc · mean over views of the mean squared feature distance over the target's
    /// foreground` (0 without the perceptual term).
    pub perceptual: f64,
    /// `w_prior · Σ mean c²` plus the scale's anisotropy term.
    pub prior: f64,
    /// Their sum.
    pub total: f64,
    /// Mean over views of FIND's soft IoU `Σ A·M / Σ max(A, M)`.
    pub soft_iou: f64,
}

/// One optimiser step of an image fit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ImageLogRow {
    /// Step number, from 1, over both stages.
    pub step: usize,
    /// 1 registration only, 2 everything.
    pub stage: u8,
    /// The terms before the step.
    #[serde(flatten)]
    pub terms: Terms,
}

/// What a fit reports as it goes.
#[derive(Debug, Clone)]
pub enum FitEvent {
    /// The start search scored this many orientations.
    Searched(usize),
    /// A start was chosen after the registration stage: its IoU at the start, and among
    /// how many starts.
    Started(f64, usize),
    /// A step finished: the row, the steps in all (every start's registration stage
    /// counted) and the steps done.
    Step(ImageLogRow, usize, usize),
}

/// Registration steps each start runs before the best goes on.
pub const PROBE_STEPS: usize = 40;

/// One start of the registration stage.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StartScore {
    /// Its mean hard IoU before the stage.
    pub iou: f64,
    /// The loss after the probe steps.
    pub loss: f64,
    /// Its parameters.
    #[serde(serialize_with = "params_array")]
    pub params: Params,
}

fn params_array<S: serde::Serializer>(p: &Params, s: S) -> std::result::Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&p.to_f32_array(), s)
}

/// Per-view agreement of the fitted silhouette and the mask.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewScore {
    /// Hard IoU: the rasterized silhouette (cap left out) against the mask.
    pub iou: f64,
    /// FIND's soft IoU at the fit's σ.
    pub soft_iou: f64,
}

/// A finished image fit.
#[derive(Debug, Clone)]
pub struct ImageFit {
    /// The model's mesh at the fitted codes, with its colours, in the cameras' frame.
    pub mesh: Mesh,
    /// The fitted codes.
    pub codes: CodeSet,
    /// The registration (row-vector convention) from the template's frame.
    pub registration: Params,
    /// The registration the fit started from (the chosen start).
    pub start: Params,
    /// Every start tried: its IoU and its loss after the probe steps.
    pub starts: Vec<StartScore>,
    /// Which of them went on.
    pub chosen: usize,
    /// Every step taken, the probes of every start included (what the progress counts;
    /// `log` holds the chosen start's steps only).
    pub steps_run: usize,
    /// The terms at the start (after the start was chosen) and at the end.
    pub first: Terms,
    /// The terms at the end.
    pub last: Terms,
    /// Per view at the end.
    pub views: Vec<ViewScore>,
    /// Every step.
    pub log: Vec<ImageLogRow>,
    /// The hard silhouettes of the fitted mesh, one per view (0/1, row-major).
    pub silhouettes: Vec<Vec<f32>>,
    /// The coarse levels the fit ran at, coarsest first (none: every step at the masks' size).
    pub levels: Vec<Level>,
    /// The faces of the template the codes and registration were fitted on (fewer than the
    /// result's when a fine template was decimated, [`ImageFitOptions::fit_faces`]).
    pub fitted_faces: usize,
}

impl ImageFit {
    /// The hard IoU, mean over the views.
    pub fn mean_iou(&self) -> f64 {
        self.views.iter().map(|v| v.iou).sum::<f64>() / self.views.len() as f64
    }

    /// The soft IoU, mean over the views.
    pub fn mean_soft_iou(&self) -> f64 {
        self.views.iter().map(|v| v.soft_iou).sum::<f64>() / self.views.len() as f64
    }

    /// One line on the fit: "IoU 0.9812 (soft 0.9650) over 5 views, from 0.8123 at the
    /// start (400 steps from the best of 4 starts, 520 with their probes, 12.5 s)";
    /// `start_iou` is the chosen start's hard IoU, `seconds` the fit's time.
    pub fn summary(&self, start_iou: f64, seconds: f64) -> String {
        format!(
            "IoU {:.4} (soft {:.4}) over {} views, from {:.4} at the start ({} steps{}, {seconds:.1} s)",
            self.mean_iou(),
            self.mean_soft_iou(),
            self.views.len(),
            start_iou,
            self.log.len(),
            if self.steps_run > self.log.len() {
                format!(
                    " from the best of {} starts, {} with their probes",
                    self.starts.len(),
                    self.steps_run
                )
            } else {
                String::new()
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults pass; each broken option is refused as a usage error naming its flag.
    #[test]
    fn options_no_fit_can_run_with_are_refused_naming_the_flag() {
        ImageFitOptions::default().check().unwrap();
        let d = ImageFitOptions::default;
        let cases: Vec<(ImageFitOptions, &str)> = vec![
            (ImageFitOptions { lr_codes: f64::NAN, ..d() }, "--lr "),
            (ImageFitOptions { weight_prior: -1.0, ..d() }, "--weight-prior"),
            (ImageFitOptions { sigma: 0.0, ..d() }, "--sigma "),
            (ImageFitOptions { sigma_end: f64::INFINITY, ..d() }, "--sigma-end"),
            (ImageFitOptions { weight_silhouette: 0.0, ..d() }, "--weight-silhouette"),
            (ImageFitOptions { steps: 0, register_steps: 0, ..d() }, "--register-steps"),
            (ImageFitOptions { starts: 0, ..d() }, "--starts"),
            (ImageFitOptions { coarse: Coarse::Factor(0), ..d() }, "--coarse "),
            (ImageFitOptions { coarse_until: 1.5, ..d() }, "--coarse-until"),
            (ImageFitOptions { fix_registration: true, ..d() }, "--identity"),
        ];
        for (options, flag) in cases {
            crate::testing::assert_usage_naming(options.check(), flag);
        }
        let kept = ImageFitOptions { fix_registration: true, start: Start::Given(Params::IDENTITY), ..d() };
        kept.check().unwrap();
    }

    /// The levels `auto` chooses from the masks' largest side (powers of two down to at most
    /// 64 px for the first half, 128 px until nine tenths), none with the part or perceptual
    /// terms; a factor given is one level until its fraction; `--coarse` parses.
    #[test]
    fn coarse_levels_from_the_masks_size() {
        let auto = ImageFitOptions::default();
        assert_eq!(auto.coarse, Coarse::Auto);
        assert_eq!(auto.levels(256, false), vec![(4, 0.5), (2, 0.9)]);
        assert_eq!(auto.levels(200, false), vec![(4, 0.5), (2, 0.9)], "200 → 50, then 100 px");
        assert_eq!(auto.levels(512, false), vec![(8, 0.5), (4, 0.9)]);
        assert_eq!(auto.levels(128, false), vec![(2, 0.5)], "128 → 64 px, then the masks' size");
        assert_eq!(auto.levels(100, false), vec![(2, 0.5)]);
        assert_eq!(auto.levels(64, false), vec![]);
        assert_eq!(auto.levels(256, true), vec![], "parts or perceptual: every step at full size");
        let given = |f, u| ImageFitOptions {
            coarse: Coarse::Factor(f),
            coarse_until: u,
            ..ImageFitOptions::default()
        };
        assert_eq!(given(3, 0.8).levels(256, true), vec![(3, 0.8)]);
        assert_eq!(given(1, 0.5).levels(256, false), vec![]);
        assert_eq!("auto".parse::<Coarse>().unwrap(), Coarse::Auto);
        assert_eq!("2".parse::<Coarse>().unwrap(), Coarse::Factor(2));
        assert_eq!(Coarse::Factor(2).to_string(), "2");
        assert_eq!(Coarse::Auto.to_string(), "auto");
        for bad in ["0", "-1", "1.5", "fine"] {
            crate::testing::assert_usage_naming(bad.parse::<Coarse>().map(|_| ()), "--coarse");
        }
    }
}
