//! Building a parts model ([`build`]): renders, the feature network, k-means, the head, the
//! vote onto the template; and its pictures.

use std::collections::HashMap;
use std::time::Instant;

use candle_core::{DType, Device, Tensor, Var};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::model::{input_tensor, part_colour, topology_hash};
use super::model::{Measures, NamedPicture, PartsInfo, PartsModel};
use super::net::{self, FeatureNet, Projection, TrainOptions};
use super::renders::{self, Picture, Renders};
use super::{kmeans, lift, refine, CLASSES, PARTS};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::model::TrainedModel;
use crate::optim::{AdamConfig, VarAdam};

/// ε of the vertex logits `ln((p + ε)/ε)`: a sure vertex has logit ≈ 6.9 against the
/// background's 0.
const LOGIT_EPS: f64 = 1e-3;

/// How to build a parts folder.
#[derive(Debug, Clone, PartialEq)]
pub struct PartsOptions {
    /// Picture side (a multiple of 8).
    pub size: usize,
    /// Network width `w`.
    pub width: usize,
    /// Random feet rendered for training.
    pub feet: usize,
    /// Views of each training foot.
    pub views: usize,
    /// The network's training.
    pub train: TrainOptions,
    /// Feature dimensions kept after the projection.
    pub dims: usize,
    /// Share of the predicted template coordinates in the clustered features, against 1 for
    /// each of the network's four hidden maps: large values cut the template into regions
    /// (the same place on every foot and view), 1 lets shading and outline weigh as much.
    pub cluster_coords: f64,
    /// Pictures whose pixels are clustered.
    pub cluster_pictures: usize,
    /// Foreground pixels sampled per clustered picture.
    pub pixels_per_picture: usize,
    /// Lloyd iterations.
    pub kmeans_iterations: usize,
    /// Adam steps of the head.
    pub head_steps: usize,
    /// Views of the mean foot voted onto the template.
    pub lift_views: usize,
    /// Smoothing passes of the lifted probabilities.
    pub smoothing: usize,
    /// Random feet whose labelled renders refine the lifted logits (FIND's per-vertex
    /// features trained through the soft blend); 0 skips the refinement.
    pub refine_feet: usize,
    /// Views of each refining foot.
    pub refine_views: usize,
    /// The refinement's optimiser.
    pub refine: refine::RefineOptions,
    /// Other random feet lifted on their own to measure cross-foot consistency.
    pub check_feet: usize,
    /// Seed of every draw.
    pub seed: u64,
}

impl Default for PartsOptions {
    fn default() -> Self {
        PartsOptions {
            size: 64,
            width: 16,
            feet: 400,
            views: 20,
            train: TrainOptions::default(),
            dims: 32,
            cluster_coords: 100.0,
            cluster_pictures: 1000,
            pixels_per_picture: 64,
            kmeans_iterations: 50,
            head_steps: 300,
            lift_views: 300,
            smoothing: 2,
            refine_feet: 8,
            refine_views: 5,
            refine: refine::RefineOptions::default(),
            check_feet: 4,
            seed: 0,
        }
    }
}

impl PartsOptions {
    /// Sizes for tests and demos (a few minutes on 2 cores).
    pub fn quick() -> Self {
        PartsOptions {
            size: 32,
            width: 16,
            feet: 60,
            views: 10,
            train: TrainOptions { steps: 400, ..TrainOptions::default() },
            cluster_pictures: 200,
            pixels_per_picture: 64,
            kmeans_iterations: 30,
            head_steps: 150,
            lift_views: 100,
            refine_feet: 4,
            refine: refine::RefineOptions { steps: 40, ..Default::default() },
            check_feet: 2,
            ..PartsOptions::default()
        }
    }
}

/// Where a build is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Rendering training feet.
    Render,
    /// Training the network.
    Train,
    /// Features and k-means.
    Cluster,
    /// Training the head.
    Head,
    /// Voting onto the template and checking other feet.
    Lift,
}

impl Stage {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Render => "rendering feet",
            Stage::Train => "training the feature network",
            Stage::Cluster => "clustering pixel features",
            Stage::Head => "training the head",
            Stage::Lift => "lifting parts onto the template",
        }
    }
}

/// Trains the network on `renders`; returns the mean losses over the last 10 % of steps.
pub fn train_network(
    net: &FeatureNet,
    renders: &Renders,
    options: &TrainOptions,
    seed: u64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(f64, f64)> {
    let s = renders.size;
    let n = renders.pictures.len();
    if n == 0 {
        return Err(Error::invalid_argument("no pictures to train on"));
    }
    let vars: Vec<(String, Var)> =
        net.vars().into_iter().enumerate().map(|(k, v)| (format!("v{k}"), v)).collect();
    let mut adam = VarAdam::new(vars, AdamConfig::with_lr(options.lr))?;
    let mut rng = StdRng::seed_from_u64(seed);
    let tail = (options.steps / 10).max(1);
    let (mut ra, mut rc, mut m) = (0.0, 0.0, 0);
    for step in 0..options.steps {
        let idx: Vec<usize> = (0..options.batch).map(|_| rng.random_range(0..n)).collect();
        let pics: Vec<&Picture> = idx.iter().map(|&i| &renders.pictures[i]).collect();
        let mut rgb: Vec<f32> = pics.iter().flat_map(|p| p.rgb.iter().copied()).collect();
        let mask: Vec<f32> = pics.iter().flat_map(|p| p.mask.iter().copied()).collect();
        let clean = Tensor::from_vec(rgb.clone(), (pics.len(), 3, s, s), &Device::Cpu)?;
        net::corrupt(&mut rgb, &mask, s, options.mask_ratio, &mut rng);
        let mask_t = Tensor::from_vec(mask, (pics.len(), 1, s, s), &Device::Cpu)?;
        let input =
            Tensor::cat(&[Tensor::from_vec(rgb, (pics.len(), 3, s, s), &Device::Cpu)?, mask_t.clone()], 1)?;
        let coords: Vec<f32> = pics.iter().flat_map(|p| p.coords.iter().copied()).collect();
        let batch = net::Batch {
            input,
            rgb: clean,
            coords: Tensor::from_vec(coords, (pics.len(), 3, s, s), &Device::Cpu)?,
            mask: mask_t,
        };
        let (loss, a, c) = net.loss(&batch, options.weight_coords)?;
        let grads = loss.backward()?;
        adam.step(&grads)?;
        if step + tail >= options.steps {
            ra += a;
            rc += c;
            m += 1;
        }
        progress(step + 1, options.steps);
    }
    Ok((ra / m.max(1) as f64, rc / m.max(1) as f64))
}

/// Trains the linear head (multinomial logistic regression) on projected feature rows and
/// their cluster labels with Adam, full batch.
fn train_head(rows: &[f32], labels: &[usize], dims: usize, steps: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    let n = labels.len();
    let x = Tensor::from_vec(rows.to_vec(), (n, dims), &Device::Cpu)?;
    let y = Tensor::from_vec(labels.iter().map(|&l| l as u32).collect::<Vec<u32>>(), n, &Device::Cpu)?;
    let w = Var::from_tensor(&Tensor::zeros((PARTS, dims), DType::F32, &Device::Cpu)?)?;
    let b = Var::from_tensor(&Tensor::zeros((1, PARTS), DType::F32, &Device::Cpu)?)?;
    let mut adam =
        VarAdam::new(vec![("w".into(), w.clone()), ("b".into(), b.clone())], AdamConfig::with_lr(0.05))?;
    for _ in 0..steps {
        let logits = x.matmul(&w.as_tensor().t()?)?.broadcast_add(b.as_tensor())?;
        let loss = candle_nn::loss::cross_entropy(&logits, &y)?;
        adam.step(&loss.backward()?)?;
    }
    Ok((w.as_tensor().flatten_all()?.to_vec1()?, b.as_tensor().flatten_all()?.to_vec1()?))
}

/// Logits `ln((p + ε)/ε)` of per-vertex part probabilities (PARTS per vertex), channel 0
/// at 0 in front: a sure vertex has ≈ 6.9 against the background's 0.
pub fn logits_of(probs: &[f32]) -> Vec<f64> {
    probs
        .chunks_exact(PARTS)
        .flat_map(|r| {
            std::iter::once(0.0).chain(r.iter().map(|&p| ((p as f64 + LOGIT_EPS) / LOGIT_EPS).ln()))
        })
        .collect()
}

/// The network's class labels (0 background, 1…20) of pictures.
fn net_labels(parts: &PartsModel, pictures: &[Picture]) -> Result<Vec<Vec<u8>>> {
    let refs: Vec<&Picture> = pictures.iter().collect();
    Ok(parts
        .label_pictures(&refs)?
        .iter()
        .map(|p| p.chunks_exact(PARTS).map(|r| lift::argmax(r).map_or(0, |l| l as u8 + 1)).collect())
        .collect())
}

/// The share of the foreground pixels of `pictures` (of `mesh`) where the hard-rendered
/// arg-max of the template's logits is the network's label.
fn pixel_agreement(parts: &PartsModel, pictures: &[Picture], mesh: &Mesh) -> Result<f64> {
    let labels = net_labels(parts, pictures)?;
    let z: Vec<f32> = parts.vertex_logits.iter().map(|&v| v as f32).collect();
    let (mut same, mut all) = (0usize, 0usize);
    for (p, l) in pictures.iter().zip(&labels) {
        let m = crate::render::raster::interpolate(&p.frags, &mesh.faces, &z, CLASSES);
        for (k, &f) in p.frags.face.iter().enumerate() {
            if f < 0 || l[k] == 0 {
                continue;
            }
            let r = &m[k * CLASSES..(k + 1) * CLASSES];
            let best = (1..CLASSES).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap_or(1);
            all += 1;
            same += (best == l[k] as usize) as usize;
        }
    }
    Ok(same as f64 / all.max(1) as f64)
}

/// Votes part probabilities of `pictures` (with their fragments on `template`'s faces).
fn vote(model: &PartsModel, pictures: &[Picture], template: &Mesh) -> Result<lift::Votes> {
    let refs: Vec<&Picture> = pictures.iter().collect();
    let probs = model.label_pictures(&refs)?;
    let mut votes = lift::Votes::new(template.vertex_count(), PARTS);
    for (pic, p) in pictures.iter().zip(&probs) {
        votes.add(&pic.frags, &template.faces, p);
    }
    Ok(votes)
}

/// Builds a parts model of `model` on `template` (the whole pipeline). `progress` hears
/// the stage, the work done and the work in all.
pub fn build(
    model: &TrainedModel,
    template: &Mesh,
    options: &PartsOptions,
    progress: &mut dyn FnMut(Stage, usize, usize),
) -> Result<PartsModel> {
    let o = options;
    if o.dims == 0 || o.dims > net::hypercolumn_channels(o.width) || o.feet == 0 || o.views == 0 {
        return Err(Error::invalid_argument(format!(
            "parts: {} feature dimensions (at most {}), {} feet, {} views: all must be positive",
            o.dims,
            net::hypercolumn_channels(o.width),
            o.feet,
            o.views
        )));
    }
    if !(o.cluster_coords.is_finite() && o.cluster_coords > 0.0) {
        return Err(Error::invalid_argument(format!(
            "parts: a coordinate share of {} in the clustered features; it must be a finite number > 0",
            o.cluster_coords
        )));
    }
    let mut seconds = HashMap::new();
    let seed = |k: u64| crate::seed::mix(o.seed ^ (k << 40));
    let t = Instant::now();
    let (renders, _) =
        renders::render_feet(model, template, o.feet, o.views, o.size, seed(1), false, &mut |k| {
            progress(Stage::Render, k, o.feet)
        })?;
    seconds.insert("render".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let net = FeatureNet::new(o.size, o.width, seed(2))?;
    let (rec, coo) =
        train_network(&net, &renders, &o.train, seed(3), &mut |k, n| progress(Stage::Train, k, n))?;
    seconds.insert("train".to_string(), t.elapsed().as_secs_f64());

    // Hypercolumn rows of sampled foreground pixels.
    let t = Instant::now();
    let mut rng = StdRng::seed_from_u64(seed(4));
    let hc = net::hypercolumn_channels(o.width);
    let s = o.size;
    let take = o.cluster_pictures.min(renders.pictures.len());
    let chosen: Vec<&Picture> =
        (0..take).map(|_| &renders.pictures[rng.random_range(0..renders.pictures.len())]).collect();
    let mut rows = Vec::new();
    for (c, chunk) in chosen.chunks(16).enumerate() {
        let h = net::pixel_rows(&net.hypercolumn(&input_tensor(chunk, s)?)?)?.to_vec2::<f32>()?;
        for (k, pic) in chunk.iter().enumerate() {
            let fg: Vec<usize> = (0..s * s).filter(|&p| pic.mask[p] > 0.5).collect();
            if fg.is_empty() {
                continue;
            }
            for _ in 0..o.pixels_per_picture {
                rows.extend_from_slice(&h[k * s * s + fg[rng.random_range(0..fg.len())]]);
            }
        }
        progress(Stage::Cluster, (c + 1) * 16, take + 16);
    }
    let n = rows.len() / hc;
    if n < 10 * PARTS {
        return Err(Error::invalid_data(format!(
            "only {n} foreground pixels to cluster: the renders show almost no foot"
        ))
        .with_fix(
            "check that the template is in the model's frame (find-render it from the fitting views)",
        ));
    }
    let groups = net::hypercolumn_groups(o.width);
    let mut weights = vec![1.0; groups.len()];
    *weights.last_mut().expect("the coordinates are the last group") = o.cluster_coords;
    let projection = Projection::fit(&rows, hc, &groups, &weights, o.dims);
    let feats = projection.apply(&rows);
    let (centres, inertia) = kmeans::kmeans(&feats, o.dims, PARTS, o.kmeans_iterations, seed(5));
    let labels: Vec<usize> =
        feats.chunks_exact(o.dims).map(|r| kmeans::nearest(r, &centres, o.dims).0).collect();
    progress(Stage::Cluster, take + 16, take + 16);
    seconds.insert("cluster".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    progress(Stage::Head, 0, 1);
    let (head_weight, head_bias) = train_head(&feats, &labels, o.dims, o.head_steps)?;
    let correct = feats
        .chunks_exact(o.dims)
        .zip(&labels)
        .filter(|(r, &l)| {
            let scores: Vec<f32> = (0..PARTS)
                .map(|c| {
                    head_weight[c * o.dims..(c + 1) * o.dims].iter().zip(*r).map(|(a, b)| a * b).sum::<f32>()
                        + head_bias[c]
                })
                .collect();
            scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|m| m.0) == Some(l)
        })
        .count();
    progress(Stage::Head, 1, 1);
    seconds.insert("head".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let mut parts = PartsModel {
        info: PartsInfo {
            format: "find-parts".into(),
            version: 1,
            size: o.size,
            width: o.width,
            dims: o.dims,
            classes: CLASSES,
            vertices: template.vertex_count(),
            faces: template.faces.len(),
            topology: topology_hash(template),
            weight_coords: o.train.weight_coords,
            cluster_coords: o.cluster_coords,
            seed: o.seed,
            measures: Measures::default(),
        },
        net,
        projection,
        head_weight,
        head_bias,
        vertex_logits: Vec::new(),
    };
    let steps = 2 + o.check_feet;
    let (mean_views, _) =
        renders::render_feet(model, template, 1, o.lift_views, s, seed(6), true, &mut |_| {})?;
    let votes = vote(&parts, &mean_views.pictures, template)?;
    let neighbours = crate::mesh::vertex_neighbours(template);
    let probs = votes.probabilities(&neighbours, o.smoothing);
    parts.vertex_logits = logits_of(&probs);
    let vlabels = lift::labels_of(&probs, PARTS);
    let agree: Vec<f64> = votes.agreement(&vlabels).into_iter().flatten().collect();
    progress(Stage::Lift, 1, steps);
    // Check feet: their own lifts (cross-foot consistency) and their pictures (how well the
    // template's logits, rendered on them, say what the network says).
    let mut checks = Vec::new();
    let mut cross = Vec::new();
    for k in 0..o.check_feet {
        let (r, m) = renders::render_feet(
            model,
            template,
            1,
            o.lift_views,
            s,
            seed(100 + k as u64),
            false,
            &mut |_| {},
        )?;
        let v = vote(&parts, &r.pictures, template)?;
        let l = lift::labels_of(&v.probabilities(&neighbours, o.smoothing), PARTS);
        let both: Vec<usize> = (0..template.vertex_count()).filter(|&i| v.seen(i) && votes.seen(i)).collect();
        let same = both.iter().filter(|&&i| l[i] == vlabels[i]).count();
        cross.push(same as f64 / both.len().max(1) as f64);
        checks.push((r, m));
        progress(Stage::Lift, 2 + k, steps);
    }
    let agreement_of = |parts: &PartsModel| -> Result<Vec<f64>> {
        checks
            .iter()
            .map(|(r, m)| pixel_agreement(parts, &r.pictures[..r.pictures.len().min(20)], &m[0]))
            .collect()
    };
    let pixel_votes = agreement_of(&parts)?;
    let mut refine_loss = [0.0; 2];
    if o.refine_feet > 0 {
        let (r, meshes) = renders::render_feet(
            model,
            template,
            o.refine_feet,
            o.refine_views,
            s,
            seed(7),
            false,
            &mut |_| {},
        )?;
        let labels = net_labels(&parts, &r.pictures)?;
        let views: Vec<refine::View> = r
            .pictures
            .iter()
            .zip(labels)
            .enumerate()
            .map(|(k, (p, l))| refine::View {
                mesh: &meshes[k / o.refine_views],
                camera: p.camera.clone().expect("rendered"),
                labels: l,
            })
            .collect();
        let (z, first, last) = refine::refine(&parts.vertex_logits, &views, &o.refine, &mut |_, _| {})?;
        parts.vertex_logits = z;
        refine_loss = [first, last];
    }
    let pixel_refined = agreement_of(&parts)?;
    progress(Stage::Lift, steps, steps);
    seconds.insert("lift".to_string(), t.elapsed().as_secs_f64());
    parts.info.measures = Measures {
        reconstruction_mse: rec,
        coordinate_mse: coo,
        inertia_per_pixel: inertia / n as f64,
        head_accuracy: correct as f64 / n as f64,
        lift_agreement: agree.iter().sum::<f64>() / agree.len().max(1) as f64,
        seen_vertices: agree.len(),
        cross_foot_agreement: cross,
        refine_loss,
        pixel_agreement: pixel_refined,
        pixel_agreement_votes: pixel_votes,
        seconds,
    };
    Ok(parts)
}

/// Pictures of a parts model: the mean foot coloured by part from three sides
/// (`parts.png`), and `count` random renders beside their label maps (`labels.png`).
pub fn pictures(
    parts: &PartsModel,
    model: &TrainedModel,
    template: &Mesh,
    count: usize,
    seed: u64,
) -> Result<Vec<NamedPicture>> {
    let mut mean = model.sample(template, &model.mean_codes()?, &crate::model::Placement::Template)?;
    let labels = parts.vertex_labels();
    mean.colors = Some(
        labels
            .iter()
            .map(|&l| {
                let c = part_colour(l);
                glam::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) / 255.0
            })
            .collect(),
    );
    let sheet = crate::render::preview::views_around(&mean, 256)?;
    let s = parts.info.size;
    let (r, _) = renders::render_feet(model, template, count, 1, s, seed, false, &mut |_| {})?;
    let refs: Vec<&Picture> = r.pictures.iter().collect();
    let probs = parts.label_pictures(&refs)?;
    let mut views = Vec::new();
    for (pic, p) in r.pictures.iter().zip(&probs) {
        let mut px = vec![255u8; 2 * s * s * 3];
        for y in 0..s {
            for x in 0..s {
                let k = y * s + x;
                let o = (y * 2 * s + x) * 3;
                if pic.mask[k] > 0.5 {
                    for c in 0..3 {
                        px[o + c] = (pic.rgb[c * s * s + k].clamp(0.0, 1.0) * 255.0) as u8;
                    }
                    let l = lift::argmax(&p[k * PARTS..(k + 1) * PARTS]).map(|l| l + 1).unwrap_or(0);
                    px[o + s * 3..o + s * 3 + 3].copy_from_slice(&part_colour(l));
                }
            }
        }
        views.push((2 * s, s, px));
    }
    Ok(vec![("parts.png", sheet), ("labels.png", crate::render::png::contact_sheet(&views))])
}
