//! Fitting to a scan. [`fit_scan`] fits one scan (a mesh file, no dataset folder): stage 1
//! registers the template to the scan (9 DoF, robust start by default: principal axes and
//! flips, so the scan may be anywhere), stage 3 optimises the shape, pose and texture codes
//! by chamfer (and texture, for a textured scan) with Adam — the same machinery as
//! `find-train fit` ([`crate::train::Trainer::for_fit`]), on one scan. The fitted mesh is
//! [`TrainedModel::sample`] at the codes, placed onto the scan.

use std::path::{Path, PathBuf};

use candle_core::Device;

use super::MeshFile;
use crate::error::{Error, Result};
use crate::measure::Side;
use crate::mesh::Mesh;
use crate::mesh::{mirror_y, vertex_mean};
use crate::model::{CodeSet, Footedness, Placement, ScanCodes, Supervision, TrainedModel};
use crate::register::Params;
use crate::train::dataset::{Entry, Scan};
use crate::train::{CodeIndex, Data, Event, LogRow, Plan, TrainConfig, Trainer};

/// Within how far (radians) of a scan placed by its geometry the registration's starts are
/// preferred ([`crate::register::RegisterOptions::max_turn`]): it is upright and heel → toe
/// as a rule, and the template's foot axis lies about 11° off its X. A start turned over
/// (the sole up) or end to end can score a little lower on a cut scan and leaves the fit
/// upside down, 5 mm off and its girths 20 mm low.
pub const LOCATED_MAX_TURN: f64 = std::f64::consts::FRAC_PI_4;

/// How many times further from the scan than the registration alone a fit may end before
/// it counts as diverged ...
pub const DIVERGED_RATIO: f64 = 2.0;

/// ... and by more than this (metres).
pub const DIVERGED_SLACK: f64 = 0.001;

/// How to fit a scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanFitOptions {
    /// Adam steps over the codes.
    pub steps: usize,
    /// Their learning rate.
    pub lr: f64,
    /// Surface samples per side of the chamfer (and of the registration).
    pub samples: usize,
    /// Registration steps.
    pub register_steps: usize,
    /// Start the registration from the best of principal axes, their flips and the scan as
    /// it stands (else the identity).
    pub register_init: bool,
    /// Which foot the scan is: from its geometry ([`crate::foot::locate()`]) or given. A right
    /// foot is mirrored into a left one for the (left-foot) model, and back after.
    pub side: Side,
    /// Place the scan by its geometry first ([`crate::foot::locate()`]: the foot alone, floor
    /// fragments left out, in the canonical frame) — the fit then also comes out in that
    /// frame, ready to measure. Off: the scan as it is, anywhere (principal axes start).
    pub locate: bool,
    /// Compare only where the scan has surface ([`crate::geometry::overlap`]): a scan cut
    /// lower than the template, capped or open, standing without a sole, does not pull the
    /// model onto its cap or into its openings.
    pub partial: bool,
    /// λ_smooth on the deformed template (0: the frozen network's displacements are smooth
    /// already; the term's edge-length part would shrink the foot).
    pub smooth: f64,
    /// Fraction of the largest nearest distances dropped in each direction of the chamfer
    /// (registration and codes), for partial scans: 0 keeps every match.
    pub trim: f32,
    /// Weight of the prior on the codes ([`crate::train::trainer::CodePrior`]: the mean
    /// squared σ-distance from the model's code distribution, per kind); 0: none. A full
    /// scan constrains every code; a partial one (with `trim`) leaves the codes of what it
    /// lacks free, and the prior keeps them among the trained feet.
    pub weight_prior: f64,
    /// Fit the codes and the registration on the template decimated to about this many
    /// faces when it has more than twice as many ([`COARSE_SHARE`]), then sample the
    /// network at the template's own vertices: FIND is a field over the template's surface,
    /// so the codes fitted at 2,000 faces describe the same foot at 88,000. 0: fit at the
    /// template's own resolution.
    pub fit_faces: usize,
    /// Iterations of the detail stage ([`crate::register::nonrigid::deform`]): the model's
    /// foot at the fitted codes, at the template's resolution, deformed onto the scan along
    /// its normals, smoothly, and (with `partial`) only where the scan has surface; 0: the
    /// model's foot alone. The network's shape space does not follow every foot (the real
    /// retail scans: toes 5 mm long, the lateral forefoot 5 mm wide, the ball girth 10–12
    /// mm low); the detail stage keeps the template's vertices and faces (its
    /// correspondences) and what the scan lacks from the model.
    pub refine: usize,
    /// Seed of the samples.
    pub seed: u64,
    /// A PCA model's alternations of registration and coefficients
    /// ([`crate::pca::fit::PcaFitOptions::iterations`]); FIND fits do not use it.
    pub pca_iterations: usize,
    /// A PCA model's prior weight ([`crate::pca::fit::PcaFitOptions::prior`]); FIND fits do
    /// not use it.
    pub pca_prior: f64,
}

pub use super::coarse::COARSE_SHARE;

impl Default for ScanFitOptions {
    fn default() -> Self {
        ScanFitOptions {
            steps: 300,
            lr: 1e-2,
            samples: 5000,
            register_steps: 400,
            register_init: true,
            side: Side::Auto,
            locate: true,
            partial: true,
            smooth: 0.0,
            trim: 0.0,
            weight_prior: 0.0,
            fit_faces: 2000,
            refine: 40,
            seed: 0,
            pca_iterations: crate::pca::fit::PcaFitOptions::DEFAULT_ITERATIONS,
            pca_prior: crate::pca::fit::PcaFitOptions::DEFAULT_PRIOR,
        }
    }
}

impl ScanFitOptions {
    /// Refuses options no fit can run with, as a usage error naming the flag (the
    /// package's keywords are the flags' names): at least one step and one sample, a
    /// positive rate, a trim in [0, 0.5), prior weights finite and not negative.
    pub fn check(&self) -> Result<()> {
        if self.steps == 0 || self.samples == 0 {
            return Err(Error::usage(format!(
                "--steps and --samples must be at least 1 (got {} and {})",
                self.steps, self.samples
            )));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::usage(format!("--lr must be a positive number, not {}", self.lr)));
        }
        if !(0.0..0.5).contains(&self.trim) {
            return Err(Error::usage(format!(
                "--trim takes a fraction in [0, 0.5): the share of the worst matches to drop, not {}",
                self.trim
            )));
        }
        let weights = [
            ("--weight-prior", self.weight_prior),
            ("--pca-prior", self.pca_prior),
            ("--weight-smooth", self.smooth),
        ];
        if let Some((flag, w)) = weights.iter().find(|(_, w)| !(w.is_finite() && *w >= 0.0)) {
            return Err(Error::usage(format!("{flag} must be a finite number ≥ 0, not {w}")));
        }
        Ok(())
    }
}

/// A fitted scan.
#[derive(Debug, Clone)]
pub struct ScanFit {
    /// The model's mesh at the fitted codes, with vertex colours, on the scan (its frame).
    pub mesh: Mesh,
    /// The same mesh in the scan's canonical frame (+X heel → toe, +Z up, heel's back at
    /// x = 0, floor at z = 0): what `find-measure` takes. The scan's own frame when it was
    /// not placed by its geometry ([`ScanFitOptions::locate`] off).
    pub canonical: Mesh,
    /// Scan → canonical frame (identity without [`ScanFitOptions::locate`]).
    pub frame: crate::geometry::Frame,
    /// Canonical → the levelled frame the registration and codes were fitted in (a turn
    /// about Y standing the sole level under the heel and the forefoot, as FIND's template
    /// stands: [`crate::foot::level::level`]); the identity without locating.
    pub level: crate::geometry::Frame,
    /// Whether the scan was fitted as a right foot.
    pub right: bool,
    /// How the scan was read, in words (convention, side, what was left out).
    pub notes: Vec<String>,
    /// The fitted codes.
    pub codes: CodeSet,
    /// The registration (official order, row-vector convention) in the centred frame.
    pub registration: Params,
    /// The scan's vertex mean (after mirroring a right foot), added back after the
    /// registration.
    pub centre: glam::Vec3,
    /// Mean point-to-surface distance to the scan after the registration alone (metres).
    pub registered: f64,
    /// The same after fitting the codes (metres), at the resolution fitted at.
    pub fitted: f64,
    /// The same after the detail stage (metres); `None` without one.
    pub refined: Option<f64>,
    /// The model's foot at the fitted codes before the detail stage, in the canonical frame
    /// (`None` without one: [`ScanFit::canonical`] is the model's foot then).
    pub model: Option<Mesh>,
    /// The number of template faces the codes were fitted at.
    pub fitted_faces: usize,
    /// Every code step's loss terms.
    pub log: Vec<LogRow>,
    /// Where the time went: each phase's name and wall-clock seconds, in order (report.json's
    /// `phase_seconds`).
    pub phases: Vec<(&'static str, f64)>,
}

/// Fits `model` (frozen) on `template` (in the model's frame) to `scan` (metres, anywhere).
/// `work` is a scratch folder for the optimiser's checkpoints (created, and removed before
/// returning); `events` sees the registration and every step.
pub fn fit_scan(
    model: &TrainedModel,
    template: MeshFile,
    scan: MeshFile,
    options: &ScanFitOptions,
    work: &Path,
    events: &mut dyn FnMut(Event),
) -> Result<ScanFit> {
    let (template, template_path, scan, scan_path) = (template.mesh, template.path, scan.mesh, scan.path);
    model.check_template(template, template_path)?;
    crate::register::check_mesh(scan).map_err(|e| e.at("scan").with_path(scan_path))?;
    options.check()?;
    let mut clock = Phases::start();
    let mut notes = Vec::new();
    let (mut mesh, frame, detected, flat_top, levelled) = if options.locate {
        let (foot, survey) =
            crate::foot::locate(scan, crate::foot::FootChoice::Only).map_err(|e| e.with_path(scan_path))?;
        let mut m = foot.part_of(scan);
        foot.frame.transform_mesh(&mut m);
        // Levelled along the foot, as FIND's template stands (its sole within a few degrees
        // of its XY plane): a leg cut that leans back from the sole would leave the scan
        // pitched against the template's start.
        let points: Vec<glam::DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
        let level = crate::foot::level::level(&points);
        let levelled = crate::geometry::Frame { rotation: level, translation: glam::DVec3::ZERO };
        levelled.transform_mesh(&mut m);
        // The fit comes out in the located frame (as find-slice places the scan: the leg up,
        // the heel's back at x = 0), not the levelled one, so that a fit and its scan are in
        // one frame: a foot scanned in the air, its toes 15° down, is levelled by 15°.
        let frame = foot.frame;
        // The side from the scan's keypoints when it carries them (find-synth's scans and
        // find-slice's output keep them; find-measure reads them first too), else from the
        // geometry, whose arch and hallux cues a rough standing scan can turn.
        let (right, from) = match crate::measure::keypoint_side(&m) {
            Some(r) => (r, "from its keypoints"),
            None => (foot.right, "from the geometry"),
        };
        notes.push(format!(
            "read as: {}; a {} foot {from} (up from {})",
            foot.convention(),
            if right { "right" } else { "left" },
            foot.up_from
        ));
        if let Some(o) = survey.others_text() {
            notes.push(format!("left out: {o}"));
        }
        (m, frame, Some(right), foot.top == crate::foot::Top::Flat, levelled)
    } else {
        (scan.clone(), crate::geometry::Frame::IDENTITY, None, false, crate::geometry::Frame::IDENTITY)
    };
    // What the detail stage deforms onto: the scan in the frame the fit comes out in, its
    // flat cut at the leg (a retail scan's closed top) marked as the cap no scanner saw.
    let mut target = (options.refine > 0).then(|| mesh.clone());
    // The scan as located (before any mirroring), for the fit's faces over its closed sole.
    let located = mesh.clone();
    if let Some(t) =
        target.as_mut().filter(|t| options.partial && t.face_mask(crate::mesh::CAP_ATTRIBUTE).is_none())
    {
        if flat_top {
            crate::foot::mark_flat_top(t);
        }
    }
    let right = match (options.side, detected) {
        (Side::Right, _) => true,
        (Side::Left, _) => false,
        (Side::Auto, Some(r)) => r,
        (Side::Auto, None) => false,
    };
    if let (Side::Left | Side::Right, Some(r)) = (options.side, detected) {
        if r != right {
            notes.push(format!(
                "side: given as {}, though the scan reads as a {} foot",
                if right { "right" } else { "left" },
                if r { "right" } else { "left" }
            ));
        }
    }
    if right {
        notes.push("a right foot: mirrored for the left-foot model, and back".into());
    }
    let footedness = if right { Footedness::Right } else { Footedness::Left };
    let entry = Entry {
        index: 0,
        foot: "fit".into(),
        scan: "0".into(),
        obj: scan_path.to_path_buf(),
        mtl: None,
        png: None,
        footedness,
        pose: Vec::new(),
        pose_vector: [0.0; 8],
        keypoints: None,
    };
    if right {
        mirror_y(&mut mesh);
    }
    let centre = vertex_mean(&mesh);
    for p in &mut mesh.positions {
        *p -= centre;
    }
    // The template's cap (FIND's ankle slice) is not a scanned surface either: marked from
    // its flat top when it carries no mask (and taken off the outputs again), once, before
    // the decimation below carries it across.
    let mut full = template.clone();
    let marked = options.partial && full.face_mask(crate::mesh::CAP_ATTRIBUTE).is_none() && {
        let n = crate::foot::mark_flat_top(&mut full);
        if n == 0 {
            notes.push(
                "the template has no cap mask and no flat top: its ankle slice is compared as surface \
                 (--cap-mask gives its faces, e.g. FIND's templ_masked_faces.npy)"
                    .into(),
            );
        }
        n > 0
    };
    // The codes are fitted on a decimation of a fine template (see ScanFitOptions::fit_faces).
    clock.lap("locate");
    let coarse = super::coarse::coarse_template(&full, options.fit_faces)
        .map_err(|e| e.at("template").with_path(template_path))?;
    clock.lap("decimate");
    let fitted_at = coarse.as_ref().unwrap_or(&full);
    let fitted_faces = fitted_at.faces.len();
    let offset = model.input_offset();
    let mut input = fitted_at.clone();
    for p in &mut input.positions {
        *p -= offset;
    }
    let index = CodeIndex::new(std::slice::from_ref(&entry), Supervision::Unsupervised);
    let data = Data {
        template: input,
        frame: model.frame.clone(),
        // The steps' texture samples are drawn from one pool on the scan, whose trunk
        // features the frozen network computes once.
        texture_pools: vec![Some(
            crate::train::trainer::fit_texture_pool(&mesh, options.seed)
                .map_err(|e| e.with_path(scan_path))?,
        )],
        scans: vec![Scan { entry, mesh, centre }],
        index,
    };
    let mut config = TrainConfig::new(scan_path.to_path_buf(), template_path.to_path_buf());
    config.supervision = Supervision::Unsupervised;
    config.seed = options.seed;
    config.chamfer_samples = options.samples;
    config.chamfer_trim = options.trim;
    config.partial = options.partial;
    config.register.samples = options.samples;
    config.register.steps = options.register_steps;
    // A scan placed by its geometry is in the template's frame already (+X heel → toe, +Z
    // up): the registration's search over principal axes has that start among its
    // candidates, and judges them on the whole surfaces.
    config.register.init = options.register_init;
    if options.locate {
        config.register.max_turn = Some(LOCATED_MAX_TURN);
    }
    config.refine.steps = options.steps;
    config.refine.lr = options.lr;
    config.weights.smooth = options.smooth;
    config.checkpoint_every = options.steps + 1;
    config.code_prior = options.weight_prior;
    let mut trainer = fit_trainer(model, config, data, &Device::Cpu)?;
    let scratch = ScratchDir::create(work)?;
    let mut distances = Vec::new();
    clock.lap("setup");
    trainer.run(&scratch.0, &Plan::fit(), &mut |e| {
        if let Event::StageDone(stage, d) = &e {
            distances.push(*d);
            clock.lap(if *stage == 1 { "register" } else { "codes" });
        }
        events(e)
    })?;
    let (shape, pose, texture) = trainer.codes()?;
    let codes = CodeSet {
        shape: shape.row(0).to_vec(),
        pose: pose.as_ref().map(|p| p.row(0).to_vec()).unwrap_or_default(),
        texture: texture.row(0).to_vec(),
    };
    let registration = trainer.registrations().and_then(|r| r.first().copied()).expect("stage 1 ran");
    let scan_codes = ScanCodes {
        name: "fit-0".into(),
        foot: "fit".into(),
        shape: 0,
        pose: pose.as_ref().map(|_| 0),
        texture: 0,
        registration: 0,
        centre: centre.to_array(),
        footedness,
        pose_labels: Vec::new(),
        pose_vector: [0.0; 8],
    };
    let placement = Placement::Scan { scan: Box::new(scan_codes), registration };
    // The model's foot at the template's own resolution.
    let mut canonical = model.sample(&full, &codes, &placement)?;
    clock.lap("sample");
    let (mut model_mesh, refined) = match &target {
        Some(t) => {
            let nonrigid = crate::register::nonrigid::NonRigidOptions {
                iterations: options.refine,
                partial: options.partial,
                seed: options.seed,
                ..Default::default()
            };
            let before = canonical.clone();
            canonical.positions = crate::register::nonrigid::deform(&canonical, t, &nonrigid)?;
            let o = crate::geometry::HausdorffOptions {
                sample_vertices: false,
                face_samples: 2000,
                seed: options.seed,
            };
            clock.lap("detail");
            let d = crate::geometry::hausdorff(&canonical, t, &o).mean();
            clock.lap("detail distance");
            (Some(before), Some(d))
        }
        None => (None, None),
    };
    // What the scanner never saw of the foot (a standing scan's sole, closed by find-slice)
    // is marked on the fits as on the scan: find-measure reads their side and loading as the
    // scan's (a fit of a standing scan had been sized as a foot held in the air).
    for m in std::iter::once(&mut canonical).chain(model_mesh.as_mut()) {
        if let Some(mask) = crate::geometry::overlap::faces_over_fill(m, &located) {
            m.set_face_mask(crate::mesh::FILL_ATTRIBUTE, &mask);
        }
    }
    let unmark = |m: &mut Mesh| {
        if marked {
            m.face_attributes.remove(crate::mesh::CAP_ATTRIBUTE);
        }
    };
    // From the levelled frame the fit was made in to the located one.
    let unlevel = levelled.inverse();
    unmark(&mut canonical);
    unlevel.transform_mesh(&mut canonical);
    let model_mesh = model_mesh.map(|mut m| {
        unmark(&mut m);
        unlevel.transform_mesh(&mut m);
        m
    });
    let mut fitted_mesh = canonical.clone();
    let back = frame.inverse();
    back.transform_mesh(&mut fitted_mesh);
    let (registered, fitted) = match distances.as_slice() {
        [r, f, ..] => (*r, *f),
        _ => return Err(Error::invalid_data("the fit did not run both stages")),
    };
    // The codes start at the registered template: a fit that ends further from the scan
    // than twice that, and a millimetre more, has diverged (--lr 1e30: 2.3 mm → 108.6 mm,
    // with exit 0); the millimetre keeps a scan the template already matches from failing.
    if !(fitted <= (DIVERGED_RATIO * registered).max(registered + DIVERGED_SLACK)) {
        return Err(Error::new(
            crate::error::ErrorKind::Unreachable,
            format!(
                "the fit diverged: {:.1} mm from the scan after the registration, {:.1} mm after the codes",
                registered * 1e3,
                fitted * 1e3
            ),
        )
        .with_fix("lower --lr"));
    }
    Ok(ScanFit {
        mesh: fitted_mesh,
        canonical,
        frame,
        level: levelled,
        right,
        notes,
        codes,
        registration,
        centre,
        registered,
        fitted,
        refined,
        model: model_mesh,
        fitted_faces,
        log: trainer.log().to_vec(),
        phases: {
            clock.lap("outputs");
            clock.phases
        },
    })
}

/// Wall-clock laps of a fit's phases.
struct Phases {
    last: std::time::Instant,
    phases: Vec<(&'static str, f64)>,
}

impl Phases {
    fn start() -> Phases {
        Phases { last: std::time::Instant::now(), phases: Vec::new() }
    }

    /// Ends the phase named `name` now.
    fn lap(&mut self, name: &'static str) {
        let now = std::time::Instant::now();
        self.phases.push((name, (now - self.last).as_secs_f64()));
        self.last = now;
    }
}

/// The trainer of a fit (stage 3 of `find-train`'s plan, [`Plan::fit`]): `model`'s network
/// frozen at its weights, fresh codes for `data`'s scans, and the code prior of
/// [`TrainConfig::code_prior`] under the model's code distribution. `find-fit scan` (one
/// scan, [`fit_scan`]) and `find-train fit` (a dataset folder, resumable) both start here.
pub fn fit_trainer(
    model: &TrainedModel,
    config: TrainConfig,
    data: Data,
    device: &Device,
) -> Result<Trainer> {
    config.check()?;
    let prior = if config.code_prior > 0.0 {
        Some(crate::train::trainer::CodePrior::new(model.latents()?, config.code_prior))
    } else {
        None
    };
    let weights = model.dir.join("weights.safetensors");
    let mut trainer = Trainer::for_fit(config, model.config.clone(), data, &weights, device)?;
    trainer.set_code_prior(prior);
    Ok(trainer)
}

/// A scratch folder removed when dropped.
struct ScratchDir(PathBuf);

impl ScratchDir {
    fn create(path: &Path) -> Result<ScratchDir> {
        std::fs::create_dir_all(path).map_err(|e| Error::io(e).with_path(path))?;
        Ok(ScratchDir(path.to_path_buf()))
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults pass; each broken option is refused as a usage error naming its flag.
    #[test]
    fn options_no_fit_can_run_with_are_refused_naming_the_flag() {
        ScanFitOptions::default().check().unwrap();
        let d = ScanFitOptions::default;
        let cases: Vec<(ScanFitOptions, &str)> = vec![
            (ScanFitOptions { steps: 0, ..d() }, "--steps"),
            (ScanFitOptions { samples: 0, ..d() }, "--samples"),
            (ScanFitOptions { lr: 0.0, ..d() }, "--lr"),
            (ScanFitOptions { trim: 0.5, ..d() }, "--trim"),
            (ScanFitOptions { trim: -0.1, ..d() }, "--trim"),
            (ScanFitOptions { weight_prior: f64::NAN, ..d() }, "--weight-prior"),
            (ScanFitOptions { pca_prior: -1.0, ..d() }, "--pca-prior"),
        ];
        for (options, flag) in cases {
            crate::testing::assert_usage_naming(options.check(), flag);
        }
    }
}
