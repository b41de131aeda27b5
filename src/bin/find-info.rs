//! `find-info`: what a mesh holds, and how far it is from a reference.

mod common;

use anyhow::Result;
use clap::Parser;
use find::geometry::{hausdorff, HausdorffOptions};
use find::mesh::{Mesh, Topology};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-info";

/// Print a table (or JSON lines) describing meshes: counts, area, volume, topology, the
/// attributes they carry, and with --reference the two-sided surface distance to it.
/// The topology (watertight, components, boundary loops) is of the surface with vertices
/// at one position joined, as trimesh merges them on loading: a triangle soup is one
/// closed foot, not thousands of pieces; `coincident(N)` says how many were joined.
///
/// Examples:
///   find-info template.obj
///   find-info --reference full.ply low-*.ply
///   find-info --json scan.ply | jq .watertight
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Meshes to describe (.obj or .ply; `-` reads stdin with --format).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,

    /// Measure each input's distance to this mesh (vertex and face samples both ways,
    /// like MeshLab's Hausdorff filter), reported in millimetres.
    #[arg(short, long)]
    reference: Option<PathBuf>,

    /// Face samples per direction for --reference (in addition to every vertex); at most
    /// 10,000,000.
    #[arg(long, default_value_t = 100_000)]
    samples: usize,

    /// Seed of the face samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// One JSON object per mesh instead of a table.
    #[arg(long)]
    json: bool,

    #[command(flatten)]
    format: common::InputFormat,

    /// Units of the inputs' coordinates (areas and volumes are reported in metres): auto
    /// takes them as metres and says so on stderr when a mesh is larger than a foot can be;
    /// m, cm, mm read them as such.
    #[arg(long, value_enum, value_name = "UNITS", default_value_t = common::UnitsName::Auto)]
    units: common::UnitsName,
}

#[derive(Debug, Serialize)]
struct Info {
    file: String,
    vertices: usize,
    faces: usize,
    area_m2: f64,
    volume_m3: f64,
    watertight: bool,
    manifold: bool,
    components: usize,
    boundary_loops: usize,
    euler_characteristic: i64,
    degenerate_faces: usize,
    /// Vertices the faces use at the position of an earlier one (a writer's split seams, a
    /// triangle soup's corners): the topology above is of the surface with them joined, as
    /// trimesh merges them on loading.
    coincident_vertices: usize,
    attributes: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    distance_mean_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    distance_max_mm: Option<f64>,
}

fn describe(file: String, mesh: &Mesh, reference: Option<(&Mesh, &HausdorffOptions)>) -> Result<Info> {
    let report = mesh.validate()?;
    // Topology of the surface as it is, with corners at one position joined (a soup's
    // 5,000 faces are one closed foot, not 5,000 components).
    let welded = find::mesh::welded_topology(mesh);
    let t = Topology::of(&welded);
    // The vertices the faces use, less those the welded faces use: the ones joined.
    let mut used = vec![false; mesh.vertex_count()];
    mesh.faces.iter().flatten().for_each(|&v| used[v as usize] = true);
    let coincident = used.iter().filter(|&&u| u).count() - t.referenced_vertices;
    let mut attributes = Vec::new();
    if mesh.colors.is_some() {
        attributes.push("colors".to_string());
    }
    if mesh.normals.is_some() {
        attributes.push("normals".to_string());
    }
    if mesh.uvs.is_some() {
        attributes.push("uvs".to_string());
    }
    if mesh.texture.is_some() {
        attributes.push("texture".to_string());
    }
    if !mesh.keypoints.is_empty() {
        attributes.push(format!("keypoints({})", mesh.keypoints.len()));
    }
    attributes.extend(mesh.vertex_attributes.keys().map(|k| format!("v:{k}")));
    attributes.extend(mesh.face_attributes.keys().map(|k| format!("f:{k}")));
    let (mean, max) = match reference {
        Some((r, opts)) => {
            let h = hausdorff(mesh, r, opts);
            (Some(h.mean() * 1e3), Some(h.max() * 1e3))
        }
        None => (None, None),
    };
    Ok(Info {
        file,
        vertices: mesh.vertex_count(),
        faces: mesh.face_count(),
        area_m2: mesh.area(),
        volume_m3: mesh.volume(),
        watertight: t.is_watertight(),
        manifold: t.is_manifold(),
        components: t.component_count,
        boundary_loops: t.boundary_loops.len(),
        euler_characteristic: t.euler_characteristic(&welded),
        degenerate_faces: report.degenerate_faces(),
        coincident_vertices: coincident,
        attributes,
        distance_mean_mm: mean,
        distance_max_mm: max,
    })
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    common::counts::check(&[("--samples", Some(args.samples), common::counts::MAX_SAMPLES)])?;
    let reference = match &args.reference {
        Some(p) => Some(common::read_mesh(p, None)?),
        None => None,
    };
    let opts = HausdorffOptions { sample_vertices: true, face_samples: args.samples, seed: args.seed };
    let mut rows = Vec::new();
    let units = common::UnitsArg { units: args.units, foot_length: None }.get();
    // A batch describes every mesh it can and names each file it cannot (like find-measure).
    let mut failed = 0;
    for input in &args.inputs {
        let row = (|| -> Result<Info> {
            let mut mesh = common::read_mesh(input, args.format.get())?;
            // find-info describes any mesh: a large one is a note, not a refusal.
            if units == find::units::Units::Auto {
                let e = find::units::extent(&mesh);
                if let Some(u) = find::units::guess(e) {
                    eprintln!(
                        "{TOOL}: note: {}: {e:.1} units across, taken as metres; if it is in {}, pass --units {}",
                        input.display(),
                        if u == find::units::Units::Mm { "millimetres" } else { "centimetres" },
                        u.name()
                    );
                }
            } else {
                find::units::to_metres(&mut mesh, units).map_err(|e| e.with_path(input))?;
            }
            describe(input.display().to_string(), &mesh, reference.as_ref().map(|r| (r, &opts)))
        })();
        match row {
            Ok(r) => rows.push(r),
            Err(e) if args.inputs.len() > 1 => {
                eprintln!("{TOOL}: {}", common::one_line(&e));
                failed += 1;
            }
            Err(e) => return Err(e),
        }
    }
    let mut out = common::stdout();
    use std::io::Write;
    if args.json {
        for r in &rows {
            serde_json::to_writer(&mut out, r)?;
            writeln!(out)?;
        }
    } else {
        let wide = rows.iter().map(|r| r.file.len()).max().unwrap_or(4).max(4);
        write!(
            out,
            "{:<wide$} {:>9} {:>9} {:>10} {:>10} {:>5} {:>4} {:>5}",
            "file", "vertices", "faces", "area cm²", "vol cm³", "tight", "comp", "loops"
        )?;
        if reference.is_some() {
            write!(out, " {:>10} {:>10}", "mean mm", "max mm")?;
        }
        writeln!(out, "  attributes")?;
        for r in &rows {
            write!(
                out,
                "{:<wide$} {:>9} {:>9} {:>10.2} {:>10.2} {:>5} {:>4} {:>5}",
                r.file,
                r.vertices,
                r.faces,
                r.area_m2 * 1e4,
                r.volume_m3 * 1e6,
                if r.watertight { "yes" } else { "no" },
                r.components,
                r.boundary_loops
            )?;
            if let (Some(m), Some(x)) = (r.distance_mean_mm, r.distance_max_mm) {
                write!(out, " {m:>10.4} {x:>10.4}")?;
            }
            let mut attributes = r.attributes.clone();
            if r.coincident_vertices > 0 {
                // The topology columns are of the welded surface: say how much was joined.
                attributes.push(format!("coincident({})", r.coincident_vertices));
            }
            writeln!(out, "  {}", attributes.join(" "))?;
        }
    }
    out.flush()?;
    if failed > 0 {
        common::note(TOOL, false, format!("{failed} of {} files could not be described", args.inputs.len()));
        return Ok(ExitCode::from(common::EXIT_BAD_INPUT));
    }
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);
