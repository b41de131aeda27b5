//! Tests of `ply` (kept beside it to keep the module readable).

use super::*;
use crate::error::ErrorKind;
use glam::Vec3;

fn tetra() -> Mesh {
    let mut m = Mesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    m.colors = Some(vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::splat(0.2)]);
    m.update_normals();
    m.keypoints.insert("big toe".into(), 3);
    m.vertex_attributes
        .insert("label".into(), Attribute::scalar(AttributeValues::I32(vec![-1, 0, 7, 1 << 30])));
    m.vertex_attributes
        .insert("prob".into(), Attribute { dim: 2, values: AttributeValues::F32(vec![0.25; 8]) });
    m.set_face_mask("cap", &[true, false, false, true]);
    m
}

fn bytes(m: &Mesh, enc: PlyEncoding) -> Vec<u8> {
    let mut b = Vec::new();
    write_ply_to(&mut b, m, enc).unwrap();
    b
}

fn ascii_ply(body: &str) -> Vec<u8> {
    body.as_bytes().to_vec()
}

const HEAD: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                    property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

#[test]
fn every_encoding_round_trips_every_field() {
    let m = tetra();
    for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
        let r = parse_ply(&bytes(&m, enc)).unwrap();
        assert_eq!(r.positions, m.positions, "{enc:?}");
        assert_eq!(r.faces, m.faces);
        assert_eq!(r.normals, m.normals);
        for (a, b) in r.colors.as_ref().unwrap().iter().zip(m.colors.as_ref().unwrap()) {
            assert!((*a - *b).abs().max_element() <= 0.5 / 255.0 + 1e-7, "{a} vs {b}");
        }
        assert_eq!(r.keypoints, m.keypoints);
        assert_eq!(r.vertex_attributes, m.vertex_attributes);
        assert_eq!(r.face_attributes, m.face_attributes);
    }
}

#[test]
fn uvs_are_per_vertex_when_seamless_and_per_corner_otherwise() {
    let mut m = tetra();
    m.colors = None;
    m.uvs = Some(Uvs { coords: vec![Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::ONE], faces: m.faces.clone() });
    let b = bytes(&m, PlyEncoding::BinaryLittleEndian);
    assert!(String::from_utf8_lossy(&b).contains("property float s\n"));
    assert_eq!(parse_ply(&b).unwrap().uvs, m.uvs);
    // A seam: vertex 0 gets a second UV in face 1.
    let uv = m.uvs.as_mut().unwrap();
    uv.coords.push(Vec2::new(0.5, 0.25));
    uv.faces[1] = [4, 1, 3];
    let b = bytes(&m, PlyEncoding::Ascii);
    assert!(String::from_utf8_lossy(&b).contains("property list uchar float texcoord\n"));
    let r = parse_ply(&b).unwrap();
    let corner = |m: &Mesh, f: usize, k: usize| {
        let uv = m.uvs.as_ref().unwrap();
        uv.coords[uv.faces[f][k] as usize]
    };
    for f in 0..4 {
        for k in 0..3 {
            assert_eq!(corner(&r, f, k), corner(&m, f, k));
        }
    }
    assert_eq!(r.uvs.as_ref().unwrap().coords.len(), 5);
}

/// A texture goes beside the PLY as `<stem>.png`, named by `comment TextureFile` (MeshLab's
/// convention), and comes back with the UVs; without a texture written (a stream) the UVs
/// of a coloured mesh are left out, so that viewers show its colours; a missing texture
/// file is an error naming the comment, or a warning with the texture dropped when lenient.
#[test]
fn a_texture_travels_beside_the_ply_and_uvs_without_it_give_way_to_colours() {
    let mut m = tetra();
    m.uvs = Some(Uvs { coords: vec![Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::ONE], faces: m.faces.clone() });
    let streamed = String::from_utf8_lossy(&bytes(&m, PlyEncoding::BinaryLittleEndian)).into_owned();
    assert!(!streamed.contains("property float s\n") && !streamed.contains("TextureFile"), "{streamed}");
    let img = image::RgbImage::from_fn(8, 4, |x, y| image::Rgb([x as u8 * 30, y as u8 * 60, 7]));
    m.texture = Some(crate::mesh::Texture { path: "skin.png".into(), image: img.clone() });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foot.ply");
    write_ply(&path, &m, PlyEncoding::BinaryLittleEndian).unwrap();
    let head = std::fs::read(&path).unwrap();
    assert!(String::from_utf8_lossy(&head).contains("comment TextureFile foot.png\n"));
    let r = read_ply(&path).unwrap();
    assert_eq!(r.uvs, m.uvs);
    let t = r.texture.as_ref().expect("the texture is read back");
    assert_eq!(t.image, img);
    assert_eq!(t.path, dir.path().join("foot.png"));
    std::fs::remove_file(dir.path().join("foot.png")).unwrap();
    let e = read_ply(&path).unwrap_err().to_string();
    assert!(e.contains("foot.png") && e.contains("TextureFile"), "{e}");
    let (r, w) = read_ply_with(&path, true).unwrap();
    assert!(r.texture.is_none() && r.uvs.is_some() && w.len() == 1, "{w:?}");
    assert!(w[0].message.contains("foot.png"), "{w:?}");
}

#[test]
fn polygons_are_fanned_with_their_attributes_copied() {
    let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty double x\nproperty double y\n\
                property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
                property uchar alpha\nelement face 2\nproperty list uint8 uint32 vertex_index\n\
                property ushort part\nproperty list uchar float texcoord\nelement edge 1\n\
                property int vertex1\nproperty int vertex2\nend_header\n\
                0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n0 1 0 0 0 0 255\n2 0 0 255 255 255 255\n\
                4 0 1 2 3 9 8 0 0 1 0 1 1 0 1\n3 1 4 2 65535 6 1 0 1 1 1 1\n0 1\n";
    let m = parse_ply(text.as_bytes()).unwrap();
    assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
    assert_eq!(m.face_attributes["part"].values, AttributeValues::I32(vec![9, 9, 65535]));
    assert_eq!(m.colors.as_ref().unwrap()[1], Vec3::Y);
    let uv = m.uvs.unwrap();
    assert_eq!(uv.coords[uv.faces[1][2] as usize], Vec2::new(0.0, 1.0));
    assert_eq!(uv.coords.len(), 4, "distinct corner UVs");
}

#[test]
fn bad_input_is_an_error_naming_the_element() {
    // Out-of-range index, in ascii: line and face.
    let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"))).unwrap_err();
    assert_eq!(e.place(), Some("line 13 (face 0)"), "{e}");
    assert!(e.message().contains("vertex index 3 is out of range"), "{e}");
    // NaN coordinate.
    let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"))).unwrap_err();
    assert_eq!(e.place(), Some("line 11 (vertex 1)"), "{e}");
    assert!(e.message().contains("not finite"), "{e}");
    // Garbage number.
    let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"))).unwrap_err();
    assert!(e.message().contains("found 'zero'"), "{e}");
    // Truncated ascii.
    let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1"))).unwrap_err();
    assert!(e.message().contains("ends early") && e.place().unwrap().contains("vertex 2"), "{e}");
    // A face with two corners.
    let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1 0\n2 0 1\n"))).unwrap_err();
    assert!(e.message().contains("at least 3"), "{e}");
    // A triangle's texcoord list with 4 values (two corners' u v) instead of 6, and one with
    // 6 read as its three corners' UVs.
    let uv_head = HEAD.replace(
        "vertex_indices\nend_header",
        "vertex_indices\nproperty list uchar float texcoord\nend_header",
    );
    let e = parse_ply(&ascii_ply(&format!("{uv_head}0 0 0\n1 0 0\n0 1 0\n3 0 1 2 4 0 0 1 0\n"))).unwrap_err();
    assert!(e.message().contains("texcoord has 4 values but the face has 3 corners"), "{e}");
    assert_eq!(e.place(), Some("line 14 (face 0)"), "{e}");
    let m = parse_ply(&ascii_ply(&format!("{uv_head}0 0 0\n1 0 0\n0 1 0\n3 0 1 2 6 0 0 1 0 0 1\n"))).unwrap();
    assert!(m.uvs.is_some(), "six values are the corners' UVs");
    // Truncated binary: element named, no line.
    let m = tetra();
    let b = bytes(&m, PlyEncoding::BinaryLittleEndian);
    let e = parse_ply(&b[..b.len() - 5]).unwrap_err();
    assert_eq!(e.place(), Some("face 3"), "{e}");
    assert!(e.message().contains("ends early"), "{e}");
    let e = parse_ply(&b[..b.len() - 120]).unwrap_err();
    assert!(e.place().unwrap().starts_with("vertex "), "{e}");
    // Binary out-of-range and negative index.
    let mut bad = m.clone();
    bad.faces[2] = [0, 1, 2];
    let mut b = bytes(&bad, PlyEncoding::BinaryBigEndian);
    let n = b.len();
    // Face 3 is the last face; its layout: count, 3 × i32, cap u8. Its last index sits at n-5..n-1.
    b[n - 5..n - 1].copy_from_slice(&(-2i32).to_be_bytes());
    let e = parse_ply(&b).unwrap_err();
    assert_eq!(e.place(), Some("face 3"));
    assert!(e.message().contains("vertex index -2"), "{e}");
    // Garbage and headers.
    let e = parse_ply(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Parse);
    let e = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n").unwrap_err();
    assert!(e.message().contains("end_header"), "{e}");
    let e =
        parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n").unwrap_err();
    assert!(e.message().contains("lacks x, y or z"), "{e}");
    let e =
        parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty flaot x\nend_header\n").unwrap_err();
    assert!(e.place().unwrap().starts_with("line 4"), "{e}");
    let e = parse_ply(b"ply\nformat ascii 1.0\nend_header\n").unwrap_err();
    assert!(e.message().contains("no 'vertex' element"), "{e}");
    // A uint attribute above i32::MAX.
    let t = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
             property uint id\nend_header\n0 0 0 4000000000\n";
    assert!(parse_ply(t.as_bytes()).unwrap_err().message().contains("does not fit"));
    // Keypoint beyond the vertices.
    let t = format!(
        "{}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        HEAD.replace("element vertex", "comment find-keypoint 9 heel\nelement vertex")
    );
    assert!(parse_ply(t.as_bytes()).unwrap_err().message().contains("vertex 9"));
}

#[test]
fn nan_in_a_binary_vertex_is_named_by_the_fast_path() {
    let b = bytes(&tetra(), PlyEncoding::BinaryLittleEndian);
    let start = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    // x y z nx ny nz (f32), red green blue (u8), label (i32), prob_0 prob_1 (f32).
    let stride = 6 * 4 + 3 + 4 + 2 * 4;
    let mut b = b.clone();
    b[start + 2 * stride..start + 2 * stride + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = parse_ply(&b).unwrap_err();
    assert_eq!(e.place(), Some("vertex 2"), "{e}");
    assert!(e.message().contains("not finite"), "{e}");
}

#[test]
fn writing_refuses_unstorable_names_and_invalid_meshes() {
    let mut m = tetra();
    m.vertex_attributes.insert("red".into(), Attribute::scalar(AttributeValues::U8(vec![0; 4])));
    assert!(write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).is_err());
    let mut m = tetra();
    m.face_attributes.insert("two words".into(), Attribute::scalar(AttributeValues::U8(vec![0; 4])));
    assert!(write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).is_err());
    let mut m = tetra();
    m.positions[0].x = f32::NAN;
    let e = write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).unwrap_err();
    assert_eq!(e.place(), Some("vertex 0"));
}
