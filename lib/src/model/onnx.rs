//! Imports the official FIND demo network (`model.onnx`, OllieBoyne/FIND) into our model
//! without Python: [`import_onnx`] gives [`ModelConfig::official`]-shaped config and the
//! weights under our names; [`import_onnx_to_dir`] writes `config.json` and
//! `weights.safetensors` (what `scripts/onnx_to_safetensors.py` writes, value for value).
//!
//! The graph is checked, not assumed (the same checks as the Python converter, plus the
//! Gemm attributes): the interface `points, shapevec, texvec, posevec → disp, col`; one
//! MatMul of the reshaped points by a constant 3×M matrix B, times a scalar 2π, then
//! `Concat[x, sin, cos]`; the heads' concatenations `[g, shapevec]`, `[·, posevec]`,
//! `[g, texvec]`; ReLU activations and two output tanh; the scalar constants {2π, 0.1, 1, ½};
//! every Gemm computing x·Wᵀ + b (transB = 1, α = β = 1); layers `base.{j}`, `mlp_disp.{j}`,
//! `mlp_col.{j}` mapped in order onto `trunk.{i}`, `displacement.{i}`, `colour.{i}`; and
//! finally the sizes, by building the network from the result.
//!
//! The protobuf reader is hand-written (about 150 lines): it decodes only the five messages
//! needed (ModelProto → GraphProto → NodeProto/AttributeProto, TensorProto initializers and
//! Constant values, ValueInfoProto shapes). A protobuf crate would need `protoc` or
//! generated code for onnx.proto, and candle-onnx brings a whole graph evaluator for a
//! fixed graph we only read once.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;

use super::config::{Activation, Encoding, ModelConfig};
use super::network::Network;
use crate::error::{Error, Result};

/// A protobuf decoding error: what was expected and the byte offset.
struct Malformed(String);

type Pb<T> = std::result::Result<T, Malformed>;

/// A protobuf message being read: its bytes and the offset of its start in the file.
#[derive(Clone, Copy)]
struct Msg<'a> {
    buf: &'a [u8],
    base: usize,
}

/// One field of a message.
enum Value<'a> {
    Varint(u64),
    Fixed64,
    Bytes(Msg<'a>),
    Fixed32(u32),
}

impl<'a> Msg<'a> {
    fn fields(self) -> Pb<Vec<(u32, Value<'a>)>> {
        let mut out = Vec::new();
        let mut pos = 0;
        let bad = |pos: usize, what: &str| Malformed(format!("{what} at byte {}", self.base + pos));
        let varint = |pos: &mut usize| -> Pb<u64> {
            let mut v = 0u64;
            for shift in (0..64).step_by(7) {
                let Some(&b) = self.buf.get(*pos) else { return Err(bad(*pos, "truncated varint")) };
                *pos += 1;
                v |= u64::from(b & 0x7f) << shift;
                if b & 0x80 == 0 {
                    return Ok(v);
                }
            }
            Err(bad(*pos, "varint longer than 10 bytes"))
        };
        while pos < self.buf.len() {
            let key = varint(&mut pos)?;
            let (field, wire) = ((key >> 3) as u32, key & 7);
            if field == 0 {
                return Err(bad(pos, "field number 0"));
            }
            let take = |n: usize, pos: &mut usize| -> Pb<&'a [u8]> {
                let end = pos.checked_add(n).filter(|&e| e <= self.buf.len());
                let Some(end) = end else {
                    let left = self.buf.len() - *pos;
                    return Err(bad(
                        *pos,
                        &format!("truncated field {field} ({n} bytes declared, {left} left)"),
                    ));
                };
                let s = &self.buf[*pos..end];
                *pos = end;
                Ok(s)
            };
            let value = match wire {
                0 => Value::Varint(varint(&mut pos)?),
                1 => {
                    take(8, &mut pos)?;
                    Value::Fixed64
                }
                2 => {
                    let n = varint(&mut pos)?;
                    let start = pos;
                    let n = usize::try_from(n).map_err(|_| bad(pos, "length too large"))?;
                    Value::Bytes(Msg { buf: take(n, &mut pos)?, base: self.base + start })
                }
                5 => Value::Fixed32(u32::from_le_bytes(take(4, &mut pos)?.try_into().expect("4 bytes"))),
                w => return Err(bad(pos, &format!("unsupported wire type {w}"))),
            };
            out.push((field, value));
        }
        Ok(out)
    }

    fn string(self) -> Pb<String> {
        String::from_utf8(self.buf.to_vec())
            .map_err(|_| Malformed(format!("invalid UTF-8 string at byte {}", self.base)))
    }
}

/// Repeated integers, packed or not.
fn push_ints(v: &Value, out: &mut Vec<i64>) -> Pb<()> {
    match v {
        Value::Varint(x) => out.push(*x as i64),
        Value::Bytes(m) => {
            let mut pos = 0;
            while pos < m.buf.len() {
                let mut x = 0u64;
                let mut done = false;
                for shift in (0..64).step_by(7) {
                    let Some(&b) = m.buf.get(pos) else { break };
                    pos += 1;
                    x |= u64::from(b & 0x7f) << shift;
                    if b & 0x80 == 0 {
                        done = true;
                        break;
                    }
                }
                if !done {
                    return Err(Malformed(format!("truncated packed integers at byte {}", m.base + pos)));
                }
                out.push(x as i64);
            }
        }
        _ => return Err(Malformed("integers with the wrong wire type".into())),
    }
    Ok(())
}

/// A TensorProto (float data only is decoded as values).
#[derive(Default)]
struct TensorP {
    name: String,
    dims: Vec<i64>,
    data_type: i64,
    raw: Vec<u8>,
    floats: Vec<f32>,
    ints: Vec<i64>,
    external: bool,
}

impl TensorP {
    fn parse(m: Msg) -> Pb<Self> {
        let mut t = TensorP::default();
        for (f, v) in m.fields()? {
            match (f, v) {
                (1, v) => push_ints(&v, &mut t.dims)?,
                (2, Value::Varint(x)) => t.data_type = x as i64,
                (4, Value::Fixed32(x)) => t.floats.push(f32::from_bits(x)),
                (4, Value::Bytes(b)) => {
                    if !b.buf.len().is_multiple_of(4) {
                        return Err(Malformed(format!("float_data of {} bytes", b.buf.len())));
                    }
                    t.floats.extend(b.buf.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())));
                }
                (7, v) => push_ints(&v, &mut t.ints)?,
                (8, Value::Bytes(b)) => t.name = b.string()?,
                (9, Value::Bytes(b)) => t.raw = b.buf.to_vec(),
                (13, _) => t.external = true,
                _ => {}
            }
        }
        Ok(t)
    }

    /// The values as f32 with the shape, if the tensor is FLOAT (data_type 1).
    fn to_f32(&self, what: &str) -> std::result::Result<(Vec<f32>, Vec<usize>), String> {
        if self.external {
            return Err(format!("{what} keeps its data in an external file, which is not supported"));
        }
        if self.data_type != 1 {
            return Err(format!("{what} has data type {}, expected 1 (float32)", self.data_type));
        }
        let shape: Vec<usize> = self.dims.iter().map(|&d| d.max(0) as usize).collect();
        let n: usize = shape.iter().product();
        let values: Vec<f32> = if !self.raw.is_empty() {
            if !self.raw.len().is_multiple_of(4) {
                return Err(format!("{what}: raw data of {} bytes is not float32", self.raw.len()));
            }
            self.raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
        } else {
            self.floats.clone()
        };
        if values.len() != n {
            return Err(format!("{what} has {} values for shape {shape:?}", values.len()));
        }
        Ok((values, shape))
    }
}

struct Node {
    op: String,
    inputs: Vec<String>,
    outputs: Vec<String>,
    ints: HashMap<String, i64>,
    floats: HashMap<String, f32>,
    tensor: Option<TensorP>,
}

impl Node {
    fn parse(m: Msg) -> Pb<Self> {
        let mut n = Node {
            op: String::new(),
            inputs: vec![],
            outputs: vec![],
            ints: HashMap::new(),
            floats: HashMap::new(),
            tensor: None,
        };
        for (f, v) in m.fields()? {
            match (f, v) {
                (1, Value::Bytes(b)) => n.inputs.push(b.string()?),
                (2, Value::Bytes(b)) => n.outputs.push(b.string()?),
                (4, Value::Bytes(b)) => n.op = b.string()?,
                (5, Value::Bytes(a)) => {
                    let (mut name, mut i, mut fl, mut t) = (String::new(), None, None, None);
                    for (f, v) in a.fields()? {
                        match (f, v) {
                            (1, Value::Bytes(b)) => name = b.string()?,
                            (2, Value::Fixed32(x)) => fl = Some(f32::from_bits(x)),
                            (3, Value::Varint(x)) => i = Some(x as i64),
                            (5, Value::Bytes(b)) => t = Some(TensorP::parse(b)?),
                            _ => {}
                        }
                    }
                    if let Some(i) = i {
                        n.ints.insert(name.clone(), i);
                    }
                    if let Some(f) = fl {
                        n.floats.insert(name.clone(), f);
                    }
                    if name == "value" {
                        n.tensor = t;
                    }
                }
                _ => {}
            }
        }
        Ok(n)
    }
}

/// A graph input or output: name and static shape.
struct ValueInfo {
    name: String,
    dims: Vec<i64>,
}

fn value_info(m: Msg) -> Pb<ValueInfo> {
    let mut vi = ValueInfo { name: String::new(), dims: vec![] };
    for (f, v) in m.fields()? {
        match (f, v) {
            (1, Value::Bytes(b)) => vi.name = b.string()?,
            (2, Value::Bytes(ty)) => {
                // TypeProto.tensor_type (1) → shape (2) → dim (1) → dim_value (1).
                for (f, v) in ty.fields()? {
                    let (1, Value::Bytes(tt)) = (f, v) else { continue };
                    for (f, v) in tt.fields()? {
                        let (2, Value::Bytes(shape)) = (f, v) else { continue };
                        for (f, v) in shape.fields()? {
                            let (1, Value::Bytes(dim)) = (f, v) else { continue };
                            let mut value = -1;
                            for (f, v) in dim.fields()? {
                                if let (1, Value::Varint(x)) = (f, v) {
                                    value = x as i64;
                                }
                            }
                            vi.dims.push(value);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(vi)
}

struct Graph {
    nodes: Vec<Node>,
    initializers: Vec<TensorP>,
    inputs: Vec<ValueInfo>,
    outputs: Vec<ValueInfo>,
}

fn parse_model(bytes: &[u8]) -> Pb<Option<Graph>> {
    let model = Msg { buf: bytes, base: 0 };
    let mut graph = None;
    for (f, v) in model.fields()? {
        if let (7, Value::Bytes(g)) = (f, v) {
            let mut gr = Graph { nodes: vec![], initializers: vec![], inputs: vec![], outputs: vec![] };
            for (f, v) in g.fields()? {
                match (f, v) {
                    (1, Value::Bytes(n)) => gr.nodes.push(Node::parse(n)?),
                    (5, Value::Bytes(t)) => gr.initializers.push(TensorP::parse(t)?),
                    (11, Value::Bytes(i)) => gr.inputs.push(value_info(i)?),
                    (12, Value::Bytes(o)) => gr.outputs.push(value_info(o)?),
                    _ => {}
                }
            }
            graph = Some(gr);
        }
    }
    Ok(graph)
}

/// Reads the official FIND demo network from `path`: its config (the official variant, with
/// the code lengths and depths read from the graph) and its weights under our names (f32,
/// on the CPU): `encoding.b`, `trunk.{i}.*`, `displacement.{i}.*`, `colour.{i}.*`.
pub fn import_onnx(path: &Path) -> Result<(ModelConfig, HashMap<String, Tensor>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(e).with_path(path))?;
    let fix =
        "give the FIND demo network's model.onnx (OllieBoyne/FIND); the file may be truncated or not ONNX";
    let graph = match parse_model(&bytes) {
        Ok(Some(g)) => g,
        Ok(None) => {
            return Err(Error::parse("not an ONNX model: it has no graph").with_path(path).with_fix(fix))
        }
        Err(Malformed(m)) => {
            return Err(Error::parse(format!("not a valid ONNX (protobuf) file: {m}"))
                .with_path(path)
                .with_fix(fix))
        }
    };
    convert(&graph).map_err(|m| {
        Error::invalid_data(format!("not the FIND demo network: {m}"))
            .with_path(path)
            .with_fix("only the official FIND demo graph is supported (docs/find-model.md)")
    })
}

fn convert(g: &Graph) -> std::result::Result<(ModelConfig, HashMap<String, Tensor>), String> {
    fn names(v: &[ValueInfo]) -> Vec<&str> {
        v.iter().map(|i| i.name.as_str()).collect()
    }
    let (inputs, outputs) = (names(&g.inputs), names(&g.outputs));
    if inputs != ["points", "shapevec", "texvec", "posevec"] || outputs != ["disp", "col"] {
        return Err(format!("unexpected graph interface: inputs {inputs:?}, outputs {outputs:?}"));
    }
    let mut consts: HashMap<&str, &TensorP> = HashMap::new();
    for n in g.nodes.iter().filter(|n| n.op == "Constant") {
        match (&n.tensor, n.outputs.first()) {
            (Some(t), Some(o)) => consts.insert(o.as_str(), t),
            _ => return Err("a Constant node without a tensor value".into()),
        };
    }
    let scalar = |name: &str| -> Option<f32> {
        let (v, _) = consts.get(name)?.to_f32(name).ok()?;
        (v.len() == 1).then(|| v[0])
    };
    let by_input = |op: &str, input: &str| -> Vec<&Node> {
        g.nodes.iter().filter(|n| n.op == op && n.inputs.first().map(String::as_str) == Some(input)).collect()
    };
    // The Fourier features: x·B, ·2π, sin and cos, Concat[x, sin, cos].
    let mm: Vec<&Node> = g.nodes.iter().filter(|n| n.op == "MatMul").collect();
    let [mm] = mm.as_slice() else { return Err("expected one MatMul (the Fourier features)".into()) };
    if mm.inputs.len() != 2 || mm.outputs.len() != 1 {
        return Err("the MatMul does not have two inputs and one output".into());
    }
    let b_name = mm.inputs[1].as_str();
    let b = consts.get(b_name).ok_or("the Fourier matrix B is not a Constant")?;
    let (b_values, b_shape) = b.to_f32("the Fourier matrix B")?;
    let muls = by_input("Mul", &mm.outputs[0]);
    let two_pi = match muls.as_slice() {
        [m] if m.inputs.len() == 2 => scalar(&m.inputs[1]),
        _ => None,
    };
    if b_shape.len() != 2
        || b_shape[0] != 3
        || two_pi.is_none_or(|v| (v as f64 - std::f64::consts::TAU).abs() > 1e-5)
    {
        return Err("the Fourier features are not x·B·2π with B of 3 rows".into());
    }
    let features = b_shape[1];
    let arg = &muls[0].outputs[0];
    let (sin, cos) = (by_input("Sin", arg), by_input("Cos", arg));
    let ([sin], [cos]) = (sin.as_slice(), cos.as_slice()) else {
        return Err("the Fourier features are not followed by one Sin and one Cos".into());
    };
    let enc_cat = by_input("Concat", &mm.inputs[0]);
    let include_input = match enc_cat.as_slice() {
        [c] if c.inputs[1..] == [sin.outputs[0].clone(), cos.outputs[0].clone()] => true,
        _ => return Err("the encoding is not Concat[x, sin(2π·xB), cos(2π·xB)]".into()),
    };
    // The heads' inputs: [g, shapevec], then posevec; [g, texvec].
    let cats: Vec<&[String]> = g
        .nodes
        .iter()
        .filter(|n| n.op == "Concat" && !std::ptr::eq(*n, enc_cat[0]))
        .map(|n| &n.inputs[1.min(n.inputs.len())..])
        .collect();
    if cats != [["shapevec".to_string()], ["posevec".to_string()], ["texvec".to_string()]] {
        return Err(format!("unexpected head concatenations {cats:?}"));
    }
    let count = |op: &str| g.nodes.iter().filter(|n| n.op == op).count();
    if count("Relu") == 0 || count("Tanh") != 2 {
        return Err("expected a ReLU network with two tanh outputs".into());
    }
    let mut out_consts: Vec<f64> =
        consts.keys().filter(|&&k| k != b_name).filter_map(|k| scalar(k)).map(f64::from).collect();
    out_consts.sort_by(f64::total_cmp);
    let want = [0.1, 0.5, 1.0, std::f64::consts::TAU];
    if out_consts.len() != want.len() || out_consts.iter().zip(want).any(|(a, b)| (a - b).abs() > 1e-5 * b) {
        return Err(format!("unexpected output scaling constants {out_consts:?}"));
    }
    for n in g.nodes.iter().filter(|n| n.op == "Gemm") {
        let int = |k: &str, d: i64| n.ints.get(k).copied().unwrap_or(d);
        let float = |k: &str| n.floats.get(k).copied().unwrap_or(1.0);
        if int("transA", 0) != 0 || int("transB", 0) != 1 || float("alpha") != 1.0 || float("beta") != 1.0 {
            return Err(format!("Gemm {:?} does not compute x·Wᵀ + b", n.outputs));
        }
    }
    // The layers, in order of their index in the official names.
    let init: HashMap<&str, &TensorP> = g.initializers.iter().map(|t| (t.name.as_str(), t)).collect();
    let mut tensors = HashMap::new();
    let dev = Device::Cpu;
    let tensor = |values: Vec<f32>, shape: Vec<usize>| {
        Tensor::from_vec(values, shape, &dev).map_err(|e| e.to_string())
    };
    tensors.insert("encoding.b".to_string(), tensor(b_values, b_shape)?);
    let mut depth = HashMap::new();
    for (ours, theirs) in [("trunk", "base"), ("displacement", "mlp_disp"), ("colour", "mlp_col")] {
        let mut idx: Vec<usize> = init
            .keys()
            .filter_map(|k| k.strip_prefix(theirs)?.strip_prefix('.')?.strip_suffix(".weight")?.parse().ok())
            .collect();
        idx.sort();
        if idx.is_empty() {
            return Err(format!("no {theirs}.*.weight initializers"));
        }
        for (i, j) in idx.iter().enumerate() {
            for part in ["weight", "bias"] {
                let name = format!("{theirs}.{j}.{part}");
                let t = init.get(name.as_str()).ok_or(format!("missing initializer {name}"))?;
                let (v, s) = t.to_f32(&name)?;
                // A layer's weight is [out, in], its bias [out]: anything else (a scalar
                // weight of a tampered file) is refused here, not found by an index later.
                let rank = if part == "weight" { 2 } else { 1 };
                if s.len() != rank || s.contains(&0) {
                    return Err(format!(
                        "initializer {name} has shape {s:?}, expected {rank} non-empty dimension(s)"
                    ));
                }
                if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!("initializer {name} holds {} at {k}: the weights are damaged", v[k]));
                }
                tensors.insert(format!("{ours}.{i}.{part}"), tensor(v, s)?);
            }
        }
        depth.insert(ours, idx.len());
    }
    if depth["displacement"] != depth["colour"] {
        return Err("the two heads differ in depth".into());
    }
    let code = |name: &str| -> std::result::Result<usize, String> {
        let vi = g.inputs.iter().find(|i| i.name == name).expect("checked above");
        match vi.dims.as_slice() {
            [_, c] if *c > 0 => Ok(*c as usize),
            d => Err(format!("input {name} has shape {d:?}, expected [N, code length]")),
        }
    };
    let width = tensors["trunk.0.weight"].dims()[0];
    let config = ModelConfig {
        encoding: Encoding::GaussianFourier { features, sigma: 10.0, include_input },
        activation: Activation::Relu,
        trunk_layers: depth["trunk"],
        width,
        head_layers: depth["displacement"] - 1,
        shape_code: code("shapevec")?,
        pose_code: code("posevec")?,
        texture_code: code("texvec")?,
        displacement_scale: 0.1,
    };
    // The sizes: the network must build from these tensors.
    Network::new(&config, VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev)).map_err(|e| {
        format!("the weights do not fit the architecture {}: {e}", config.to_json().replace('\n', ""))
    })?;
    Ok((config, tensors))
}

/// [`import_onnx`], then writes `out/config.json` and `out/weights.safetensors` (creating
/// `out`); returns the config.
pub fn import_onnx_to_dir(onnx: &Path, out: &Path) -> Result<ModelConfig> {
    let (config, tensors) = import_onnx(onnx)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(e).with_path(out))?;
    config.write(&out.join("config.json"))?;
    let weights = out.join("weights.safetensors");
    // Through the atomic write for its permissions: safetensors makes a 0600 file.
    crate::io::write_atomic(&weights, |tmp| {
        candle_core::safetensors::save(&tensors, tmp).map_err(|e| Error::from(e).with_path(tmp))
    })?;
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(bytes: &[u8]) -> (tempfile_dir::Dir, std::path::PathBuf) {
        let d = tempfile_dir::Dir::new();
        let p = d.0.join("model.onnx");
        std::fs::write(&p, bytes).unwrap();
        (d, p)
    }

    /// A throwaway folder under the system temp dir, removed on drop.
    mod tempfile_dir {
        pub struct Dir(pub std::path::PathBuf);
        impl Dir {
            pub fn new() -> Self {
                use std::sync::atomic::{AtomicUsize, Ordering};
                static N: AtomicUsize = AtomicUsize::new(0);
                let p = std::env::temp_dir().join(format!(
                    "find-onnx-test-{}-{}",
                    std::process::id(),
                    N.fetch_add(1, Ordering::Relaxed)
                ));
                std::fs::create_dir_all(&p).unwrap();
                Dir(p)
            }
        }
        impl Drop for Dir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    #[test]
    fn garbage_truncated_and_foreign_files_give_clear_errors() {
        // Not protobuf: wire type 7.
        let (_d, p) = write(b"\x0f\x01\x02hello");
        let e = import_onnx(&p).unwrap_err().to_string();
        assert!(
            e.contains("not a valid ONNX") && e.contains("wire type 7") && e.contains("model.onnx"),
            "{e}"
        );
        // A length-delimited field running past the end (a truncated file).
        let (_d, p) = write(b"\x3a\xff\x01\x0a\x02");
        let e = import_onnx(&p).unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        // Valid protobuf, no graph (an empty file is an empty message).
        let (_d, p) = write(b"");
        assert!(import_onnx(&p).unwrap_err().to_string().contains("no graph"));
        // A graph with another interface: input "x".
        let input = [b"\x0a\x01x".as_slice()].concat();
        let graph = [&[0x5a, input.len() as u8][..], &input].concat();
        let model = [&[0x3a, graph.len() as u8][..], &graph].concat();
        let (_d, p) = write(&model);
        let e = import_onnx(&p).unwrap_err().to_string();
        assert!(e.contains("not the FIND demo network") && e.contains("interface"), "{e}");
        // A missing file.
        assert!(import_onnx(Path::new("/nonexistent/model.onnx")).is_err());
    }

    #[test]
    fn packed_and_unpacked_integers_and_floats_decode_alike() {
        // TensorProto: dims 2, 3 unpacked; data_type 1; float_data packed (6 floats); name "t".
        let floats: Vec<u8> = (0..6).flat_map(|i| (i as f32 * 0.5).to_le_bytes()).collect();
        let mut t = vec![0x08, 2, 0x08, 3, 0x10, 1, 0x22, floats.len() as u8];
        t.extend(&floats);
        t.extend([0x42, 1, b't']);
        let tp = TensorP::parse(Msg { buf: &t, base: 0 }).ok().unwrap();
        let (v, s) = tp.to_f32("t").unwrap();
        assert_eq!((tp.name.as_str(), s), ("t", vec![2, 3]));
        assert_eq!(v, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
        // The same with packed dims and raw_data.
        let mut t2 = vec![0x0a, 2, 2, 3, 0x10, 1, 0x4a, floats.len() as u8];
        t2.extend(&floats);
        let tp2 = TensorP::parse(Msg { buf: &t2, base: 0 }).ok().unwrap();
        assert_eq!(tp2.to_f32("t").unwrap(), (v, vec![2, 3]));
        // Too few values for the shape.
        let mut t3 = vec![0x08, 7, 0x10, 1, 0x22, floats.len() as u8];
        t3.extend(&floats);
        let err = TensorP::parse(Msg { buf: &t3, base: 0 }).ok().unwrap().to_f32("t").unwrap_err();
        assert!(err.contains("6 values for shape [7]"), "{err}");
    }
}
