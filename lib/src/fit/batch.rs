//! A folder of image targets fitted in one run (`find-fit images --targets DIR`): the
//! targets listed from the folder ([`list_targets`]), each fitted on one of a few threads
//! ([`run_in_order`]), the results reported in the targets' name order.
//!
//! ```text
//! DIR/NAME/cams.json     the cameras
//! DIR/NAME/masks/        one mask per camera
//! DIR/NAME/rgb/          the photos (optional)
//! OUT/NAME/              the fit's folder (crate::fit::folder)
//! ```

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use super::{ImageFitOptions, ImageTarget};
use crate::error::{Error, Result};
use crate::io::names::{self, Name};
use crate::parts::PartsModel;

/// One target of a folder: its cameras, masks, photos and the folder its fit goes to.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetFolder {
    /// The target's folder name (empty for a lone target given by its files).
    pub name: String,
    /// Its `cams.json`.
    pub cameras: PathBuf,
    /// Its `masks/`.
    pub masks: PathBuf,
    /// Its `rgb/`, when there is one.
    pub images: Option<PathBuf>,
    /// Where its fit is written (`OUT/NAME`).
    pub output: PathBuf,
}

impl TargetFolder {
    /// A lone target given by its files (no name), fitted into `output`.
    pub fn lone(cameras: PathBuf, masks: PathBuf, images: Option<PathBuf>, output: PathBuf) -> TargetFolder {
        TargetFolder { name: String::new(), cameras, masks, images, output }
    }

    /// Reads the target for a fit with `options`: its cameras and masks, its photos when
    /// it has them, and its part labels by `parts` (arg-max labels, or the probabilities
    /// with `soft`) when the part term is weighed. A target without photos is refused
    /// when `parts` is given for the part or the `perceptual` term, which read them.
    pub fn read(
        &self,
        parts: Option<&PartsModel>,
        options: &ImageFitOptions,
        perceptual: bool,
        soft: bool,
    ) -> Result<ImageTarget> {
        let mut target = ImageTarget::read(&self.cameras, &self.masks)?;
        if let Some(dir) = &self.images {
            target.read_images(dir)?;
        }
        let Some(parts) = parts.filter(|_| options.weight_parts > 0.0 || perceptual) else {
            return Ok(target);
        };
        if self.images.is_none() {
            return Err(Error::invalid_argument("the part loss needs RGB images and this target has none")
                .with_path(&self.masks)
                .with_fix("put the RGB images beside the masks (rgb/000.png, …) or fit without --parts"));
        }
        if options.weight_parts > 0.0 {
            target.label_parts(parts, soft)?;
        }
        Ok(target)
    }
}

/// The targets of a folder still to fit, in name order, and how many were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Listing {
    /// The targets to fit.
    pub targets: Vec<TargetFolder>,
    /// Targets whose output folder holds a fit already (refitted with `force`).
    pub skipped: usize,
}

/// Every sub-folder of `dir` as a target whose fit goes to `output/NAME`, in name order;
/// those fitted already (`output/NAME/fit.ply`) are skipped unless `force`. Fails on a
/// folder name that is not UTF-8 or not a plain name (through [`names::join`]), and when
/// `dir` holds no target at all.
pub fn list_targets(dir: &Path, output: &Path, force: bool) -> Result<Listing> {
    let listing = std::fs::read_dir(dir).map_err(|e| Error::io(e).with_path(dir))?;
    let (mut targets, mut skipped) = (Vec::new(), 0);
    for entry in listing {
        let entry = entry.map_err(|e| Error::io(e).with_path(dir))?;
        let t = entry.path();
        if !t.is_dir() {
            continue;
        }
        let Some(name) = entry.file_name().to_str().map(str::to_string) else {
            return Err(Error::invalid_data("a target folder's name is not UTF-8")
                .with_path(&t)
                .with_fix("rename it"));
        };
        let out = names::join(output, &name, Name::Plain, "target folder").map_err(|e| e.with_path(dir))?;
        if !force && out.join("fit.ply").exists() {
            skipped += 1;
            continue;
        }
        let images = t.join("rgb").is_dir().then(|| t.join("rgb"));
        targets.push(TargetFolder {
            name,
            cameras: t.join("cams.json"),
            masks: t.join("masks"),
            images,
            output: out,
        });
    }
    targets.sort_by(|x, y| x.name.cmp(&y.name));
    if targets.is_empty() && skipped == 0 {
        return Err(
            Error::invalid_argument("no target folders (each needs cams.json and masks/)").with_path(dir)
        );
    }
    Ok(Listing { targets, skipped })
}

/// `f` of every item on `threads` threads (at least one, at most one per item), each
/// thread taking the next item when it is free; `done` is called after each. The results
/// come back in the items' order.
pub fn run_in_order<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
    done: impl Fn() + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = f(item);
                done();
                results.lock().expect("not poisoned").push((k, r));
            });
        }
    });
    let mut results = results.into_inner().expect("not poisoned");
    results.sort_by_key(|r| r.0);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_order_whatever_the_threads() {
        let items: Vec<u64> = (0..40).collect();
        let count = AtomicUsize::new(0);
        for threads in [0, 1, 3, 100] {
            count.store(0, Ordering::Relaxed);
            let out = run_in_order(
                &items,
                threads,
                |&x| {
                    // Uneven work, so that the threads finish out of order.
                    std::thread::sleep(std::time::Duration::from_micros((x * 37) % 200));
                    x * x
                },
                || {
                    count.fetch_add(1, Ordering::Relaxed);
                },
            );
            assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>(), "{threads} threads");
            assert_eq!(count.load(Ordering::Relaxed), items.len());
        }
        assert!(run_in_order(&[] as &[u8], 4, |_| 0, || {}).is_empty());
    }

    #[test]
    fn targets_are_listed_in_name_order_and_fitted_ones_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let (data, out) = (dir.path().join("data"), dir.path().join("out"));
        for name in ["b", "a", "c"] {
            std::fs::create_dir_all(data.join(name)).unwrap();
        }
        std::fs::create_dir_all(data.join("a/rgb")).unwrap();
        std::fs::write(data.join("not-a-target.txt"), "x").unwrap();
        std::fs::create_dir_all(out.join("c")).unwrap();
        std::fs::write(out.join("c/fit.ply"), "x").unwrap();
        let l = list_targets(&data, &out, false).unwrap();
        let names: Vec<&str> = l.targets.iter().map(|t| t.name.as_str()).collect();
        assert_eq!((names, l.skipped), (vec!["a", "b"], 1));
        assert_eq!(l.targets[0].images, Some(data.join("a/rgb")));
        assert_eq!((l.targets[1].images.clone(), l.targets[1].output.clone()), (None, out.join("b")));
        assert_eq!(list_targets(&data, &out, true).unwrap().targets.len(), 3);
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        let e = list_targets(&empty, &out, false).unwrap_err().to_string();
        assert!(e.contains("no target folders") && e.contains("empty"), "{e}");
    }
}
