use super::build::*;
use super::model::*;
use super::net::{FeatureNet, Projection, TrainOptions};
use super::renders::{Picture, Renders};
use super::*;
use crate::mesh::Mesh;
use crate::render::camera::random_views;
use crate::render::raster::rasterize;
use candle_core::{Device, Tensor};
use glam::DVec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A foot-sized ellipsoid (24 × 9 × 6 cm) of about 1.5K vertices.
fn ellipsoid() -> Mesh {
    let mut m = crate::shapes::cube_sphere(16);
    for p in &mut m.positions {
        *p = p.normalize() * glam::Vec3::new(0.12, 0.045, 0.03);
    }
    m
}

/// Oracle 13 of render-parts.md: parts defined geometrically on the mesh (k-means of its
/// vertex positions), rendered as hard labels from FIND's fitting views (each pixel the
/// part of its visible face's nearest corner), lifted back by the same votes and
/// smoothing as the learned parts: at least 95 % of the seen vertices that are not on a
/// part boundary get their part back (measured: all 685 seen interior vertices of 1,538,
/// with 0 and with 2 smoothing passes).
#[test]
fn lift_round_trip_recovers_geometric_parts() {
    let mesh = ellipsoid();
    let v = mesh.vertex_count();
    let rows: Vec<f32> = mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    let (centres, _) = kmeans::kmeans(&rows, 3, PARTS, 50, 7);
    let truth: Vec<usize> = rows.chunks_exact(3).map(|r| kmeans::nearest(r, &centres, 3).0).collect();
    let cams = random_views(60, 64, 0.3, DVec3::ZERO, 3);
    let neighbours = crate::mesh::vertex_neighbours(&mesh);
    let interior: Vec<bool> = (0..v)
        .map(|i| {
            let (o, l) = (&neighbours.0, &neighbours.1);
            l[o[i] as usize..o[i + 1] as usize].iter().all(|&j| truth[j as usize] == truth[i])
        })
        .collect();
    for passes in [0, 2] {
        let mut votes = lift::Votes::new(v, PARTS);
        for cam in &cams {
            let f = rasterize(&mesh.positions, &mesh.faces, cam, None).unwrap();
            let mut probs = vec![0f32; f.face.len() * PARTS];
            for (k, (&fc, b)) in f.face.iter().zip(&f.bary).enumerate() {
                if fc < 0 {
                    continue;
                }
                let t = mesh.faces[fc as usize];
                let corner = (0..3).max_by(|&a, &c| b[a].total_cmp(&b[c])).unwrap();
                probs[k * PARTS + truth[t[corner] as usize]] = 1.0;
            }
            votes.add(&f, &mesh.faces, &probs);
        }
        let got = lift::labels_of(&votes.probabilities(&neighbours, passes), PARTS);
        let checked: Vec<usize> = (0..v).filter(|&i| votes.seen(i) && interior[i]).collect();
        let right = checked.iter().filter(|&&i| got[i] == truth[i]).count();
        let share = right as f64 / checked.len() as f64;
        eprintln!("smoothing {passes}: {right} of {} interior seen vertices ({share:.4})", checked.len());
        // Upper-hemisphere views see the top half; a third of the vertices at least are
        // seen and off the boundaries.
        assert!(checked.len() > v / 3, "seen interior vertices: {}", checked.len());
        assert!(share >= 0.95, "smoothing {passes}: {share}");
        // The votes' own agreement is high for geometric parts.
        let agree: Vec<f64> = votes.agreement(&got).into_iter().flatten().collect();
        let mean = agree.iter().sum::<f64>() / agree.len() as f64;
        assert!(mean > 0.9, "agreement {mean}");
    }
}

/// Unseen vertices take their neighbours' parts; a mesh nobody saw is uniform.
#[test]
fn unseen_vertices_are_filled_from_neighbours() {
    let mesh = ellipsoid();
    let neighbours = crate::mesh::vertex_neighbours(&mesh);
    let votes = lift::Votes::new(mesh.vertex_count(), PARTS);
    let p = votes.probabilities(&neighbours, 0);
    assert!(p.iter().all(|&x| (x - 1.0 / PARTS as f32).abs() < 1e-6));
    // One view from above: the underside is filled, every row sums to 1.
    let cam = crate::render::Camera::orbit(64, 0.3, 89.0, 0.0, DVec3::ZERO, DVec3::X);
    let f = rasterize(&mesh.positions, &mesh.faces, &cam, None).unwrap();
    let mut probs = vec![0f32; f.face.len() * PARTS];
    for k in 0..f.face.len() {
        probs[k * PARTS + 3] = 1.0;
    }
    let mut votes = lift::Votes::new(mesh.vertex_count(), PARTS);
    votes.add(&f, &mesh.faces, &probs);
    let unseen = (0..mesh.vertex_count()).filter(|&i| !votes.seen(i)).count();
    assert!(unseen > 100, "the underside is unseen: {unseen}");
    let p = votes.probabilities(&neighbours, 1);
    for r in p.chunks_exact(PARTS) {
        assert!((r.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert_eq!(lift::argmax(r), Some(3));
    }
}

/// The box filter: a 4×4 image halves to the means of its 2×2 blocks; a constant image
/// stays constant up and down; a 3→2 resample averages the pixels whose centres fall in
/// each footprint.
#[test]
fn resample_is_a_box_filter() {
    let img: Vec<f64> = (0..16).map(|v| v as f64).collect();
    assert_eq!(resample(&img, 4, 4, 1, 2), vec![2.5, 4.5, 10.5, 12.5]);
    let flat = vec![0.25; 5 * 5 * 3];
    for s in [2, 5, 11] {
        assert!(resample(&flat, 5, 5, 3, s).iter().all(|&v| (v - 0.25).abs() < 1e-12), "{s}");
    }
    // 3 → 2: footprints [0, 1.5) and [1.5, 3): centres 0.5, 1.5, 2.5 → {0, 1}, {2}… by
    // the half-open rule the first takes 0 only when 1.5 is on the edge: centre 1.5 goes
    // to the second footprint.
    let row = vec![0.0, 3.0, 6.0, 0.0, 3.0, 6.0, 0.0, 3.0, 6.0];
    let out = resample(&row, 3, 3, 1, 2);
    assert_eq!(out[0], 0.0);
    assert_eq!(out[1], 4.5);
}

/// Bilinear resizing matches PyTorch's `interpolate(mode="bilinear", align_corners=False)`
/// on a known case: [0, 1] → [0, 0.25, 0.75, 1] per axis.
#[test]
fn bilinear_resize_matches_pytorch() {
    let x = Tensor::from_vec(vec![0f32, 1.0, 0.0, 1.0], (1, 1, 2, 2), &Device::Cpu).unwrap();
    let y = net::resize_bilinear(&x, 4).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    for r in 0..4 {
        assert_eq!(&y[r * 4..r * 4 + 4], &[0.0, 0.25, 0.75, 1.0]);
    }
}

/// The projection finds a dominant direction and standardises.
#[test]
fn projection_keeps_the_leading_direction() {
    let mut rng = StdRng::seed_from_u64(1);
    let mut rows = Vec::new();
    for _ in 0..2000 {
        let t: f32 = rng.random_range(-1.0..1.0);
        let e: f32 = rng.random_range(-0.01..0.01);
        // Channels 0 and 1 move together; 2 is small noise scaled up to unit variance by
        // the standardisation, so it is the second direction.
        rows.extend([t * 5.0 + 1.0, t * 3.0 - 2.0, e]);
    }
    let p = Projection::fit(&rows, 3, &[3], &[1.0], 2);
    let c = &p.components[0];
    assert!((c[0].abs() - c[1].abs()).abs() < 1e-3 && c[2].abs() < 0.05, "{c:?}");
    let out = p.apply(&rows);
    assert_eq!(out.len(), 2000 * 2);
    // Tensor and row paths agree.
    let t = p.apply_tensor(&Tensor::from_vec(rows[..30].to_vec(), (10, 3), &Device::Cpu).unwrap()).unwrap();
    let tv = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    for (a, b) in tv.iter().zip(&out[..20]) {
        assert!((a - b).abs() < 1e-5);
    }
}

/// Group weights set each group's share of the standardised variance: two groups of
/// independent unit-ish channels (4 and 2 channels) weighted 1 and 9 carry total variances
/// 1 and 9 after the scaling, whatever their raw scales, so the leading direction is in
/// the heavier group.
#[test]
fn projection_group_weights_set_each_groups_variance() {
    let mut rng = StdRng::seed_from_u64(2);
    let mut rows = Vec::new();
    let n = 4000;
    for _ in 0..n {
        for k in 0..6 {
            let raw: f32 = rng.random_range(-1.0..1.0);
            // Raw scales differ wildly; the standardisation must undo them.
            rows.push(raw * [100.0, 0.1, 3.0, 7.0, 0.02, 50.0][k]);
        }
    }
    let p = Projection::fit(&rows, 6, &[4, 2], &[1.0, 9.0], 6);
    let mut var = [0f64; 6];
    for r in rows.chunks_exact(6) {
        for k in 0..6 {
            var[k] += (((r[k] - p.mean[k]) / p.scale[k]) as f64).powi(2) / n as f64;
        }
    }
    let first: f64 = var[..4].iter().sum();
    let second: f64 = var[4..].iter().sum();
    assert!((first - 1.0).abs() < 1e-6 && (second - 9.0).abs() < 1e-5, "group variances {first}, {second}");
    let c = &p.components[0];
    assert!(c[4] * c[4] + c[5] * c[5] > 0.99, "the leading direction lies in the weighted group: {c:?}");
}

/// A few training steps on rendered ellipsoid pictures lower the loss; weights round-trip
/// through their tensors; the same seed gives the same network.
#[test]
fn the_network_trains_and_round_trips() {
    let mesh = {
        let mut m = ellipsoid();
        m.colors = Some(
            m.positions.iter().map(|p| glam::Vec3::new(0.5 + p.x * 3.0, 0.6, 0.4 - p.z * 5.0)).collect(),
        );
        m
    };
    let coords = renders::template_coords(&mesh);
    let cams = random_views(8, 16, 0.3, DVec3::ZERO, 1);
    let pictures: Vec<Picture> = cams
        .iter()
        .map(|c| renders::picture(&mesh, &coords, c, &crate::render::Light::default()).unwrap())
        .collect();
    let r = Renders { size: 16, pictures };
    let net = FeatureNet::new(16, 8, 3).unwrap();
    let refs: Vec<&Picture> = r.pictures.iter().collect();
    let batch = |net: &FeatureNet| {
        let input = input_tensor(&refs, 16).unwrap();
        let rgb: Vec<f32> = refs.iter().flat_map(|p| p.rgb.clone()).collect();
        let co: Vec<f32> = refs.iter().flat_map(|p| p.coords.clone()).collect();
        let m: Vec<f32> = refs.iter().flat_map(|p| p.mask.clone()).collect();
        let b = net::Batch {
            input,
            rgb: Tensor::from_vec(rgb, (8, 3, 16, 16), &Device::Cpu).unwrap(),
            coords: Tensor::from_vec(co, (8, 3, 16, 16), &Device::Cpu).unwrap(),
            mask: Tensor::from_vec(m, (8, 1, 16, 16), &Device::Cpu).unwrap(),
        };
        net.loss(&b, 1.0).unwrap().0.to_scalar::<f32>().unwrap()
    };
    let before = batch(&net);
    let opts = TrainOptions { steps: 60, batch: 8, mask_ratio: 0.0, ..TrainOptions::default() };
    train_network(&net, &r, &opts, 5, &mut |_, _| {}).unwrap();
    let after = batch(&net);
    assert!(after < 0.5 * before, "loss {before} → {after}");
    let back = FeatureNet::from_tensors(16, 8, &net.tensors()).unwrap();
    let x = input_tensor(&refs[..2], 16).unwrap();
    let (a, b) = (net.hypercolumn(&x).unwrap(), back.hypercolumn(&x).unwrap());
    assert_eq!(
        a.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        b.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    );
    assert_eq!(a.dims(), &[2, net::hypercolumn_channels(8), 16, 16]);
    let again = FeatureNet::new(16, 8, 3).unwrap();
    let n1 = FeatureNet::new(16, 8, 3).unwrap();
    assert_eq!(
        again.tensors()["e1.weight"].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        n1.tensors()["e1.weight"].flatten_all().unwrap().to_vec1::<f32>().unwrap()
    );
    assert!(FeatureNet::new(20, 8, 0).is_err(), "size not a multiple of 8");
    let mut bad = net.tensors();
    bad.remove("d2.bias");
    assert!(FeatureNet::from_tensors(16, 8, &bad).unwrap_err().message().contains("d2.bias"));
}
