//! The registration itself: its options ([`RegisterOptions`]), the loop of sampled chamfer
//! steps with the closed-form gradient ([`register`]), the scan-side measures of a result
//! ([`evaluate`]) and the overlay picture; the module doc says how the gradient is found.

use super::{chamfer, init, params, ChamferOptions, Convention, Distance, OptimiserKind, Params, Schedule};
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::overlap::{self, Role};
use crate::mesh::Mesh;
use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

/// How a registration runs. [`RegisterOptions::DEFAULT`] is what `find-register` uses.
#[derive(Debug, Clone, PartialEq)]
pub struct RegisterOptions {
    /// Optimisation steps after the initialisation.
    pub steps: usize,
    /// Learning rate. For Adam it is about the largest change per step of each
    /// parameter (metres, radians, scale units).
    pub lr: f64,
    /// Adam or SGD with momentum.
    pub optimiser: OptimiserKind,
    /// Learning-rate schedule over the main steps.
    pub schedule: Schedule,
    /// Surface samples per side per step.
    pub samples: usize,
    /// Fewer samples per side while the registration is far off: the initial candidates'
    /// refinement and the first [`RegisterOptions::warmup`] of the main steps draw this
    /// many (0: [`RegisterOptions::samples`] throughout). A far-off step needs a direction,
    /// not a precise one; the last steps, at a small learning rate, set the result.
    pub warmup_samples: usize,
    /// The fraction of the main steps drawn with [`RegisterOptions::warmup_samples`].
    pub warmup: f64,
    /// Squared or plain distances, and the trim for partial scans.
    pub chamfer: ChamferOptions,
    /// The loss is `loss_weight · chamfer` (1e4 in the official stage 1; it matters for
    /// SGD, whose step scales with the gradient, and not for Adam).
    pub loss_weight: f64,
    /// Run the robust initialisation; otherwise start from [`RegisterOptions::start`].
    pub init: bool,
    /// How many of the best-scoring initial candidates are refined.
    pub init_candidates: usize,
    /// Steps of refinement for each of them.
    pub init_steps: usize,
    /// How the parameters act on points.
    pub convention: Convention,
    /// Seed of all sampling; the same seed gives the same result.
    pub seed: u64,
    /// Where to start without initialisation (identity when `None`).
    pub start: Option<Params>,
    /// With the initialisation: prefer the candidates whose rotation is within this angle
    /// (radians) of the start's ([`RegisterOptions::start`], else the identity): the best few
    /// of those and the best few of the rest are refined, and one turned further is taken
    /// only when its chamfer ends under [`FAR_START_MARGIN`] times the best near one's.
    /// `None`: every candidate alike. A scan placed by its geometry (find-fit scan) is
    /// upright and heel → toe in the template's frame as a rule: a template turned over can
    /// score a little lower on a cut scan, and the fit comes out upside down; where the
    /// placement was wrong (a foot without a leg cut or a sole to stand on), the right turn
    /// ends far lower.
    pub max_turn: Option<f64>,
    /// Fail when the final mean distance (the mean over both directions, metres) is above
    /// this; `None`: 2 % of the template's bounding-box diagonal.
    pub max_mean_distance: Option<f64>,
    /// Compare only where the scan has surface ([`crate::geometry::overlap`]): caps and
    /// fills (of either mesh) and the scan's openings are left out of the chamfer.
    pub partial: bool,
}

/// How much lower (as a fraction of the squared chamfer) a refined start turned beyond
/// [`RegisterOptions::max_turn`] must end than the best near one to be taken: a turned-over
/// template ends about as low as the upright one on a cut scan; where the placement was
/// wrong, the right turn ends ten times lower.
pub const FAR_START_MARGIN: f64 = 0.5;

impl RegisterOptions {
    /// The defaults: 400 Adam steps at lr 0.005 with cosine decay, 5000 samples (1250
    /// while warming up: the candidates' refinement and the first 75 % of the main steps),
    /// squared chamfer, no trim, initialisation with 4 candidates refined for 40 steps each,
    /// compared only where the scan has surface (`partial`).
    pub const DEFAULT: RegisterOptions = RegisterOptions {
        steps: 400,
        lr: 0.005,
        optimiser: OptimiserKind::Adam,
        schedule: Schedule::Cosine,
        samples: 5000,
        warmup_samples: 1250,
        warmup: 0.75,
        chamfer: ChamferOptions { distance: Distance::Squared, trim: 0.0 },
        loss_weight: 1e4,
        init: true,
        init_candidates: 4,
        init_steps: 40,
        convention: Convention::RowVector,
        seed: 0,
        start: None,
        max_turn: None,
        max_mean_distance: None,
        partial: true,
    };

    /// [`RegisterOptions::DEFAULT`] comparing the whole surfaces, caps, fills and openings
    /// included (`find-register --whole`): the PCA baseline's registrations, the
    /// evaluation of given parameters.
    pub const WHOLE: RegisterOptions = RegisterOptions { partial: false, ..RegisterOptions::DEFAULT };

    /// Total number of steps a registration takes at most (for progress bars).
    pub fn total_steps(&self) -> usize {
        let groups = if self.max_turn.is_some() { 2 } else { 1 };
        self.steps + if self.init { groups * self.init_candidates.max(1) * self.init_steps } else { 0 }
    }

    /// Adam's rate, or the plain gradient step's with SGD: `DEFAULT.lr` (0.005) for Adam;
    /// 1e-5 for SGD, whose step scales with the gradient of the weighted loss
    /// ([`RegisterOptions::loss_weight`]).
    pub fn default_lr(optimiser: OptimiserKind) -> f64 {
        match optimiser {
            OptimiserKind::Adam => RegisterOptions::DEFAULT.lr,
            OptimiserKind::Sgd { .. } => 1e-5,
        }
    }

    /// Refuses options no registration can run with, as a usage error naming the flag (the
    /// package's keywords are the flags' names); [`register`] checks them first.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::usage(m));
        if self.samples == 0 {
            return bad("--samples must be at least 1".into());
        }
        if self.init && self.init_candidates == 0 {
            return bad("--init-candidates must be at least 1".into());
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad(format!("--lr must be positive, not {}", self.lr));
        }
        if !(0.0..=1.0).contains(&self.warmup) {
            return bad(format!("--warmup takes a fraction in [0, 1], not {}", self.warmup));
        }
        if !(0.0..1.0).contains(&self.chamfer.trim) {
            return bad(format!("--trim must be in [0, 1), not {}", self.chamfer.trim));
        }
        if let OptimiserKind::Sgd { momentum } = self.optimiser {
            if !(0.0..1.0).contains(&momentum) {
                return bad(format!("--momentum must be in [0, 1), not {momentum}"));
            }
        }
        Ok(())
    }
}

impl Default for RegisterOptions {
    fn default() -> Self {
        RegisterOptions::DEFAULT
    }
}

/// The chamfer distance of a registration, in two readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChamferReport {
    /// Mean nearest-neighbour distance, averaged over the two directions (metres).
    pub mean_distance: f64,
    /// Mean squared distance summed over the two directions (m²): PyTorch3D's chamfer,
    /// the official FIND loss (×1e6 it is the paper's "µm", really mm²).
    pub squared: f64,
}

/// The result of a registration.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// The nine parameters.
    pub params: Params,
    /// The convention they are in.
    pub convention: Convention,
    /// The chamfer distance at `params`, on fresh samples (trimmed as the options say).
    pub chamfer: ChamferReport,
    /// Optimisation steps taken in all (initial refinements included).
    pub iterations: usize,
}

impl Registration {
    /// The JSON sidecar of a registration (what `find-register` writes beside the
    /// parameters, and `find-fit` in its report): the parameters in FIND's order with
    /// their convention, formula and units, the chamfer at the result both ways, and every
    /// option that produced it. `tool` names the writer.
    pub fn sidecar(
        &self,
        tool: &str,
        template: &std::path::Path,
        scan: &std::path::Path,
        options: &RegisterOptions,
    ) -> serde_json::Value {
        let c = self.convention;
        serde_json::json!({
            "tool": tool,
            "version": env!("CARGO_PKG_VERSION"),
            "template": template.display().to_string(),
            "scan": scan.display().to_string(),
            "order": ["tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz"],
            "params": self.params.to_f32_array(),
            "convention": c.name(),
            "transform": c.formula(),
            "units": {"translation": "m", "rotation": "rad (XYZ Euler)", "scale": "1"},
            "chamfer_mm": self.chamfer.mean_distance * 1e3,
            "chamfer_squared_mm2": self.chamfer.squared * 1e6,
            "chamfer_note": "chamfer_mm: mean nearest-neighbour distance averaged over both directions; \
                             chamfer_squared_mm2: PyTorch3D chamfer (mean squared distance, both directions summed) in mm^2, \
                             the FIND paper's 'um'",
            "iterations": self.iterations,
            "steps": options.steps,
            "optimiser": options.optimiser.name(),
            "lr": options.lr,
            "schedule": options.schedule.name(),
            "samples": options.samples,
            "distance": options.chamfer.distance.name(),
            "trim": options.chamfer.trim,
            "loss_weight": options.loss_weight,
            "init": options.init,
            "seed": options.seed,
        })
    }
}

/// Checks that a mesh can take part in a registration: it validates, has faces and a
/// non-zero area ([`Mesh::check_usable`] with [`crate::mesh::Needs::SURFACE`]). The caller
/// names the file.
pub fn check_mesh(mesh: &Mesh) -> Result<()> {
    mesh.check_usable(crate::mesh::Needs::SURFACE).map(|_| ())
}

use crate::seed::mix;

/// The seed of side `side` (0 template, 1 scan) at step `step` of phase `phase`.
fn step_seed(seed: u64, phase: u64, step: usize, side: u64) -> u64 {
    mix(mix(mix(seed) ^ phase) ^ ((step as u64) << 1 | side))
}

/// Samples of the moved template: their template-space points, their moved positions and
/// their faces.
struct TemplateSamples {
    local: Vec<Vec3>,
    moved: Vec<Vec3>,
    faces: Vec<u32>,
}

/// `n` area-weighted samples of `template` moved by `params` into the scratch mesh `moved`
/// (areas of the moved mesh, as the official code samples the registered mesh).
fn sample_template(
    template: &Mesh,
    moved: &mut Mesh,
    convention: Convention,
    params: &Params,
    n: usize,
    seed: u64,
) -> TemplateSamples {
    params.apply_all(convention, &template.positions, &mut moved.positions);
    let s = moved.sample_surface(n, seed);
    let local = s.positions(&template.positions, &template.faces);
    TemplateSamples { local, moved: s.positions(&moved.positions, &moved.faces), faces: s.face }
}

/// The work of one registration: the meshes, a scratch copy of the moved template, and
/// the scan's area table (the scan does not move: its table is built once, and shared by
/// the candidates of the initialisation, which run in parallel).
struct Problem<'a> {
    template: &'a Mesh,
    scan: &'a Mesh,
    scan_sampler: std::sync::Arc<Option<crate::mesh::SurfaceSampler>>,
    /// The faces' roles of the template and the scan ([`RegisterOptions::partial`]).
    roles: std::sync::Arc<Option<(Vec<Role>, Vec<Role>)>>,
    moved: Mesh,
    options: &'a RegisterOptions,
}

impl<'a> Problem<'a> {
    fn new(template: &'a Mesh, scan: &'a Mesh, options: &'a RegisterOptions) -> Self {
        let moved = Mesh::new(template.positions.clone(), template.faces.clone());
        // A scan that cannot be sampled gives no samples, as `Mesh::sample_surface` does.
        let scan_sampler =
            std::sync::Arc::new(crate::mesh::SurfaceSampler::new(&scan.positions, &scan.faces, None).ok());
        let roles = options.partial.then(|| (overlap::face_roles(template), overlap::face_roles(scan)));
        Problem { template, scan, scan_sampler, roles: std::sync::Arc::new(roles), moved, options }
    }

    /// Another problem on the same meshes and scan table, with its own scratch mesh.
    fn fork(&self) -> Problem<'a> {
        Problem {
            moved: self.moved.clone(),
            scan_sampler: self.scan_sampler.clone(),
            roles: self.roles.clone(),
            ..*self
        }
    }

    /// The nearest-neighbour pairs of a step's samples, trimmed, and restricted to where
    /// the scan has surface when the problem is partial.
    fn pairs(&self, sides: &Sides, trim: f32) -> chamfer::ChamferPairs {
        let ts = &sides.template;
        let mut pairs = chamfer::chamfer_pairs_of_trees(
            &ts.moved,
            &sides.template_tree,
            &sides.scan,
            &sides.scan_tree,
            trim,
        );
        if let Some((rt, rs)) = self.roles.as_ref() {
            let (a, b) = (overlap::sample_roles(rt, &ts.faces), overlap::sample_roles(rs, &sides.scan_faces));
            overlap::restrict(&mut pairs.keep_a, &a, &pairs.a_to_b, &b);
            overlap::restrict(&mut pairs.keep_b, &b, &pairs.b_to_a, &a);
        }
        pairs
    }

    /// The same samples as `scan.sample_surface_points(n, seed)`, from the cached table,
    /// with their faces.
    fn sample_scan(
        scan: &Mesh,
        sampler: &Option<crate::mesh::SurfaceSampler>,
        n: usize,
        seed: u64,
    ) -> (Vec<Vec3>, Vec<u32>) {
        match sampler {
            Some(s) => {
                let d = s.draw_seeded(n, seed);
                (d.positions(&scan.positions, &scan.faces), d.face)
            }
            None => (Vec::new(), Vec::new()),
        }
    }

    /// The template's and the scan's samples and their KD-trees, the two sides drawn and
    /// built in parallel (the scan's side does not depend on `params`).
    fn sides(&mut self, params: &Params, n: usize, seeds: (u64, u64)) -> Result<Sides> {
        let Problem { template, scan, scan_sampler, moved, options, .. } = self;
        let convention = options.convention;
        let (t, s) = rayon::join(
            || {
                let ts = sample_template(template, moved, convention, params, n, seeds.0);
                let tree = chamfer::PointTree::new(&ts.moved);
                (ts, tree)
            },
            || {
                let (y, faces) = Self::sample_scan(scan, scan_sampler, n, seeds.1);
                let tree = chamfer::PointTree::new(&y);
                (y, faces, tree)
            },
        );
        Ok(Sides { template: t.0, template_tree: t.1?, scan: s.0, scan_faces: s.1, scan_tree: s.2? })
    }

    /// The weighted loss and its gradient with respect to the nine parameters.
    fn loss_and_gradient(
        &mut self,
        params: &Params,
        n: usize,
        seed_t: u64,
        seed_s: u64,
    ) -> Result<(f64, [f64; 9])> {
        let sides = self.sides(params, n, (seed_t, seed_s))?;
        let o = self.options.chamfer;
        let (ts, y) = (&sides.template, &sides.scan);
        let pairs = self.pairs(&sides, o.trim);
        let value = chamfer::chamfer_of_pairs(&pairs, o.distance).total();
        let g = chamfer::gradient_wrt_a(&ts.moved, y, &pairs, o.distance);
        let grad = parameter_gradient(params, self.options.convention, &ts.local, &g);
        let w = self.options.loss_weight;
        Ok((w * value, grad.map(|v| v * w)))
    }

    /// Runs `steps` optimiser steps from `start`, the first `warm` of them on the warm-up
    /// sample count; `phase` separates the sample streams.
    fn optimise(
        &mut self,
        start: Params,
        steps: usize,
        warm: usize,
        schedule: Schedule,
        phase: u64,
        progress: &dyn Fn(),
    ) -> Result<Params> {
        let mut theta = start.to_array();
        let mut opt = crate::optim::Optimiser::<9>::new(self.options.optimiser);
        let few = match self.options.warmup_samples {
            0 => self.options.samples,
            n => n.min(self.options.samples),
        };
        for k in 0..steps {
            let p = Params::from_array(theta);
            let seed = self.options.seed;
            let n = if k < warm { few } else { self.options.samples };
            let (_, grad) =
                self.loss_and_gradient(&p, n, step_seed(seed, phase, k, 0), step_seed(seed, phase, k, 1))?;
            if grad.iter().any(|g| !g.is_finite()) {
                return Err(Error::new(
                    ErrorKind::Unreachable,
                    "the registration diverged (non-finite gradient)",
                )
                .with_fix("lower the learning rate"));
            }
            opt.step(&mut theta, &grad, schedule.lr(self.options.lr, k, steps));
            // Keep the scales away from zero (a collapsed template has no gradient back).
            for s in &mut theta[6..9] {
                if s.abs() < 1e-3 {
                    *s = 1e-3f64.copysign(*s);
                }
            }
            progress();
        }
        Ok(Params::from_array(theta))
    }

    /// The chamfer at `params` on samples drawn with `seed`.
    fn evaluate(&mut self, params: &Params, n: usize, seed: u64) -> Result<ChamferReport> {
        let sides = self.sides(params, n, (mix(seed ^ 0xE7A1), mix(seed ^ 0x5CA7)))?;
        let pairs = self.pairs(&sides, self.options.chamfer.trim);
        let sq = chamfer::chamfer_of_pairs(&pairs, Distance::Squared);
        let eu = chamfer::chamfer_of_pairs(&pairs, Distance::Euclidean);
        Ok(ChamferReport { mean_distance: 0.5 * eu.total(), squared: sq.total() })
    }

    /// [`Problem::score`] on the whole surfaces, whatever [`RegisterOptions::partial`] says.
    fn score_whole(&mut self, params: &Params, n: usize, seed: u64) -> Result<f64> {
        let roles = std::mem::replace(&mut self.roles, std::sync::Arc::new(None));
        let s = self.score(params, n, seed);
        self.roles = roles;
        s
    }

    /// How a refined candidate of the initialisation is judged: [`Problem::score_whole`],
    /// or for a partial comparison the scan → template direction alone, over the scan's own
    /// surface. Restricted both ways, the comparison lets a template turned or squashed
    /// into the scan's cap hide its parts; judged on the whole surfaces, a template taller
    /// than a scan cut low is penalised for the leg the scan lacks, and a foot turned on its
    /// side (the leg folded into the foot) scored lower than the foot upright (a find-shapes
    /// foot onto itself cut at 5 cm: turned 92°, 5.4 mm, against 1.8 mm upright). Every point
    /// of the scan's surface must be near the template, however the template is placed.
    fn score_refined(&mut self, params: &Params, n: usize, seed: u64) -> Result<f64> {
        if self.roles.is_none() {
            return self.score_whole(params, n, seed);
        }
        let sides = self.sides(params, n, (mix(seed ^ 0xE7A1), mix(seed ^ 0x5CA7)))?;
        let pairs = self.pairs(&sides, self.options.chamfer.trim);
        Ok(chamfer::chamfer_of_pairs(&pairs, self.options.chamfer.distance).backward)
    }

    fn score(&mut self, params: &Params, n: usize, seed: u64) -> Result<f64> {
        let r = self.evaluate(params, n, seed)?;
        Ok(match self.options.chamfer.distance {
            Distance::Squared => r.squared,
            Distance::Euclidean => r.mean_distance,
        })
    }
}

/// One step's samples of both meshes and their trees.
struct Sides {
    template: TemplateSamples,
    template_tree: chamfer::PointTree,
    scan: Vec<Vec3>,
    scan_faces: Vec<u32>,
    scan_tree: chamfer::PointTree,
}

/// `∂L/∂θ` for the nine parameters from `g = ∂L/∂x` at samples `x = M (s ⊙ p) + t`.
pub fn parameter_gradient(params: &Params, convention: Convention, local: &[Vec3], g: &[DVec3]) -> [f64; 9] {
    let m = params.linear(convention);
    let dm = params.linear_derivatives(convention);
    let mut sum_g = DVec3::ZERO;
    let mut h = DMat3::ZERO; // H = Σ g pᵀ: column b is Σ g p_b
    for (p, g) in local.iter().zip(g) {
        let p = p.as_dvec3();
        sum_g += *g;
        h.x_axis += *g * p.x;
        h.y_axis += *g * p.y;
        h.z_axis += *g * p.z;
    }
    let s = params.scale;
    let gs = DMat3::from_cols(h.x_axis * s.x, h.y_axis * s.y, h.z_axis * s.z);
    let frob =
        |a: &DMat3, b: &DMat3| a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis) + a.z_axis.dot(b.z_axis);
    [
        sum_g.x,
        sum_g.y,
        sum_g.z,
        frob(&gs, &dm[0]),
        frob(&gs, &dm[1]),
        frob(&gs, &dm[2]),
        m.x_axis.dot(h.x_axis),
        m.y_axis.dot(h.y_axis),
        m.z_axis.dot(h.z_axis),
    ]
}

/// How many times larger the scan is than the template (square root of the area ratio).
fn size_ratio(template: &Mesh, scan: &Mesh) -> f64 {
    (scan.area() / template.area()).sqrt()
}

/// Registers `template` to `scan`. `progress` is called after every optimisation step
/// ([`RegisterOptions::total_steps`] calls in all).
///
/// Fails when a mesh is empty, degenerate or has non-finite coordinates (the message says
/// which, "template" or "scan"), when the scan's size is more than 10× off the template's
/// (usually millimetres against metres), and when the result is still far from the scan
/// (mean distance above [`RegisterOptions::max_mean_distance`]).
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN distance must fail the check too
pub fn register(
    template: &Mesh,
    scan: &Mesh,
    options: &RegisterOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Registration> {
    options.check()?;
    check_mesh(template).map_err(|e| e.at("template"))?;
    check_mesh(scan).map_err(|e| e.at("scan"))?;
    let ratio = size_ratio(template, scan);
    if !(0.1..=10.0).contains(&ratio) {
        return Err(Error::invalid_data(format!(
            "the scan is {ratio:.3} times the size of the template, too far apart to register"
        ))
        .with_fix("bring both to metres (a scan in millimetres needs scaling by 0.001)"));
    }
    let mut problem = Problem::new(template, scan, options);
    let eval_samples = options.samples.max(2000);
    let mut iterations = 0;
    let start = if options.init {
        let mt = init::surface_moments(template);
        let ms = init::surface_moments(scan);
        let mut candidates = init::candidates(&mt, &ms, options.convention);
        // The scan as it stands is a candidate too: one placed in the template's frame
        // already (find-fit scan places scans by their geometry) starts there.
        let start = options.start.unwrap_or(Params::IDENTITY);
        candidates.push(start);
        // With `max_turn`, the starts near the given one and those turned further are two
        // groups, each with its best few refined: a far one is taken only when it ends
        // clearly lower (FAR_START_MARGIN).
        let r0 = params::euler_xyz_matrix(start.rotation);
        let near = |c: &Params| {
            options.max_turn.is_none_or(|turn| {
                params::rotation_angle_between(params::euler_xyz_matrix(c.rotation), r0) <= turn
            })
        };
        // Score every candidate on the same samples, refine the best few. Candidates are
        // judged on the whole surfaces even for a partial comparison: restricted to where
        // the scan has surface, a template turned into the scan's cap would hide from it.
        let n_score = options.samples.min(2000);
        let mut scored = Vec::with_capacity(candidates.len());
        for c in &candidates {
            scored.push((problem.score_whole(c, n_score, options.seed ^ 0x1417)?, *c));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The best few of each group are refined side by side (each on its own sample
        // stream, so the result does not depend on the threads), then the best kept.
        let few = options.init_candidates.max(1);
        let chosen: Vec<(usize, (bool, Params))> = [true, false]
            .into_iter()
            .flat_map(|n| scored.iter().filter(move |c| near(&c.1) == n).take(few).map(move |c| (n, c.1)))
            .enumerate()
            .collect();
        let refined: Vec<Result<(bool, f64, Params)>> = chosen
            .into_par_iter()
            .map(|(i, (n, c))| {
                let mut p = problem.fork();
                let refined = p.optimise(
                    c,
                    options.init_steps,
                    options.init_steps,
                    Schedule::Constant,
                    1 + i as u64,
                    progress,
                )?;
                Ok((n, p.score_refined(&refined, eval_samples, options.seed ^ 0x2417)?, refined))
            })
            .collect();
        let (mut best_near, mut best_far) = (None::<(f64, Params)>, None::<(f64, Params)>);
        for r in refined {
            let (n, s, refined) = r?;
            iterations += options.init_steps;
            let best = if n { &mut best_near } else { &mut best_far };
            if best.is_none_or(|(b, _)| s < b) {
                *best = Some((s, refined));
            }
        }
        match (best_near, best_far) {
            (Some(n), Some(f)) if f.0 >= FAR_START_MARGIN * n.0 => n.1,
            (_, Some(f)) => f.1,
            (Some(n), None) => n.1,
            (None, None) => Params::IDENTITY,
        }
    } else {
        options.start.unwrap_or(Params::IDENTITY)
    };
    let warm = (options.warmup * options.steps as f64).round() as usize;
    let params = problem.optimise(start, options.steps, warm, options.schedule, 0, progress)?;
    iterations += options.steps;
    let chamfer = problem.evaluate(&params, eval_samples, options.seed ^ 0x3417)?;
    let limit = options.max_mean_distance.unwrap_or(0.02 * template.diagonal() as f64);
    if !(chamfer.mean_distance <= limit) {
        return Err(Error::new(
            ErrorKind::Unreachable,
            format!(
                "the registration did not converge: the mean distance to the scan is {:.2} mm (limit {:.2} mm)",
                chamfer.mean_distance * 1e3,
                limit * 1e3
            ),
        )
        .with_fix(if options.init {
            "check that the scan is a foot in metres; for a partial scan try a trimmed chamfer"
        } else {
            "turn the initialisation on, or start from parameters closer to the scan"
        }));
    }
    Ok(Registration { params, convention: options.convention, chamfer, iterations })
}

/// The chamfer between the template moved by `params` and the scan, on `samples` fresh
/// samples per side drawn with `seed` (trimmed by `options.trim`).
pub fn evaluate(
    template: &Mesh,
    scan: &Mesh,
    params: &Params,
    convention: Convention,
    samples: usize,
    options: ChamferOptions,
    seed: u64,
) -> Result<ChamferReport> {
    check_mesh(template).map_err(|e| e.at("template"))?;
    check_mesh(scan).map_err(|e| e.at("scan"))?;
    let opts =
        RegisterOptions { convention, chamfer: options, samples: samples.max(1), ..RegisterOptions::WHOLE };
    Problem::new(template, scan, &opts).evaluate(params, samples.max(1), seed)
}

/// `find-register --overlay`: the scan (grey) and the registered template (orange) laid
/// over each other from both sides and above ([`crate::render::preview::pair_views`],
/// 320 px each), under a title naming the scan, a legend, and the registration's mean
/// distance, squared chamfer and scales. RGB, `(width, height, pixels)`.
pub fn overlay_picture(
    scan: &Mesh,
    registered: &Mesh,
    registration: &Registration,
    name: &str,
) -> Result<(usize, usize, Vec<u8>)> {
    let (w, h, px) = crate::render::preview::pair_views(scan, registered, 320)?;
    let p = registration.params.to_f32_array();
    let c = &registration.chamfer;
    let header = crate::render::text::Header {
        title: format!("{name}: the template registered to the scan"),
        legend: vec![
            ([204, 204, 204], "the scan"),
            ([255, 140, 38], "the registered template"),
            ([230, 172, 121], "both, blended (a band of one colour: that surface sticks out)"),
        ],
        notes: vec![format!(
            "mean surface distance {:.2} mm (both ways), squared chamfer {:.2} mm^2, scale {:.3} {:.3} {:.3}, {} iterations",
            c.mean_distance * 1e3,
            c.squared * 1e6,
            p[6],
            p[7],
            p[8],
            registration.iterations
        )],
        captions: vec!["from -Y", "from +Y", "from above"],
    };
    Ok(crate::render::text::with_header((w, h, &px), &header))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::register::params::rotation_angle_between;

    /// The defaults pass; each broken option is refused as a usage error naming its flag,
    /// by `register` itself too.
    #[test]
    fn options_no_registration_can_run_with_are_refused_naming_the_flag() {
        RegisterOptions::DEFAULT.check().unwrap();
        let d = RegisterOptions::DEFAULT;
        let sgd = |momentum| RegisterOptions { optimiser: OptimiserKind::Sgd { momentum }, lr: 1e-5, ..d };
        sgd(0.9).check().unwrap();
        let cases = [
            (RegisterOptions { samples: 0, ..d }, "--samples"),
            (RegisterOptions { init_candidates: 0, ..d }, "--init-candidates"),
            (RegisterOptions { lr: f64::NAN, ..d }, "--lr"),
            (RegisterOptions { warmup: 1.5, ..d }, "--warmup"),
            (RegisterOptions { chamfer: ChamferOptions { trim: 1.0, ..d.chamfer }, ..d }, "--trim"),
            (sgd(1.0), "--momentum"),
        ];
        let foot = crate::shapes::foot(3);
        for (options, flag) in cases {
            crate::testing::assert_usage_naming(options.check(), flag);
            crate::testing::assert_usage_naming(register(&foot, &foot, &options, &|| {}).map(|_| ()), flag);
        }
        assert_eq!(RegisterOptions::default_lr(OptimiserKind::Adam), d.lr);
    }

    #[test]
    fn parameter_gradient_matches_finite_differences() {
        let foot = crate::shapes::foot(5);
        let truth = Params {
            translation: DVec3::new(0.01, 0.02, -0.01),
            rotation: DVec3::new(0.3, -0.2, 0.4),
            scale: DVec3::new(1.1, 0.9, 1.05),
        };
        let scan = truth.apply_mesh(Convention::RowVector, &foot);
        let at = Params {
            translation: DVec3::new(0.0, 0.015, 0.0),
            rotation: DVec3::new(0.25, -0.1, 0.5),
            scale: DVec3::new(1.0, 1.0, 1.1),
        };
        for convention in [Convention::RowVector, Convention::ColumnVector] {
            for distance in [Distance::Squared, Distance::Euclidean] {
                let opts = RegisterOptions {
                    samples: 300,
                    convention,
                    chamfer: ChamferOptions { distance, trim: 0.1 },
                    ..RegisterOptions::DEFAULT
                };
                let mut pb = Problem::new(&foot, &scan, &opts);
                let sides = pb.sides(&at, 300, (1, 2)).unwrap();
                let (ts, y) = (sides.template, sides.scan);
                let pairs = chamfer::chamfer_pairs(&ts.moved, &y, 0.1).unwrap();
                let g = chamfer::gradient_wrt_a(&ts.moved, &y, &pairs, distance);
                let grad = parameter_gradient(&at, convention, &ts.local, &g);
                // The loss with the samples' template points, the pairs and the trim fixed.
                let loss = |p: &Params| -> f64 {
                    let m = p.linear(convention);
                    let x: Vec<DVec3> =
                        ts.local.iter().map(|q| m * (p.scale * q.as_dvec3()) + p.translation).collect();
                    let f = |d2: f64| if distance == Distance::Squared { d2 } else { d2.sqrt() };
                    let (mut fw, mut nf, mut bw, mut nb) = (0.0, 0.0, 0.0, 0.0);
                    for (i, &j) in pairs.a_to_b.index.iter().enumerate() {
                        if pairs.keep_a[i] {
                            fw += f(x[i].distance_squared(y[j as usize].as_dvec3()));
                            nf += 1.0;
                        }
                    }
                    for (j, &i) in pairs.b_to_a.index.iter().enumerate() {
                        if pairs.keep_b[j] {
                            bw += f(x[i as usize].distance_squared(y[j].as_dvec3()));
                            nb += 1.0;
                        }
                    }
                    fw / nf + bw / nb
                };
                let a = at.to_array();
                let of_values = |v: &[f64]| loss(&Params::from_values(v).expect("nine values"));
                for k in 0..9 {
                    let fd = crate::testing::central_difference(&of_values, &a, k, 1e-5);
                    let tol = 1e-3 * grad.iter().map(|v| v.abs()).fold(0.0, f64::max);
                    assert!(
                        (fd - grad[k]).abs() < tol,
                        "{convention:?} {distance:?} param {k}: {fd} vs {}",
                        grad[k]
                    );
                }
            }
        }
    }

    #[test]
    fn recovers_a_transform_of_a_small_foot() {
        let foot = crate::shapes::foot(8);
        let truth = Params {
            translation: DVec3::new(0.03, -0.04, 0.02),
            rotation: DVec3::new(2.2, -0.9, -2.7),
            scale: DVec3::new(1.15, 0.85, 1.05),
        };
        let scan = truth.apply_mesh(Convention::RowVector, &foot);
        let opts = RegisterOptions { samples: 1500, steps: 250, init_steps: 25, ..RegisterOptions::DEFAULT };
        let r = register(&foot, &scan, &opts, &|| {}).unwrap();
        let angle = rotation_angle_between(r.params.linear(opts.convention), truth.linear(opts.convention));
        let dt = (r.params.translation - truth.translation).length();
        let ds = ((r.params.scale - truth.scale) / truth.scale).abs().max_element();
        assert!(angle.to_degrees() < 1.5, "rotation off by {}°", angle.to_degrees());
        assert!(dt < 1.5e-3, "translation off by {} mm", dt * 1e3);
        assert!(ds < 0.01, "scale off by {} %", ds * 100.0);
        assert_eq!(r.iterations, opts.total_steps());
    }

    /// With `max_turn`, a start near the identity is preferred, yet the answer turned far
    /// from it (here 150° about the long axis and 40° about Z) is still found when it ends
    /// far lower, and both groups are refined (the iteration count says so).
    #[test]
    fn a_far_turn_is_taken_when_it_ends_far_lower() {
        let foot = crate::shapes::foot(8);
        let truth = Params {
            translation: DVec3::new(0.01, -0.02, 0.01),
            rotation: DVec3::new(2.6, 0.0, 0.7),
            scale: DVec3::new(1.05, 0.95, 1.0),
        };
        let scan = truth.apply_mesh(Convention::RowVector, &foot);
        let opts = RegisterOptions {
            samples: 1500,
            steps: 250,
            init_steps: 25,
            max_turn: Some(std::f64::consts::FRAC_PI_4),
            ..RegisterOptions::DEFAULT
        };
        let r = register(&foot, &scan, &opts, &|| {}).unwrap();
        let angle = rotation_angle_between(r.params.linear(opts.convention), truth.linear(opts.convention));
        assert!(angle.to_degrees() < 1.5, "rotation off by {}°", angle.to_degrees());
        // The far group's best few and the near group's (here the identity alone).
        let one_group = opts.steps + opts.init_candidates * opts.init_steps;
        assert!(r.iterations > one_group && r.iterations <= opts.total_steps(), "{} steps", r.iterations);
    }

    #[test]
    fn sgd_with_momentum_converges_from_near_the_answer() {
        // The official stage 1: SGD, momentum 0.9, on 1e4 × chamfer; a larger lr than the
        // official 1e-5 (stable while lr · 4e4 < 3.8 for the translation) so a few hundred steps suffice.
        let foot = crate::shapes::foot(8);
        let truth = Params {
            translation: DVec3::new(0.005, -0.004, 0.003),
            rotation: DVec3::new(0.06, -0.05, 0.08),
            scale: DVec3::new(1.04, 0.97, 1.02),
        };
        let scan = truth.apply_mesh(Convention::RowVector, &foot);
        let opts = RegisterOptions {
            samples: 1500,
            steps: 300,
            init: false,
            optimiser: OptimiserKind::Sgd { momentum: 0.9 },
            lr: 5e-5,
            schedule: Schedule::Constant,
            ..RegisterOptions::DEFAULT
        };
        let r = register(&foot, &scan, &opts, &|| {}).unwrap();
        let angle = rotation_angle_between(r.params.linear(opts.convention), truth.linear(opts.convention));
        let dt = (r.params.translation - truth.translation).length();
        assert!(angle.to_degrees() < 1.0, "rotation off by {}°", angle.to_degrees());
        assert!(dt < 1e-3, "translation off by {} mm", dt * 1e3);
        assert_eq!(r.iterations, 300);
    }

    #[test]
    fn bad_input_is_refused_with_a_reason() {
        let foot = crate::shapes::foot(3);
        let opts = RegisterOptions { samples: 100, steps: 2, init_steps: 1, ..RegisterOptions::DEFAULT };
        let empty = Mesh::default();
        let e = register(&foot, &empty, &opts, &|| {}).unwrap_err().to_string();
        assert!(e.starts_with("scan: ") && e.contains("no faces"), "{e}");
        let flat = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], vec![[0, 1, 2]]);
        let e = register(&flat, &foot, &opts, &|| {}).unwrap_err().to_string();
        assert!(e.starts_with("template: ") && e.contains("zero surface area"), "{e}");
        let mut nan = foot.clone();
        nan.positions[3].y = f32::NAN;
        assert!(register(&foot, &nan, &opts, &|| {}).unwrap_err().to_string().contains("vertex 3"));
        let mm = Params { scale: DVec3::splat(1000.0), ..Params::IDENTITY }
            .apply_mesh(Convention::RowVector, &foot);
        assert!(register(&foot, &mm, &opts, &|| {}).unwrap_err().to_string().contains("millimetres"));
        // Far away without initialisation: too few steps to get there, so it fails clearly.
        let far = Params { translation: DVec3::new(3.0, 0.0, 0.0), ..Params::IDENTITY }
            .apply_mesh(Convention::RowVector, &foot);
        let no_init = RegisterOptions { init: false, ..opts.clone() };
        let e = register(&foot, &far, &no_init, &|| {}).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unreachable, "{e}");
        assert!(e.to_string().contains("did not converge"), "{e}");
        assert!(register(&foot, &foot, &RegisterOptions { lr: -1.0, ..opts }, &|| {}).is_err());
    }
}
