//! The image fit's optimisation: the start search, the registration-only probes, then
//! everything together ([`fit_images`]); and the loss of given meshes ([`score_meshes`]).

use glam::DVec3;

use super::options::*;
use super::problem::*;
use super::target::*;
use crate::error::{Error, Result};
use crate::fit::MeshFile;
use crate::model::TrainedModel;
use crate::optim::Adam;
use crate::register::Params;

/// Fits `model` (frozen) on `template` (in the model's frame) to `target`; with
/// `perceptual`, adds the perceptual term through that parts model's network (the target
/// needs its images).
pub fn fit_images(
    model: &TrainedModel,
    template: MeshFile,
    target: &ImageTarget,
    perceptual: Option<&crate::parts::PartsModel>,
    options: &ImageFitOptions,
    events: &mut dyn FnMut(FitEvent),
) -> Result<ImageFit> {
    options.check()?;
    model.check_template(template.mesh, template.path)?;
    target.check()?;
    // A fine template is fitted on its decimation, and the network evaluated at its own
    // vertices at the end (not with part labels or the perceptual term: they are made for
    // the template's own vertices).
    let fine_terms = target.parts.is_some() || perceptual.is_some();
    let decimated = match fine_terms {
        true => None,
        false => super::super::coarse::coarse_template(template.mesh, options.fit_faces)
            .map_err(|e| e.at("template").with_path(template.path))?,
    };
    let fitted_at = decimated.as_ref().unwrap_or(template.mesh);
    let mut problem = model_problem(model, fitted_at, &target.cameras, &target.masks, true, options)?;
    // The images cost both heads and the colour blend at every step: only when a term
    // uses them (the part loss's labels were taken from them before).
    if let Some(images) = target.images.as_ref().filter(|_| options.weight_rgb > 0.0 || perceptual.is_some())
    {
        problem = problem.with_images(images);
    }
    if let Some(parts) = &target.parts {
        problem = problem.with_parts(parts)?;
    }
    if let Some(p) = perceptual {
        problem = problem.with_perceptual(p)?;
    }
    let reg_steps = if options.fix_registration { 0 } else { options.register_steps };
    let all_steps = reg_steps + options.steps;
    // The coarse levels: the same fit on the target at a fraction of its resolution
    // (silhouette, RGB and prior; the part and perceptual terms join at the fine level).
    let side = target.cameras.iter().map(|c| c.width.max(c.height)).max().unwrap_or(0);
    let mut shrunk = Vec::new();
    for (factor, until) in options.levels(side, fine_terms) {
        let t = target.downsampled(factor);
        match t.check() {
            Ok(()) => shrunk.push((t, factor, (until * all_steps as f64).round() as usize)),
            // A level chosen for the user that would lose a mask is left out.
            Err(_) if options.coarse == Coarse::Auto => {}
            Err(e) => {
                return Err(e
                    .at(format!("the target at 1/{factor} its size"))
                    .with_fix("give a smaller coarse factor (--coarse): at this size a mask is lost"))
            }
        }
    }
    let mut coarse = Vec::with_capacity(shrunk.len());
    for (t, _, until) in &shrunk {
        let mut p = model_problem(model, fitted_at, &t.cameras, &t.masks, true, options)?;
        if let Some(images) = t.images.as_ref().filter(|_| options.weight_rgb > 0.0) {
            p = p.with_images(images);
        }
        coarse.push((p, *until));
    }
    let levels: Vec<Level> = shrunk
        .iter()
        .map(|(t, factor, until)| Level {
            factor: *factor,
            size: t.cameras.iter().fold([0, 0], |s, c| [s[0].max(c.width), s[1].max(c.height)]),
            until_step: *until,
        })
        .collect();
    let codes = model.mean_codes()?;
    let theta = problem.theta(&codes, &Params::IDENTITY);
    let n = problem.codes_len();
    let starts: Vec<(Params, f64)> = match &options.start {
        Start::Given(p) => {
            let pts = problem.points(&theta)?;
            vec![(*p, problem.hard_iou(&problem.world(&pts, p))?.0)]
        }
        Start::Search => {
            let keep = if options.fix_registration { 1 } else { options.starts };
            let (s, tried) = coarse.first().map_or(&problem, |(p, _)| p).search_start(&theta, keep)?;
            events(FitEvent::Searched(tried));
            s
        }
    };
    // Every start runs the first `probe` registration steps; the lowest loss goes on.
    let probe = if starts.len() > 1 { reg_steps.min(PROBE_STEPS) } else { reg_steps };
    let total = starts.len() * probe + (reg_steps - probe) + options.steps;
    let schedule = |step: usize| {
        let frac = if reg_steps + options.steps > 1 {
            step as f64 / (reg_steps + options.steps - 1) as f64
        } else {
            1.0
        };
        options.sigma * (options.sigma_end / options.sigma).powf(frac)
    };
    // The problem of a step (its level's), its σ set.
    macro_rules! level {
        ($step:expr) => {{
            let step = $step;
            let p = match coarse.iter_mut().find(|(_, until)| step < *until) {
                Some((c, _)) => c,
                None => &mut problem,
            };
            p.set_sigma(schedule(step));
            &*p
        }};
    }
    let mut lr = vec![0.0; theta.len()];
    if !options.fix_registration {
        lr[n..].fill(options.lr_registration);
        if options.fix_scale {
            lr[n + 6..].fill(0.0);
        }
    }
    let mut done = 0;
    let mut best: Option<Probed> = None;
    let mut tried = Vec::with_capacity(starts.len());
    for (k, (start, iou)) in starts.iter().enumerate() {
        let mut t = theta.clone();
        t[n..].copy_from_slice(&start.to_array());
        let mut adam = Adam::new(t.len());
        let mut log = Vec::with_capacity(reg_steps + options.steps);
        for step in 0..probe {
            // The codes are held through the registration steps: no gradient of theirs.
            let e = level!(step).evaluate_held(&t)?;
            check_gradient(&e, step)?;
            let row = ImageLogRow { step: step + 1, stage: 1, terms: e.terms };
            log.push(row);
            done += 1;
            events(FitEvent::Step(row, total, done));
            adam.step(&mut t, &e.grad, &lr);
        }
        let after = level!(probe).evaluate(&t, false)?.terms;
        tried.push(StartScore { iou: *iou, loss: after.total, params: *start });
        if best.as_ref().is_none_or(|b| after.total < b.loss) {
            best = Some(Probed { loss: after.total, theta: t, adam, log, index: k });
        }
    }
    let Probed { mut theta, mut adam, mut log, index: chosen, .. } = best.expect("at least one start");
    let start = starts[chosen].0;
    events(FitEvent::Started(starts[chosen].1, starts.len()));
    for step in probe..reg_steps + options.steps {
        let stage = if step < reg_steps { 1 } else { 2 };
        if step == reg_steps {
            lr[..n].fill(options.lr_codes);
        }
        let e = if step < reg_steps {
            level!(step).evaluate_held(&theta)?
        } else {
            level!(step).evaluate(&theta, true)?
        };
        check_gradient(&e, step)?;
        let row = ImageLogRow { step: step + 1, stage, terms: e.terms };
        log.push(row);
        done += 1;
        events(FitEvent::Step(row, total, done));
        adam.step(&mut theta, &e.grad, &lr);
    }
    let first = log.first().map(|r| r.terms);
    // The end at the fine level and the last step's σ (the fine problem never ran when
    // every step was coarse).
    problem.set_sigma(schedule((reg_steps + options.steps).saturating_sub(1)));
    let end = problem.evaluate(&theta, false)?;
    // A fit that ends far from where it started has diverged (a learning rate far too
    // large: --lr 1e30 ended at IoU 0.009 from 0.999, with exit 0).
    if let Some(f) = first {
        if f.soft_iou > DIVERGED_FROM_IOU && !(end.terms.soft_iou >= DIVERGED_FRACTION * f.soft_iou) {
            return Err(Error::new(
                crate::error::ErrorKind::Unreachable,
                format!(
                    "the fit diverged: the silhouettes' soft IoU fell from {:.3} at the start to {:.3}",
                    f.soft_iou, end.terms.soft_iou
                ),
            )
            .with_fix("lower --lr (the codes') or --lr-registration"));
        }
    }
    // The result at the template's own resolution (the fitted template's problem when it
    // was not decimated).
    let full = match decimated {
        Some(_) => Some(model_problem(model, template.mesh, &target.cameras, &target.masks, false, options)?),
        None => None,
    };
    let at_full = full.as_ref().unwrap_or(&problem);
    let mesh = at_full.mesh(&theta, template.mesh)?;
    // The fitted mesh's own positions (a right foot's winding flip does not change a silhouette).
    let world: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let (_, hard, silhouettes) = at_full.hard_iou(&world)?;
    let views = hard.iter().zip(&end.soft_iou).map(|(&iou, &soft_iou)| ViewScore { iou, soft_iou }).collect();
    let (codes, registration) = problem.split(&theta);
    Ok(ImageFit {
        mesh,
        codes,
        registration,
        start,
        starts: tried,
        chosen,
        steps_run: done,
        first: first.unwrap_or(end.terms),
        last: end.terms,
        views,
        log,
        silhouettes,
        levels,
        fitted_faces: fitted_at.faces.len(),
    })
}

/// A fit whose start overlaps its masks at least this much (mean soft IoU) ...
pub const DIVERGED_FROM_IOU: f64 = 0.2;
/// ... and ends below this fraction of it has diverged, and fails.
pub const DIVERGED_FRACTION: f64 = 0.5;

/// The image loss terms of each of `meshes` (the template's topology, in the cameras'
/// frame: a `fit.ply`, or the model fitted to the target's scan) against `target` as a fit
/// of `model` on `template` would score them, at σ = [`ImageFitOptions::sigma_end`] (a
/// fit's last step): the silhouette and, when the target has part labels, the part term
/// ([`Problem::mesh_terms`]). Two feet compared this way say whether the loss prefers the
/// right one. Every mesh's topology is checked before any is scored; the problem is set up
/// once for all of them.
pub fn score_meshes(
    model: &TrainedModel,
    template: MeshFile,
    target: &ImageTarget,
    meshes: &[MeshFile],
    options: &ImageFitOptions,
) -> Result<Vec<Evaluation>> {
    options.check()?;
    model.check_template(template.mesh, template.path)?;
    target.check()?;
    // A right foot's fit has every face's winding flipped (`mirror_y` swaps two corners).
    let same = |f: &[u32; 3], t: &[u32; 3]| f == t || *f == [t[0], t[2], t[1]];
    let tf = &template.mesh.faces;
    for mesh in meshes {
        let (faces, n) = (&mesh.mesh.faces, mesh.mesh.positions.len());
        if n != template.mesh.positions.len()
            || faces.len() != tf.len()
            || !faces.iter().zip(tf).all(|(f, t)| same(f, t))
        {
            return Err(Error::invalid_argument(format!(
                "the mesh ({n} vertices, {} faces) does not have the template's faces ({} vertices, {} faces)",
                faces.len(),
                template.mesh.positions.len(),
                tf.len()
            ))
            .with_path(mesh.path)
            .with_fix(
                "give a mesh of the template's topology (a fit.ply of this template, find-train sample's output)",
            ));
        }
    }
    let mut problem = model_problem(model, template.mesh, &target.cameras, &target.masks, false, options)?;
    if let Some(parts) = &target.parts {
        problem = problem.with_parts(parts)?;
    }
    problem.set_sigma(options.sigma_end);
    meshes
        .iter()
        .map(|m| problem.mesh_terms(&m.mesh.positions.iter().map(|p| p.as_dvec3()).collect::<Vec<_>>()))
        .collect()
}
