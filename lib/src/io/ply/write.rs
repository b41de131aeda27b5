//! The PLY writer (`write_ply_to`): header from the mesh's attributes, then the binary or
//! ASCII payload.

use super::*;

/// The property names an attribute is written as.
fn attribute_columns(name: &str, a: &Attribute, reserved: &[&str], element: &str) -> Result<Vec<String>> {
    let valid = !name.is_empty()
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.:".contains(&b))
        && !reserved.contains(&name);
    if !valid {
        return Err(Error::invalid_argument(format!(
            "the {element} attribute name '{name}' cannot be a PLY property (reserved, empty or with spaces)"
        ))
        .with_fix("rename the attribute (letters, digits and _ only)"));
    }
    let cols: Vec<String> =
        if a.dim == 1 { vec![name.to_string()] } else { (0..a.dim).map(|k| format!("{name}_{k}")).collect() };
    if let Some(c) = cols.iter().find(|c| reserved.contains(&c.as_str())) {
        return Err(Error::invalid_argument(format!(
            "the {element} attribute column '{c}' is a reserved name"
        )));
    }
    Ok(cols)
}

fn scalar_of(v: &AttributeValues) -> ScalarType {
    match v {
        AttributeValues::F32(_) => ScalarType::Float,
        AttributeValues::I32(_) => ScalarType::Int,
        AttributeValues::U8(_) => ScalarType::UChar,
    }
}

/// Where one scalar of the payload goes.
trait Sink {
    fn f32(&mut self, x: f32);
    fn i32(&mut self, x: i32);
    fn u8(&mut self, x: u8);
    fn end(&mut self);
    fn buf(&mut self) -> &mut Vec<u8>;
}

struct BinSink<const BE: bool>(Vec<u8>);

impl<const BE: bool> Sink for BinSink<BE> {
    #[inline(always)]
    fn f32(&mut self, x: f32) {
        self.0.extend_from_slice(&if BE { x.to_be_bytes() } else { x.to_le_bytes() });
    }
    #[inline(always)]
    fn i32(&mut self, x: i32) {
        self.0.extend_from_slice(&if BE { x.to_be_bytes() } else { x.to_le_bytes() });
    }
    #[inline(always)]
    fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    #[inline(always)]
    fn end(&mut self) {}
    fn buf(&mut self) -> &mut Vec<u8> {
        &mut self.0
    }
}

struct AsciiSink {
    out: Vec<u8>,
    first: bool,
    f: zmij::Buffer,
    i: itoa::Buffer,
}

impl AsciiSink {
    #[inline]
    fn sep(&mut self) {
        if !self.first {
            self.out.push(b' ');
        }
        self.first = false;
    }
}

impl Sink for AsciiSink {
    fn f32(&mut self, x: f32) {
        self.sep();
        let s = self.f.format_finite(x);
        self.out.extend_from_slice(s.strip_suffix(".0").unwrap_or(s).as_bytes());
    }
    fn i32(&mut self, x: i32) {
        self.sep();
        self.out.extend_from_slice(self.i.format(x).as_bytes());
    }
    fn u8(&mut self, x: u8) {
        self.sep();
        self.out.extend_from_slice(self.i.format(x).as_bytes());
    }
    fn end(&mut self) {
        self.out.push(b'\n');
        self.first = true;
    }
    fn buf(&mut self) -> &mut Vec<u8> {
        &mut self.out
    }
}

/// Per-vertex UVs when every vertex has one UV value (seamless), else `None`.
fn per_vertex_uvs(mesh: &Mesh, uv: &Uvs) -> Option<Vec<Vec2>> {
    let mut out: Vec<Option<Vec2>> = vec![None; mesh.positions.len()];
    for (t, u) in mesh.faces.iter().zip(&uv.faces) {
        for k in 0..3 {
            let c = uv.coords[u[k] as usize];
            match out[t[k] as usize] {
                None => out[t[k] as usize] = Some(c),
                Some(old) if old == c => {}
                Some(_) => return None,
            }
        }
    }
    Some(out.into_iter().map(|c| c.unwrap_or(Vec2::ZERO)).collect())
}

/// Writes PLY to a stream (no texture: UVs only when the mesh has no vertex colours, see
/// the module doc).
pub fn write_ply_to(writer: &mut dyn Write, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    write_ply_with_texture(writer, mesh, encoding, None)
}

/// [`write_ply_to`] with `texture`, the texture file written beside it, named in the header.
pub(super) fn write_ply_with_texture(
    writer: &mut dyn Write,
    mesh: &Mesh,
    encoding: PlyEncoding,
    texture: Option<&str>,
) -> Result<()> {
    mesh.check_writable()?;
    let float = || PropertyType::Scalar(ScalarType::Float);
    let mut header = Header::new();
    header.encoding = match encoding {
        PlyEncoding::Ascii => Encoding::Ascii,
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian => Encoding::BinaryBigEndian,
    };
    header.comments.push("written by find".into());
    for (name, v) in &mesh.keypoints {
        check_keypoint_name(name)?;
        header.comments.push(format!("{KEYPOINT_COMMENT} {v} {name}"));
    }
    if let Some(name) = texture {
        if name.contains(['\n', '\r']) {
            return Err(Error::invalid_argument(format!("the texture name {name:?} holds a line break")));
        }
        header.comments.push(format!("TextureFile {name}"));
    }
    // UVs without their image would hide the colours in viewers (module doc).
    let uvs = mesh.uvs.as_ref().filter(|_| texture.is_some() || mesh.colors.is_none());
    let vertex_uv = uvs.and_then(|uv| per_vertex_uvs(mesh, uv));
    let corner_uv = uvs.is_some() && vertex_uv.is_none();
    let mut vertex = ElementDef::new("vertex".into());
    vertex.count = mesh.positions.len();
    let mut names: Vec<&str> = vec!["x", "y", "z"];
    if mesh.normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    for n in &names {
        vertex.properties.add(PropertyDef::new(n.to_string(), float()));
    }
    if mesh.colors.is_some() {
        for n in ["red", "green", "blue"] {
            vertex.properties.add(PropertyDef::new(n.into(), PropertyType::Scalar(ScalarType::UChar)));
        }
    }
    if vertex_uv.is_some() {
        vertex.properties.add(PropertyDef::new("s".into(), float()));
        vertex.properties.add(PropertyDef::new("t".into(), float()));
    }
    let mut seen = std::collections::HashSet::new();
    for (name, a) in &mesh.vertex_attributes {
        for c in attribute_columns(name, a, VERTEX_RESERVED, "vertex")? {
            if !seen.insert(c.clone()) {
                return Err(Error::invalid_argument(format!(
                    "two vertex attributes are both written as '{c}'"
                )));
            }
            vertex.properties.add(PropertyDef::new(c, PropertyType::Scalar(scalar_of(&a.values))));
        }
    }
    header.elements.add(vertex);
    let mut face = ElementDef::new("face".into());
    face.count = mesh.faces.len();
    face.properties.add(PropertyDef::new(
        "vertex_indices".into(),
        PropertyType::List(ScalarType::UChar, ScalarType::Int),
    ));
    if corner_uv {
        face.properties.add(PropertyDef::new(
            "texcoord".into(),
            PropertyType::List(ScalarType::UChar, ScalarType::Float),
        ));
    }
    seen.clear();
    for (name, a) in &mesh.face_attributes {
        for c in attribute_columns(name, a, FACE_RESERVED, "face")? {
            if !seen.insert(c.clone()) {
                return Err(Error::invalid_argument(format!(
                    "two face attributes are both written as '{c}'"
                )));
            }
            face.properties.add(PropertyDef::new(c, PropertyType::Scalar(scalar_of(&a.values))));
        }
    }
    header.elements.add(face);
    let mut head = Vec::new();
    ply_rs_bw::writer::Writer::<DefaultElement>::new()
        .write_header(&mut head, &header)
        .map_err(|e| Error::new(crate::error::ErrorKind::Io, format!("cannot write the PLY header: {e}")))?;
    writer.write_all(&head)?;
    let cap = 1 << 20;
    match encoding {
        PlyEncoding::Ascii => payload(
            writer,
            mesh,
            &vertex_uv,
            corner_uv,
            &mut AsciiSink {
                out: Vec::with_capacity(cap),
                first: true,
                f: zmij::Buffer::new(),
                i: itoa::Buffer::new(),
            },
        ),
        PlyEncoding::BinaryLittleEndian => {
            payload(writer, mesh, &vertex_uv, corner_uv, &mut BinSink::<false>(Vec::with_capacity(cap)))
        }
        PlyEncoding::BinaryBigEndian => {
            payload(writer, mesh, &vertex_uv, corner_uv, &mut BinSink::<true>(Vec::with_capacity(cap)))
        }
    }
}

fn write_attr<S: Sink>(s: &mut S, a: &Attribute, e: usize) {
    let d = a.dim;
    match &a.values {
        AttributeValues::F32(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.f32(x)),
        AttributeValues::I32(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.i32(x)),
        AttributeValues::U8(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.u8(x)),
    }
}

fn payload<S: Sink>(
    w: &mut dyn Write,
    mesh: &Mesh,
    vertex_uv: &Option<Vec<Vec2>>,
    corner_uv: bool,
    s: &mut S,
) -> Result<()> {
    const FLUSH: usize = (1 << 20) - 1024;
    let v_attrs: Vec<&Attribute> = mesh.vertex_attributes.values().collect();
    let f_attrs: Vec<&Attribute> = mesh.face_attributes.values().collect();
    let to_byte = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    for (i, p) in mesh.positions.iter().enumerate() {
        s.f32(p.x);
        s.f32(p.y);
        s.f32(p.z);
        if let Some(n) = &mesh.normals {
            let n = n[i];
            s.f32(n.x);
            s.f32(n.y);
            s.f32(n.z);
        }
        if let Some(c) = &mesh.colors {
            let c = c[i];
            s.u8(to_byte(c.x));
            s.u8(to_byte(c.y));
            s.u8(to_byte(c.z));
        }
        if let Some(uv) = vertex_uv {
            s.f32(uv[i].x);
            s.f32(uv[i].y);
        }
        for a in &v_attrs {
            write_attr(s, a, i);
        }
        s.end();
        if s.buf().len() > FLUSH {
            w.write_all(s.buf())?;
            s.buf().clear();
        }
    }
    for (f, t) in mesh.faces.iter().enumerate() {
        s.u8(3);
        s.i32(t[0] as i32);
        s.i32(t[1] as i32);
        s.i32(t[2] as i32);
        if corner_uv {
            let uv = mesh.uvs.as_ref().unwrap();
            s.u8(6);
            for &k in &uv.faces[f] {
                let c = uv.coords[k as usize];
                s.f32(c.x);
                s.f32(c.y);
            }
        }
        for a in &f_attrs {
            write_attr(s, a, f);
        }
        s.end();
        if s.buf().len() > FLUSH {
            w.write_all(s.buf())?;
            s.buf().clear();
        }
    }
    w.write_all(s.buf())?;
    Ok(())
}
