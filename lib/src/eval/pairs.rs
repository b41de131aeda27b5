//! A pairs file: many predictions and their truths in one evaluation run.
//!
//! CSV with a header naming the columns (any order): `pred` and `truth` (required), `name`,
//! `keypoints_pred` and `keypoints_truth` (optional; empty cells for none). Relative paths
//! are read from the pairs file's folder. Every named file must exist: a missing one is an
//! error naming the row and the file before anything is measured.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// One row of a pairs file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pair {
    /// The row's `name`, or the prediction's path as written.
    pub name: String,
    /// The predicted mesh.
    pub pred: PathBuf,
    /// The true mesh.
    pub truth: PathBuf,
    /// Keypoints of the prediction (a file [`super::keypoints::read_keypoints_file`] reads).
    pub keypoints_pred: Option<PathBuf>,
    /// Keypoints of the truth.
    pub keypoints_truth: Option<PathBuf>,
}

/// Reads and checks a pairs file (see the module docs).
pub fn read_pairs(path: &Path) -> Result<Vec<Pair>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
    parse_pairs(&text, path.parent().unwrap_or(Path::new(""))).map_err(|e| e.with_path(path))
}

/// Parses pairs CSV text, resolving relative paths against `base`.
pub fn parse_pairs(text: &str, base: &Path) -> Result<Vec<Pair>> {
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
    let headers = reader.headers().map_err(|e| Error::parse(format!("not CSV: {e}")).at("line 1"))?.clone();
    let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
    let known = ["pred", "truth", "name", "keypoints_pred", "keypoints_truth"];
    if let Some(h) = headers.iter().find(|h| !known.iter().any(|k| h.eq_ignore_ascii_case(k))) {
        return Err(Error::parse(format!("unknown column '{h}'"))
            .at("line 1")
            .with_fix(format!("the columns are: {}", known.join(", "))));
    }
    let (Some(pred), Some(truth)) = (col("pred"), col("truth")) else {
        return Err(Error::parse("the header must name the columns 'pred' and 'truth'")
            .at("line 1")
            .with_fix("write a header such as 'name,pred,truth'"));
    };
    let (name, kp, kt) = (col("name"), col("keypoints_pred"), col("keypoints_truth"));
    let mut out = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let place = format!("line {}", i + 2);
        let record = record.map_err(|e| Error::parse(format!("not CSV: {e}")).at(place.clone()))?;
        let cell = |c: Option<usize>| c.and_then(|c| record.get(c)).filter(|s| !s.is_empty());
        let file = |c: Option<usize>, what: &str, required: bool| -> Result<Option<PathBuf>> {
            match cell(c) {
                None if required => {
                    Err(Error::parse(format!("the '{what}' cell is empty")).at(place.clone()))
                }
                None => Ok(None),
                Some(s) => {
                    let p = base.join(s);
                    if !p.is_file() {
                        return Err(Error::invalid_data(format!(
                            "'{what}' names {}, which is not a file",
                            p.display()
                        ))
                        .at(place.clone())
                        .with_fix("fix the path (relative paths are read from the pairs file's folder)"));
                    }
                    Ok(Some(p))
                }
            }
        };
        let pred_path = file(Some(pred), "pred", true)?.expect("required");
        out.push(Pair {
            name: cell(name).map_or_else(|| record.get(pred).unwrap_or("").to_string(), str::to_string),
            truth: file(Some(truth), "truth", true)?.expect("required"),
            pred: pred_path,
            keypoints_pred: file(kp, "keypoints_pred", false)?,
            keypoints_truth: file(kt, "keypoints_truth", false)?,
        });
    }
    if out.is_empty() {
        return Err(Error::invalid_data("the pairs file lists no pairs").with_fix("add rows 'pred,truth'"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_resolve_and_bad_rows_say_where() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["a.ply", "b.obj", "k.csv"] {
            std::fs::write(dir.path().join(f), "").unwrap();
        }
        let p = parse_pairs(
            "name,pred,truth,keypoints_truth\nfirst, a.ply ,b.obj,k.csv\n,a.ply,b.obj,\n",
            dir.path(),
        )
        .unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].name.as_str(), p[0].pred.clone()), ("first", dir.path().join("a.ply")));
        assert_eq!(p[0].keypoints_truth, Some(dir.path().join("k.csv")));
        assert_eq!((p[1].name.as_str(), p[1].keypoints_truth.clone()), ("a.ply", None));
        for (bad, what, place) in [
            ("pred,truth\na.ply,missing.obj\n", "missing.obj", Some("line 2")),
            ("pred,truth\na.ply,b.obj\n,b.obj\n", "'pred' cell is empty", Some("line 3")),
            ("pred\na.ply\n", "'pred' and 'truth'", Some("line 1")),
            ("pred,truth,colour\na.ply,b.obj,red\n", "unknown column 'colour'", Some("line 1")),
            ("pred,truth\n", "no pairs", None),
            ("pred,truth\na.ply,b.obj,extra\n", "not CSV", Some("line 2")),
        ] {
            let e = parse_pairs(bad, dir.path()).unwrap_err();
            assert!(e.to_string().contains(what), "{bad:?}: {e}");
            assert_eq!(e.place(), place, "{bad:?}: {e}");
        }
    }
}
