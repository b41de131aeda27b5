//! Tests of `obj` (kept beside it to keep the module readable).

use super::*;
use crate::error::ErrorKind;

fn parse(text: &str) -> Result<Mesh> {
    parse_obj(text.as_bytes(), None)
}

fn write(mesh: &Mesh) -> String {
    let mut b = Vec::new();
    write_obj_to(&mut b, mesh, None).unwrap();
    String::from_utf8(b).unwrap()
}

#[test]
fn vertex_order_is_the_files_even_when_faces_use_vertices_out_of_order() {
    let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 3 1 2\n").unwrap();
    assert_eq!(m.positions, vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::splat(5.0)]);
    assert_eq!(m.faces, vec![[2, 0, 1]]);
}

#[test]
fn seams_colours_normals_polygons_and_groups() {
    let text = "\
# a quad and a triangle in two groups, sharing vertices 2 and 3
o first
v 0 0 0 1 0 0
v 1 0 0 0 1 0
v 1 1 0 0 0 1
v 0 1 0 1 1 1
v 2 0 0 0.5 0.5 0.5
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.25 0.5
vn 0 0 1
g second
f 1/1/1 2/2/1 3/3/1 4/4/1
g third
usemtl nothing
s 1
f 2/5/1 5/2/1 3/3/1
";
    let m = parse(text).unwrap();
    assert_eq!(m.vertex_count(), 5);
    assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
    let uv = m.uvs.as_ref().unwrap();
    assert_eq!(uv.coords.len(), 5);
    assert_eq!(uv.faces, vec![[0, 1, 2], [0, 2, 3], [4, 1, 2]]);
    // Vertex 1 has two UVs (a seam), and kept one vertex.
    assert_ne!(uv.faces[0][1], uv.faces[2][0]);
    assert_eq!(m.colors.as_ref().unwrap()[4], Vec3::splat(0.5));
    assert_eq!(m.normals.as_ref().unwrap()[3], Vec3::Z);
    assert!(m.face_attributes.is_empty(), "last vt is not (0,0): no cap");
}

#[test]
fn negative_indices_and_byte_colours() {
    let m = parse("v 0 0 0 255 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 255\nf -3 -2 -1\n").unwrap();
    assert_eq!(m.faces, vec![[0, 1, 2]]);
    assert_eq!(m.colors.unwrap()[1], Vec3::Y);
}

#[test]
fn inconsistent_corner_normals_are_averaged() {
    let m =
        parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 1 0 0\nvn 0 1 0\nf 1//1 2//1 3//1\nf 2//2 4//2 3//2\n")
            .unwrap();
    let n = m.normals.unwrap();
    assert_eq!(n[0], Vec3::X);
    assert!((n[1] - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6);
    assert_eq!(n[3], Vec3::Y);
}

#[test]
fn the_cap_convention_is_read_and_written() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0.5 0.5\nvt 1 0\nvt 0 0\n\
                f 1/1 3/1 2/2\nf 1/3 2/3 4/3\nf 1/1 4/1 3/1\nf 2/3 3/3 4/3\n";
    let m = parse(text).unwrap();
    assert_eq!(m.face_mask(CAP_ATTRIBUTE).unwrap(), vec![false, true, false, true]);
    // Written back as it was: the same vt list and cap faces on the final vt.
    let again = parse(&write(&m)).unwrap();
    assert_eq!(again.uvs, m.uvs);
    assert_eq!(again.face_mask(CAP_ATTRIBUTE), m.face_mask(CAP_ATTRIBUTE));
    // A cap mask set in code gets a final `vt 0 0` that its faces use.
    let mut m2 = m.clone();
    m2.set_face_mask(CAP_ATTRIBUTE, &[true, false, false, false]);
    let text2 = write(&m2);
    assert!(text2.contains("vt 0 0\nf 1/4 3/4 2/4\n"), "{text2}");
    let back = parse(&text2).unwrap();
    assert_eq!(back.face_mask(CAP_ATTRIBUTE).unwrap(), vec![true, false, false, false]);
    // Without a mask, faces on a final (0,0) must not read back as caps.
    let mut m3 = m.clone();
    m3.face_attributes.clear();
    assert!(parse(&write(&m3)).unwrap().face_attributes.is_empty());
}

#[test]
fn keypoint_comments_round_trip_and_are_checked() {
    let mut m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    m.keypoints.insert("big toe".into(), 2);
    m.keypoints.insert("heel".into(), 0);
    let text = write(&m);
    assert!(text.contains("# find-keypoint 2 big toe\n"));
    assert_eq!(parse(&text).unwrap().keypoints, m.keypoints);
    let e = parse("# find-keypoint 7 heel\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
    assert_eq!(e.place(), Some("line 1"));
    assert!(e.message().contains("vertex 7"), "{e}");
    let e = parse("# find-keypoint heel\nv 0 0 0\n").unwrap_err();
    assert!(e.message().contains("<vertex index> <name>"), "{e}");
    m.keypoints.insert("bad\nname".into(), 1);
    assert!(write_obj_to(&mut Vec::new(), &m, None).is_err());
}

#[test]
fn bad_input_is_an_error_naming_the_line() {
    let cases: &[(&str, usize, &str)] = &[
        ("v 0 0 0\nv 1 0\n", 2, "3 coordinates"),
        ("v 0 0 0\nv 1 0 x\n", 2, "found 'x'"),
        ("v 0 0 0\nv nan 0 0\n", 2, "not finite"),
        ("v 0 0 0\nv inf 0 0\n", 2, "not finite"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", 4, "vertex index 4 is out of range"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", 4, "vertex index 0 is out of range"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", 4, "vertex index -4"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n", 5, "texture coordinate index 2"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n", 4, "normal index 1"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", 4, "at least 3 vertices"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n", 5, "mix formats"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3a\n", 4, "found '3a'"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1/1 2 3\n", 6, "more than three"),
        ("v 0 0 0\nvt 0 0 0 0\n", 2, "1 to 3 numbers"),
        ("v 0 0 0\nvn 0 0\n", 2, "3 numbers"),
        ("v 0 0 0\nhello world\n", 2, "unknown OBJ statement 'hello'"),
        ("v 0 0 0\n\u{1}\u{2}garbage\n", 2, "unknown OBJ statement"),
    ];
    for &(text, line, needle) in cases {
        let e = parse(text).unwrap_err();
        assert_eq!(e.place(), Some(at_line(line).as_str()), "{text:?}: {e}");
        assert!(e.message().contains(needle), "{text:?}: {e}");
    }
    let e = parse_obj(b"v 0 0 0\n\xff\xfe\x00binary", None).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Parse);
    assert!(e.message().contains("UTF-8"), "{e}");
    let e = parse("# nothing here\n").unwrap_err();
    assert!(e.message().contains("no vertices"), "{e}");
}

#[test]
fn names_in_mtllib_and_map_kd_never_reach_outside_the_folder() {
    let base = std::env::temp_dir().join(format!("find-obj-names-{}", std::process::id()));
    let dir = base.join("scan");
    std::fs::create_dir_all(dir.join("tex")).unwrap();
    let px = |c| image::RgbImage::from_pixel(2, 2, image::Rgb([c, c, c]));
    // A texture and an MTL outside the OBJ's folder, which hostile names point at.
    px(200).save(base.join("secret.png")).unwrap();
    std::fs::write(base.join("outer.mtl"), "newmtl m\nmap_Kd secret.png\n").unwrap();
    let obj =
        |mtl: &str| format!("mtllib {mtl}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl m\nf 1/1 2/1 3/1\n");
    let outer = base.join("outer.mtl").display().to_string();
    for bad in ["../outer.mtl", outer.as_str(), "tex/../../outer.mtl"] {
        let e = parse_obj(obj(bad).as_bytes(), Some(&dir)).unwrap_err();
        assert!(e.to_string().contains("mtllib"), "{bad}: {e}");
    }
    // map_Kd climbing out or absolute: only the bare name is looked for beside the MTL.
    let secret = base.join("secret.png").display().to_string();
    for bad in ["../secret.png", secret.as_str(), "..\\secret.png"] {
        std::fs::write(dir.join("m.mtl"), format!("newmtl m\nmap_Kd {bad}\n")).unwrap();
        let e = parse_obj(obj("m.mtl").as_bytes(), Some(&dir)).unwrap_err();
        assert!(e.to_string().contains("only its file name is looked for"), "{bad}: {e}");
        px(50).save(dir.join("secret.png")).unwrap();
        let m = parse_obj(obj("m.mtl").as_bytes(), Some(&dir)).unwrap();
        let t = m.texture.unwrap();
        assert_eq!((t.path.parent().unwrap(), t.image.get_pixel(0, 0).0[0]), (dir.as_path(), 50), "{bad}");
        std::fs::remove_file(dir.join("secret.png")).unwrap();
    }
    // A relative path that descends is followed.
    px(90).save(dir.join("tex").join("skin.png")).unwrap();
    std::fs::write(dir.join("m.mtl"), "newmtl m\nmap_Kd ./tex/skin.png\n").unwrap();
    let m = parse_obj(obj("m.mtl").as_bytes(), Some(&dir)).unwrap();
    assert_eq!(m.texture.unwrap().image.get_pixel(1, 1).0[0], 90);
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn missing_mtl_and_texture_files_are_errors_naming_them() {
    let dir = std::env::temp_dir().join(format!("find-obj-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n";
    let e = parse_obj(obj.as_bytes(), Some(&dir)).unwrap_err();
    assert!(e.path().unwrap().ends_with("gone.mtl"), "{e}");
    std::fs::write(dir.join("m.mtl"), "newmtl skin\nmap_Kd -s 1 1 1 skin.png\n").unwrap();
    let obj = obj.replace("gone.mtl", "m.mtl").replace("vt 0 0", "usemtl skin\nvt 0 0");
    let e = parse_obj(obj.as_bytes(), Some(&dir)).unwrap_err();
    assert!(e.to_string().contains("texture 'skin.png'") && e.to_string().contains("m.mtl"), "{e}");
    // With the image present it loads.
    image::RgbImage::from_pixel(4, 2, image::Rgb([10, 20, 30])).save(dir.join("skin.png")).unwrap();
    let m = parse_obj(obj.as_bytes(), Some(&dir)).unwrap();
    let t = m.texture.unwrap();
    assert_eq!(t.image.dimensions(), (4, 2));
    assert_eq!(t.image.get_pixel(3, 1).0, [10, 20, 30]);
    // A corrupt image is an error naming it.
    std::fs::write(dir.join("skin.png"), b"not a png").unwrap();
    let e = parse_obj(obj.as_bytes(), Some(&dir)).unwrap_err();
    assert!(e.path().unwrap().ends_with("skin.png"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
