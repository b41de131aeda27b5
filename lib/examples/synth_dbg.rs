use find::synth::*;
use glam::Vec3;
fn main() {
    let id = template_identity();
    let l = id.foot_length as f32;
    let f = anatomy::Foot::new(&id, &JointAngles::default(), (Vec3::new(0.0, 0.0, 0.14), Vec3::Z));
    for p in [
        Vec3::new(0.1, 0.0, 0.05),
        Vec3::new(0.5, 0.0, 0.05),
        Vec3::new(0.9, 0.0, 0.1),
        Vec3::new(0.2, 0.0, 0.4),
        Vec3::new(0.5, 0.5, 0.5),
    ] {
        println!("{:?} -> {:?}", p, f.sdf_parts(p * l));
    }
}
