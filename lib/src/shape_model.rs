//! One interface over the shape models the tools sample and fit: FIND's network
//! ([`TrainedModel`]) and the paper's PCA baseline ([`PcaModel`]). A tool opens a model
//! folder with [`open`] and asks the [`ShapeModel`] what it takes; no tool tells the kinds
//! apart by looking into the folder.
//!
//! Above [`crate::model`], [`crate::pca`] and [`crate::fit`] (it joins them): the model layer
//! below knows nothing of fitting.
//!
//! | | FIND | PCA |
//! |---|---|---|
//! | codes | shape, pose (unless T-pose only), texture | shape coefficients (unit σ) |
//! | `--scan ID` | the trained scan's codes, placed onto the scan with `registered` | its coefficients, in the template's frame |
//! | σ offsets | along the code distribution's principal directions | the coefficients themselves |
//! | scan fit | [`crate::fit::fit_scan`]: located, partial, detail stage | [`crate::pca::fit::fit_scan`]: alternation, in the scan's frame |

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use candle_core::Device;

use crate::error::{Error, Result};
use crate::fit::folder::{write_pca_fit, write_scan_fit, Sources};
use crate::fit::{MeshFile, ScanFit, ScanFitOptions};
use crate::measure::Side;
use crate::mesh::{mirror_y, Mesh};
use crate::model::{CodeChoice, CodeKind, Placement, TrainedModel};
use crate::pca::fit::{PcaFit, PcaFitOptions};
use crate::pca::PcaModel;
use crate::register::{ChamferOptions, RegisterOptions};
use crate::train::Event;

/// Which kind of model a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// FIND's network (`config.json`, `weights.safetensors`, …).
    Find,
    /// The PCA baseline (`pca.json`, `mean.npy`, …).
    Pca,
}

impl ModelKind {
    /// "FIND" or "PCA", as messages and reports name it.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Find => "FIND",
            ModelKind::Pca => "PCA",
        }
    }
}

/// Which meshes to sample: a training scan's codes, or a choice of each kind's codes.
#[derive(Debug, Clone, Default)]
pub struct SampleRequest<'a> {
    /// A training scan by name (`0001-A`): its own codes (the choices are then unused).
    pub scan: Option<&'a str>,
    /// With `scan`: put the mesh onto the scan's file (models that keep their scans'
    /// placements, [`ShapeModel::keeps_placements`]); else in the template's frame.
    pub registered: bool,
    /// The shape codes.
    pub shape: CodeChoice<'a>,
    /// The pose codes (models without them refuse any).
    pub pose: CodeChoice<'a>,
    /// The texture codes (models without them refuse any).
    pub texture: CodeChoice<'a>,
}

/// What a fit reports while it runs, for a progress display.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A phase with no count begins (a spinner): its name.
    Phase(&'static str),
    /// A counted phase begins: its name, the steps done, the steps in all.
    Counted(&'static str, usize, usize),
    /// The counted phase is at this step, with a note to show beside it.
    At(usize, Option<String>),
}

/// A finished scan fit of either kind: what to write and what to say.
#[derive(Debug, Clone)]
pub enum FittedScan {
    /// A FIND fit and the options it ran with.
    Find(Box<ScanFit>, ScanFitOptions),
    /// A PCA fit, its options, and whether the scan was a right foot (mirrored in and out).
    Pca(Box<PcaFit>, PcaFitOptions, bool),
}

impl FittedScan {
    /// The fitted mesh, in the scan's frame.
    pub fn mesh(&self) -> &Mesh {
        match self {
            FittedScan::Find(f, _) => &f.mesh,
            FittedScan::Pca(f, _, _) => &f.mesh,
        }
    }

    /// Writes the fit's folder ([`crate::fit::folder`]): every file staged, `fit.ply` last.
    pub fn write(&self, dir: &Path, sources: &Sources, seconds: f64, sidecars: bool) -> Result<()> {
        match self {
            FittedScan::Find(f, o) => write_scan_fit(dir, f, o, sources, seconds, sidecars),
            FittedScan::Pca(f, o, right) => write_pca_fit(dir, f, o, sources, *right, seconds, sidecars),
        }
    }

    /// One line on how close the fit came ("mean surface distance 2.1 mm after
    /// registration, 0.9 mm fitted (300 steps at 2000 faces)").
    pub fn summary(&self) -> String {
        match self {
            FittedScan::Find(f, o) => format!(
                "mean surface distance {:.3} mm after registration, {:.3} mm fitted ({} steps at {} faces){}",
                f.registered * 1e3,
                f.fitted * 1e3,
                o.steps,
                f.fitted_faces,
                f.refined.map(|r| format!(", {:.3} mm with the detail", r * 1e3)).unwrap_or_default(),
            ),
            FittedScan::Pca(f, o, right) => format!(
                "PCA fit of a {} (a PCA fit takes the side as given: --side), mean surface distance {:.3} mm after registration, {:.3} mm fitted ({} alternations)",
                if *right { "right foot" } else { "left foot" },
                f.registered * 1e3,
                f.fitted * 1e3,
                o.iterations,
            ),
        }
    }
}

/// A shape model as the tools use it (see the module docs for how the kinds differ).
pub trait ShapeModel: Send + Sync {
    /// Which kind it is.
    fn kind(&self) -> ModelKind;

    /// The folder it was read from.
    fn dir(&self) -> &Path;

    /// Fails unless `template` (read from `path`) is the template the model is defined on.
    fn check_template(&self, template: &Mesh, path: &Path) -> Result<()>;

    /// The kinds of code it takes.
    fn code_kinds(&self) -> Vec<CodeKind>;

    /// True when it keeps each training scan's placement (a sample can be put onto the
    /// scan's file).
    fn keeps_placements(&self) -> bool;

    /// The meshes `request` names, on `template` (checked with
    /// [`ShapeModel::check_template`] by the caller), with its keypoints.
    fn sample(&self, template: &Mesh, request: &SampleRequest) -> Result<Vec<Mesh>>;

    /// Refuses, as a usage error, a request for codes of a kind the model does not take
    /// (a pose code of a T-pose-only or PCA model, a texture of a PCA model) or for a
    /// placement onto its training scan it does not keep.
    fn check_request(&self, request: &SampleRequest) -> Result<()> {
        let kinds = self.code_kinds();
        for (kind, choice) in [(CodeKind::Pose, &request.pose), (CodeKind::Texture, &request.texture)] {
            if !choice.is_empty() && !kinds.contains(&kind) {
                let has: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
                return Err(Error::usage(format!(
                    "this {} model takes no {} code (its codes: {})",
                    self.kind().name(),
                    kind.name(),
                    has.join(", ")
                )));
            }
        }
        if request.registered && !self.keeps_placements() {
            return Err(Error::usage(format!(
                "--registered puts a sample onto its training scan: this {} model keeps no scan placements",
                self.kind().name()
            )));
        }
        Ok(())
    }

    /// Fits the model to `scan`. `work` is a scratch folder a FIND fit may use (removed
    /// after); `progress` hears each phase and step.
    fn fit_scan(
        &self,
        template: MeshFile,
        scan: MeshFile,
        options: &ScanFitOptions,
        work: &Path,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<FittedScan>;
}

/// Opens the model in `dir`: a PCA model when it holds `pca.json`, else FIND's network
/// (whose reader names a missing or broken file and the fix).
pub fn open(dir: &Path, device: &Device) -> Result<Box<dyn ShapeModel>> {
    if crate::pca::is_pca_folder(dir) {
        let model = PcaModel::read(dir)?;
        Ok(Box::new(PcaFolder { dir: dir.to_path_buf(), model }))
    } else {
        Ok(Box::new(TrainedModel::load(dir, device)?))
    }
}

impl ShapeModel for TrainedModel {
    fn kind(&self) -> ModelKind {
        ModelKind::Find
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn check_template(&self, template: &Mesh, path: &Path) -> Result<()> {
        TrainedModel::check_template(self, template, path)
    }

    fn code_kinds(&self) -> Vec<CodeKind> {
        CodeKind::ALL.into_iter().filter(|k| k.width(&self.config) > 0).collect()
    }

    fn keeps_placements(&self) -> bool {
        true
    }

    fn sample(&self, template: &Mesh, request: &SampleRequest) -> Result<Vec<Mesh>> {
        if let Some(id) = request.scan {
            let (codes, placement) = self.scan_codes(id)?;
            let placement = if request.registered { placement } else { Placement::Template };
            return Ok(vec![TrainedModel::sample(self, template, &codes, &placement)?]);
        }
        self.code_sets(&request.shape, &request.pose, &request.texture)?
            .iter()
            .map(|codes| TrainedModel::sample(self, template, codes, &Placement::Template))
            .collect()
    }

    fn fit_scan(
        &self,
        template: MeshFile,
        scan: MeshFile,
        options: &ScanFitOptions,
        work: &Path,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<FittedScan> {
        let fit = crate::fit::fit_scan(self, template, scan, options, work, &mut |e| match e {
            Event::RegisterStart(_) => progress(Progress::Phase("registering")),
            Event::StageStart(_, done, all) => progress(Progress::Counted("fitting the codes", done, all)),
            Event::Step(r) => {
                progress(Progress::At(r.step, Some(format!("chamfer {:.3} mm²", r.chamfer * 1e6))))
            }
            _ => {}
        })?;
        Ok(FittedScan::Find(Box::new(fit), options.clone()))
    }
}

/// A PCA model and the folder it came from (its training coefficients stay there until a
/// sample asks for them).
struct PcaFolder {
    dir: PathBuf,
    model: PcaModel,
}

impl PcaFolder {
    /// The coefficient vectors a request names.
    fn codes(&self, request: &SampleRequest) -> Result<Vec<Vec<f32>>> {
        let b = self.model.components.len();
        if let Some(id) = request.scan {
            let (z, _) = PcaModel::training_codes(&self.dir, &self.model.info)?;
            let Some(i) = self.model.info.scans.iter().position(|s| s == id) else {
                return Err(
                    Error::invalid_argument(format!("the model has no scan {id}")).with_path(&self.dir)
                );
            };
            return Ok(vec![z[i].clone()]);
        }
        let shape = &request.shape;
        if let Some(p) = shape.file {
            return crate::model::choice::read_code_rows(p, b, "shape");
        }
        if shape.sigmas.is_empty() {
            return Ok(vec![vec![0.0; b]]);
        }
        shape
            .sigmas
            .iter()
            .map(|v| {
                if v.len() > b {
                    return Err(Error::invalid_argument(format!(
                        "{} σ values given; the model has {b} components",
                        v.len()
                    ))
                    .with_path(&self.dir));
                }
                let mut z = vec![0.0; b];
                z[..v.len()].copy_from_slice(v);
                Ok(z)
            })
            .collect()
    }
}

impl ShapeModel for PcaFolder {
    fn kind(&self) -> ModelKind {
        ModelKind::Pca
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn check_template(&self, template: &Mesh, path: &Path) -> Result<()> {
        self.model.check_template(template, path)
    }

    fn code_kinds(&self) -> Vec<CodeKind> {
        vec![CodeKind::Shape]
    }

    fn keeps_placements(&self) -> bool {
        false
    }

    fn sample(&self, template: &Mesh, request: &SampleRequest) -> Result<Vec<Mesh>> {
        self.codes(request)?
            .iter()
            .map(|z| {
                let mut mesh = self.model.mesh(z, None)?;
                mesh.keypoints = template.keypoints.clone();
                Ok(mesh)
            })
            .collect()
    }

    /// Registration and coefficients by alternation, in the scan's frame. The side is
    /// taken as given: a PCA fit does not place the scan by its geometry, so `auto` fits it
    /// as a left foot.
    fn fit_scan(
        &self,
        template: MeshFile,
        scan: MeshFile,
        options: &ScanFitOptions,
        _work: &Path,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<FittedScan> {
        options.check()?;
        self.model.check_template(template.mesh, template.path)?;
        let right = options.side == Side::Right;
        let mirrored = right.then(|| {
            let mut m = scan.mesh.clone();
            mirror_y(&mut m);
            m
        });
        let target = mirrored.as_ref().unwrap_or(scan.mesh);
        let pca = PcaFitOptions {
            iterations: options.pca_iterations,
            register: RegisterOptions {
                steps: options.register_steps,
                samples: options.samples,
                init: options.register_init,
                chamfer: ChamferOptions { trim: options.trim, ..RegisterOptions::DEFAULT.chamfer },
                seed: options.seed,
                ..RegisterOptions::WHOLE
            },
            prior: options.pca_prior,
            trim: options.trim,
            seed: options.seed,
            ..PcaFitOptions::default()
        };
        progress(Progress::Counted("fitting the PCA", 0, pca.iterations));
        let progress = RefCell::new(progress);
        let mut fit = crate::pca::fit::fit_scan(&self.model, target, &pca, &|k| {
            (progress.borrow_mut())(Progress::At(k, None))
        })
        .map_err(|e| e.with_path(scan.path))?;
        if right {
            mirror_y(&mut fit.mesh);
        }
        fit.mesh.keypoints = template.mesh.keypoints.clone();
        Ok(FittedScan::Pca(Box::new(fit), pca, right))
    }
}
