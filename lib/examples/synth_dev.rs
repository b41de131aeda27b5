use find::synth::*;
use std::time::Instant;
fn main() {
    let faces: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(20000);
    let t = Instant::now();
    let tex = texture::sample_texture(&mut rand::SeedableRng::seed_from_u64(1));
    let opts = ScanOptions {
        faces,
        placement: Placement::Canonical,
        cut_tilt_deg: 0.0,
        cut_height: (0.13, 0.13),
        ..ScanOptions::default()
    };
    let s = scan(&template_identity(), &tex, &Pose::t_pose(), &opts, 3).unwrap();
    eprintln!(
        "scan {:.2}s faces {} h {:.2}mm",
        t.elapsed().as_secs_f64(),
        s.mesh.face_count(),
        s.truth.grid_spacing * 1e3
    );
    let topo = find::mesh::Topology::of(&s.mesh);
    eprintln!("manifold {} loops {}", topo.is_manifold(), find::mesh::boundary_loops(&s.mesh).len());
    find::io::obj::write_obj(std::path::Path::new("/tmp/synth/t.obj"), &s.mesh).unwrap();
    let mut real =
        find::io::read_mesh(std::path::Path::new("/work/shared/data/find-template/template.obj")).unwrap();
    let cap =
        find::io::read_npy(std::path::Path::new("/work/shared/data/find-template/templ_masked_faces.npy"))
            .unwrap();
    let idx = cap.to_indices(real.faces.len(), "cap").unwrap();
    let mut mask = vec![false; real.faces.len()];
    for i in idx {
        mask[i as usize] = true;
    }
    real.set_face_mask("cap", &mask);
    let t = Instant::now();
    let r = realism::compare(&real, &s.mesh, 0.10, 50000).unwrap();
    eprintln!(
        "realism {:.2}s: s->r {:.2} r->s {:.2} sym {:.2} p95 {:.2} mm scale {:?}",
        t.elapsed().as_secs_f64(),
        r.synth_to_real * 1e3,
        r.real_to_synth * 1e3,
        r.symmetric * 1e3,
        r.p95 * 1e3,
        r.scale
    );
}
