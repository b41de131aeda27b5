//! FIND's `keypoints.csv`: named vertex indices, one row per model.
//!
//! The layout is a header `model,<name>,<name>,…` (the first cell, `model` or `Model`, is
//! matched case-insensitively) and one row per model, `<model>,<vertex>,<vertex>,…`, with
//! 0-based vertex indices. Row `FIND` indexes the FIND template.

use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Puts the keypoints of row `model` of the CSV file `csv` on `mesh` (replacing any it has),
/// after checking that every one names a vertex of it: the one way a tool attaches FIND's
/// `keypoints.csv` to a mesh on the template's vertices. `what` names the mesh in the error.
pub fn attach_csv(mesh: &mut crate::mesh::Mesh, csv: &Path, model: &str, what: &str) -> Result<()> {
    let k = read_keypoints_csv(csv, model)?;
    if let Some((name, &i)) = k.iter().find(|(_, &i)| i as usize >= mesh.vertex_count()) {
        return Err(Error::invalid_data(format!(
            "keypoint '{name}' is vertex {i}, but {what} has {} vertices",
            mesh.vertex_count()
        ))
        .with_path(csv)
        .with_fix("give the keypoints of the template this mesh is on"));
    }
    mesh.keypoints = k;
    Ok(())
}

/// FIND's layout: the `keypoints.csv` in the folder of `template` (FIND's
/// `find-template/keypoints.csv` beside its `template.obj`), when there is one.
pub fn beside(template: &Path) -> Option<std::path::PathBuf> {
    let dir = template.parent().map(|d| if d.as_os_str().is_empty() { Path::new(".") } else { d })?;
    let csv = dir.join("keypoints.csv");
    csv.is_file().then_some(csv)
}

/// Reads the keypoints of row `model` from a keypoints CSV file.
pub fn read_keypoints_csv(path: &Path, model: &str) -> Result<BTreeMap<String, u32>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
    parse_keypoints_csv(&text, model).map_err(|e| e.with_path(path))
}

/// The model names (first column) of a keypoints CSV text.
pub fn keypoint_models(text: &str) -> Vec<String> {
    text.lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// Parses keypoints CSV text and returns row `model` as name → vertex index.
pub fn parse_keypoints_csv(text: &str, model: &str) -> Result<BTreeMap<String, u32>> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines.next().ok_or_else(|| Error::parse("the keypoints file is empty"))?;
    let names: Vec<&str> = head.split(',').map(str::trim).collect();
    if names.len() < 2 || !names[0].eq_ignore_ascii_case("model") {
        return Err(Error::parse(format!(
            "expected a header 'model,<keypoint names…>', found '{}'",
            head.chars().take(60).collect::<String>()
        ))
        .at("line 1"));
    }
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells[0] != model {
            continue;
        }
        let place = format!("line {}", i + 1);
        if cells.len() != names.len() {
            return Err(Error::parse(format!(
                "the row has {} cells but the header names {}",
                cells.len(),
                names.len()
            ))
            .at(place));
        }
        let mut out = BTreeMap::new();
        for (name, cell) in names[1..].iter().zip(&cells[1..]) {
            let v: u32 = cell.parse().map_err(|_| {
                Error::parse(format!("keypoint '{name}': expected a vertex index, found '{cell}'"))
                    .at(place.clone())
            })?;
            if name.is_empty() {
                return Err(Error::parse("a keypoint column has no name").at("line 1"));
            }
            out.insert(name.to_string(), v);
        }
        return Ok(out);
    }
    Err(Error::invalid_argument(format!("no row for model '{model}'"))
        .with_fix(format!("use one of: {}", keypoint_models(text).join(", "))))
}

/// Reads a keypoint positions CSV: a header `name,x,y,z` and one row per named point, in
/// metres (points that are not vertices, e.g. annotated on a scan or from a detector).
pub fn read_keypoint_positions(path: &Path) -> Result<BTreeMap<String, glam::Vec3>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
    parse_keypoint_positions(&text).map_err(|e| e.with_path(path))
}

/// Whether keypoints CSV text is a positions file (`name,x,y,z` header) rather than FIND's
/// vertex-index layout (`model,<names…>`).
pub fn is_positions_csv(text: &str) -> bool {
    let head = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    let cells: Vec<String> = head.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    cells == ["name", "x", "y", "z"]
}

/// Parses keypoint positions CSV text (see [`read_keypoint_positions`]).
pub fn parse_keypoint_positions(text: &str) -> Result<BTreeMap<String, glam::Vec3>> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, head)) = lines.next() else {
        return Err(Error::parse("the keypoints file is empty")
            .with_fix("write a header 'name,x,y,z' and one row per point"));
    };
    if !is_positions_csv(head) {
        return Err(Error::parse(format!(
            "expected a header 'name,x,y,z', found '{}'",
            head.chars().take(60).collect::<String>()
        ))
        .at("line 1"));
    }
    let mut out = BTreeMap::new();
    for (i, line) in lines {
        let place = format!("line {}", i + 1);
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != 4 {
            return Err(
                Error::parse(format!("expected 4 cells (name,x,y,z), found {}", cells.len())).at(place)
            );
        }
        if cells[0].is_empty() {
            return Err(Error::parse("a keypoint has no name").at(place));
        }
        let mut xyz = [0f32; 3];
        for (k, c) in cells[1..].iter().enumerate() {
            xyz[k] = c.parse::<f32>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                Error::parse(format!("keypoint '{}': expected a finite coordinate, found '{c}'", cells[0]))
                    .at(place.clone())
            })?;
        }
        if out.insert(cells[0].to_string(), glam::Vec3::from(xyz)).is_some() {
            return Err(Error::parse(format!("keypoint '{}' is listed twice", cells[0])).at(place));
        }
    }
    if out.is_empty() {
        return Err(
            Error::parse("the keypoints file lists no points").with_fix("add rows 'name,x,y,z' in metres")
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CSV: &str = "model,big toe,heel\nFIND,2504,12309\nother,1,2\n";

    #[test]
    fn selects_the_row_by_model() {
        let k = parse_keypoints_csv(CSV, "FIND").unwrap();
        assert_eq!(k.len(), 2);
        assert_eq!(k["big toe"], 2504);
        assert_eq!(k["heel"], 12309);
        assert_eq!(parse_keypoints_csv(CSV, "other").unwrap()["heel"], 2);
        assert_eq!(keypoint_models(CSV), vec!["FIND", "other"]);
    }

    #[test]
    fn bad_files_are_errors_naming_the_line() {
        let e = parse_keypoints_csv(CSV, "nobody").unwrap_err();
        assert!(e.to_string().contains("use one of: FIND, other"), "{e}");
        let e = parse_keypoints_csv("model,a,b\nFIND,1,x\n", "FIND").unwrap_err();
        assert_eq!(e.place(), Some("line 2"));
        assert!(e.message().contains("found 'x'"), "{e}");
        let e = parse_keypoints_csv("model,a,b\nFIND,1\n", "FIND").unwrap_err();
        assert!(e.message().contains("2 cells"), "{e}");
        assert!(parse_keypoints_csv("x,y\n", "FIND").is_err());
        assert!(parse_keypoints_csv("", "FIND").is_err());
        assert!(parse_keypoints_csv("model,a\nFIND,-1\n", "FIND").is_err());
    }
    #[test]
    fn positions_files_parse_and_refuse() {
        let t = "name,x,y,z\nbig toe,0.2,0.01,-0.5\nheel, 0, 0, 0\n";
        assert!(is_positions_csv(t) && !is_positions_csv(CSV));
        let p = parse_keypoint_positions(t).unwrap();
        assert_eq!(p["big toe"], glam::Vec3::new(0.2, 0.01, -0.5));
        assert_eq!(p.len(), 2);
        for (bad, what) in [
            ("name,x,y,z\nheel,0,0\n", "4 cells"),
            ("name,x,y,z\nheel,0,nan,0\n", "finite"),
            ("name,x,y,z\nheel,0,0,0\nheel,1,1,1\n", "twice"),
            ("name,x,y,z\n", "no points"),
            ("model,a\nFIND,1\n", "name,x,y,z"),
        ] {
            let e = parse_keypoint_positions(bad).unwrap_err().to_string();
            assert!(e.contains(what), "{bad:?}: {e}");
        }
    }
}
