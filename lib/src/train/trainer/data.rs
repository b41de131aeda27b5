//! A run's data ([`Data`]): the template in the training frame and the selected scans, read
//! in parallel, each scan's texture pool drawn as it is loaded.

use glam::Vec3;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rayon::prelude::*;

use super::{step_seed, DRAW_TEXTURE_POOL};
use crate::error::{Error, Result};
use crate::loss;
use crate::mesh::Mesh;
use crate::model::folder::{NetworkInput, TemplateFrame};
use crate::register;
use crate::train::config::TrainConfig;
use crate::train::dataset::{Annotations, CodeIndex, Scan};

/// The template and scans in the training frame, and the code index.
pub struct Data {
    /// The template, centred on its vertex mean.
    pub template: Mesh,
    /// Its frame.
    pub frame: TemplateFrame,
    /// The scans, mirrored to left feet and centred.
    pub scans: Vec<Scan>,
    /// Each scan's texture pool ([`TrainConfig::texture_pool`]), or `None` to sample its
    /// mesh's texture afresh every step (the mesh then keeps its texture).
    pub texture_pools: Vec<Option<loss::TextureSamples>>,
    /// Which code row every scan uses.
    pub index: CodeIndex,
}

impl Data {
    /// Reads the template and the selected scans of `config.data`. A scan that cannot be
    /// read stops it, naming the scan, before any training work.
    pub fn load(config: &TrainConfig) -> Result<Data> {
        Ok(Self::load_with(config, false)?.0)
    }

    /// [`Data::load`]; with `skip_bad`, the scans that cannot be read are left out and
    /// returned as their errors instead (they fail only when none is left).
    pub fn load_with(config: &TrainConfig, skip_bad: bool) -> Result<(Data, Vec<Error>)> {
        let mut template = crate::io::read_mesh(&config.template).map_err(|e| e.at("template"))?;
        register::check_mesh(&template).map_err(|e| e.at("template").with_path(&config.template))?;
        let frame = TemplateFrame::of(&template, &config.template, NetworkInput::Centred);
        let off = Vec3::from_array(frame.offset);
        for p in &mut template.positions {
            *p -= off;
        }
        let annotations = Annotations::read(&config.data)?;
        let entries = config.selection.apply(&annotations)?;
        // Each scan's texture pool is drawn as it is loaded and its texture dropped at once,
        // so at most one texture per thread is ever held.
        let pool = config.texture_pool;
        let results: Vec<Result<(Scan, Option<loss::TextureSamples>)>> = entries
            .par_iter()
            .enumerate()
            .map(|(i, e)| {
                let mut scan = crate::train::dataset::load_scan(e)?;
                if pool == 0 {
                    return Ok((scan, None));
                }
                let mut rng = StdRng::seed_from_u64(step_seed(config.seed, 0, 0, DRAW_TEXTURE_POOL, i));
                let samples = loss::sample_texture(&scan.mesh, pool, &mut rng)
                    .map_err(|err| err.at(format!("scan {}", e.name())).with_path(&e.obj))?;
                scan.mesh.texture = None;
                scan.mesh.uvs = None;
                scan.mesh.colors = None;
                scan.mesh.normals = None;
                Ok((scan, Some(samples)))
            })
            .collect();
        let (mut kept, mut entries_kept, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
        for (r, e) in results.into_iter().zip(entries) {
            match r {
                Ok(x) => {
                    kept.push(x);
                    entries_kept.push(e);
                }
                Err(err) if skip_bad => skipped.push(err),
                Err(err) => return Err(err),
            }
        }
        if kept.is_empty() {
            return Err(skipped.into_iter().next().unwrap_or_else(|| {
                Error::invalid_data("the selection holds no scans").with_path(&config.data)
            }));
        }
        let (scans, texture_pools) = kept.into_iter().unzip();
        let index = CodeIndex::new(&entries_kept, config.supervision);
        Ok((Data { template, frame, scans, texture_pools, index }, skipped))
    }
}
