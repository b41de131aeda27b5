//! Checkpoints (`MODEL/checkpoints/stage<S>-step<K>/`: weights, codes, registrations,
//! Adam's moments and position), restoring them, and writing the model folder.

use super::*;

fn checkpoint_name(p: Position) -> String {
    format!("stage{}-step{:07}", p.stage, p.step)
}

fn parse_checkpoint_name(name: &str) -> Option<Position> {
    let rest = name.strip_prefix("stage")?;
    let (s, k) = rest.split_once("-step")?;
    Some(Position { stage: s.parse().ok()?, step: k.parse().ok()? })
}

/// The checkpoints of a model folder, oldest first.
pub fn checkpoints(model_dir: &Path) -> Vec<(Position, PathBuf)> {
    let mut out: Vec<(Position, PathBuf)> = std::fs::read_dir(model_dir.join("checkpoints"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            parse_checkpoint_name(&name).map(|p| (p, e.path()))
        })
        .collect();
    out.sort();
    out
}

/// `state.json` of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    position: Position,
    adam_step: u64,
    adam_stage: u8,
    scans: Vec<String>,
    template_vertices: usize,
    registered: bool,
}

impl Trainer {
    /// Writes a checkpoint of the current state into `out/checkpoints/` (a temporary
    /// folder renamed into place) and keeps the two newest.
    pub fn checkpoint(&self, out: &Path, events: &mut dyn FnMut(Event)) -> Result<PathBuf> {
        let dir = out.join("checkpoints");
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(e).with_path(&dir))?;
        let name = checkpoint_name(self.position);
        let fin = dir.join(&name);
        let tmp = crate::io::atomic::temp_dir_for(&fin);
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(e).with_path(&tmp))?;
        let mut tensors: HashMap<String, Tensor> = HashMap::new();
        for (n, v) in self.varmap.data().lock().expect("the var map is not poisoned").iter() {
            tensors.insert(format!("net.{n}"), v.as_tensor().clone());
        }
        for (n, v) in self.code_vars() {
            tensors.insert(n, v.as_tensor().clone());
        }
        if let Some(r) = &self.registrations {
            let flat: Vec<f32> = r.iter().flat_map(|p| p.to_f32_array()).collect();
            tensors.insert("registration".into(), Tensor::from_vec(flat, (r.len(), 9), &self.device)?);
        }
        if let Some(a) = &self.adam {
            tensors.extend(a.state("adam."));
        }
        let state = State {
            position: self.position,
            adam_step: self.adam.as_ref().map_or(0, |a| a.step),
            adam_stage: self.position.stage,
            scans: self.data.index.scans.clone(),
            template_vertices: self.data.template.vertex_count(),
            registered: self.registrations.is_some(),
        };
        let write = || -> Result<()> {
            // Through the atomic write for its permissions: safetensors makes a 0600 file.
            crate::io::write_atomic(&tmp.join("state.safetensors"), |t| {
                candle_core::safetensors::save(&tensors, t).map_err(|e| Error::from(e).with_path(t))
            })?;
            std::fs::write(tmp.join("log.csv"), log_csv(&self.log))
                .map_err(|e| Error::io(e).with_path(&tmp))?;
            // state.json last: a checkpoint without it is incomplete.
            let json = serde_json::to_string_pretty(&state).expect("state serialises");
            std::fs::write(tmp.join("state.json"), json).map_err(|e| Error::io(e).with_path(&tmp))?;
            if fin.exists() {
                std::fs::remove_dir_all(&fin).map_err(|e| Error::io(e).with_path(&fin))?;
            }
            std::fs::rename(&tmp, &fin).map_err(|e| Error::io(e).with_path(&fin))
        };
        if let Err(e) = write() {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
        // Keep the two newest.
        let all = checkpoints(out);
        for (_, p) in all.iter().take(all.len().saturating_sub(2)) {
            let _ = std::fs::remove_dir_all(p);
        }
        crate::io::write_text(&out.join("log.csv"), &log_csv(&self.log))?;
        super::write_curves(out, &self.log)?;
        events(Event::Checkpoint(fin.clone()));
        Ok(fin)
    }

    /// Restores the state of checkpoint folder `dir`. Fails, naming the file, when it is
    /// incomplete or corrupt or was made for other scans or another template.
    pub fn restore(&mut self, dir: &Path) -> Result<()> {
        self.frozen.take();
        let corrupt = |m: String, p: &Path| {
            Error::invalid_data(format!("corrupt checkpoint: {m}")).with_path(p).with_fix(format!(
                "delete {} to resume from the checkpoint before it, or train afresh without --resume",
                dir.display()
            ))
        };
        let sp = dir.join("state.json");
        let text = std::fs::read_to_string(&sp)
            .map_err(|e| corrupt(format!("cannot read state.json ({e})"), &sp))?;
        let state: State =
            serde_json::from_str(&text).map_err(|e| corrupt(format!("state.json: {e}"), &sp))?;
        if state.scans != self.data.index.scans {
            return Err(Error::invalid_argument(format!(
                "the checkpoint was made for {} other scans ({}…), not the {} selected now",
                state.scans.len(),
                state.scans.first().cloned().unwrap_or_default(),
                self.data.index.scans.len()
            ))
            .with_path(dir)
            .with_fix("resume with the same --data and selection as the run that wrote it"));
        }
        if state.template_vertices != self.data.template.vertex_count() {
            return Err(Error::invalid_argument(format!(
                "the checkpoint was made with a template of {} vertices, this one has {}",
                state.template_vertices,
                self.data.template.vertex_count()
            ))
            .with_path(&self.config.template)
            .with_fix("resume with the template the run started with"));
        }
        let tp = dir.join("state.safetensors");
        let tensors = candle_core::safetensors::load(&tp, &self.device)
            .map_err(|e| corrupt(format!("state.safetensors does not load ({e})"), &tp))?;
        let get = |name: &str, want: &[usize]| -> Result<Tensor> {
            match tensors.get(name) {
                Some(t) if t.dims() == want && t.dtype() == DType::F32 => Ok(t.clone()),
                Some(t) => Err(corrupt(
                    format!("'{name}' is {:?} {:?}, expected {want:?} f32", t.dims(), t.dtype()),
                    &tp,
                )),
                None => Err(corrupt(format!("'{name}' is missing"), &tp)),
            }
        };
        let set = |v: &Var, t: &Tensor| v.set(t).map_err(Error::from);
        for (n, v) in self.varmap.data().lock().expect("the var map is not poisoned").iter() {
            set(v, &get(&format!("net.{n}"), v.dims())?)?;
        }
        for (n, v) in self.code_vars() {
            set(&v, &get(&n, v.dims())?)?;
        }
        self.registrations = if state.registered {
            let r = get("registration", &[self.data.scans.len(), 9])?;
            let rows = r.to_vec2::<f32>()?;
            Some(
                rows.iter()
                    .map(|r| Params::from_values(&r.iter().map(|&v| v as f64).collect::<Vec<_>>()))
                    .collect::<Result<_>>()
                    .map_err(|e| corrupt(e.to_string(), &tp))?,
            )
        } else {
            None
        };
        self.position = state.position;
        self.adam = None;
        if state.adam_step > 0 && (2..=3).contains(&state.position.stage) {
            let mut a = self.new_adam(state.position.stage)?;
            a.restore(&tensors, "adam.", state.adam_step).map_err(|e| corrupt(e.to_string(), &tp))?;
            self.adam = Some(a);
        }
        let lp = dir.join("log.csv");
        let log =
            std::fs::read_to_string(&lp).map_err(|e| corrupt(format!("cannot read log.csv ({e})"), &lp))?;
        self.log = log
            .lines()
            .skip(1)
            .filter(|l| !l.is_empty())
            .map(|l| LogRow::parse(l).ok_or_else(|| corrupt(format!("log.csv line '{l}'"), &lp)))
            .collect::<Result<_>>()?;
        Ok(())
    }

    /// Writes the model folder: config, weights, template frame, training config, code
    /// tables with their index and their distribution (`latents.json`), registrations, log.
    pub fn write_model(&self, out: &Path) -> Result<()> {
        std::fs::create_dir_all(out).map_err(|e| Error::io(e).with_path(out))?;
        crate::io::write_text(&out.join("config.json"), &(self.model.to_json() + "\n"))?;
        crate::io::write_text(&out.join("train.json"), &(self.config.to_json() + "\n"))?;
        crate::io::write_text(
            &out.join("template.json"),
            &(serde_json::to_string_pretty(&self.data.frame).expect("serialises") + "\n"),
        )?;
        let weights: HashMap<String, Tensor> = self
            .varmap
            .data()
            .lock()
            .expect("the var map is not poisoned")
            .iter()
            .map(|(n, v)| (n.clone(), v.as_tensor().clone()))
            .collect();
        let wp = out.join("weights.safetensors");
        crate::io::write_atomic(&wp, |tmp| {
            candle_core::safetensors::save(&weights, tmp).map_err(|e| Error::from(e).with_path(tmp))
        })?;
        let (shape, pose, texture) = self.codes()?;
        shape.write(&out.join("shape.npy"))?;
        match &pose {
            Some(p) => p.write(&out.join("pose.npy"))?,
            None => {
                let _ = std::fs::remove_file(out.join("pose.npy"));
            }
        }
        texture.write(&out.join("texture.npy"))?;
        let n = self.data.scans.len();
        let reg = match &self.registrations {
            Some(r) => r.iter().flat_map(|p| p.to_f32_array()).collect(),
            None => Params::IDENTITY.to_f32_array().repeat(n),
        };
        let registration = Table { width: 9, values: reg };
        registration.write(&out.join("registration.npy"))?;
        let ix = &self.data.index;
        let index = CodesFile {
            supervision: self.config.supervision,
            shape_rows: ix.shape_keys.clone(),
            texture_rows: ix.texture_keys.clone(),
            pose_rows: if pose.is_some() { ix.pose_keys.clone() } else { Vec::new() },
            scans: (0..n)
                .map(|i| {
                    let s = &self.data.scans[i];
                    ScanCodes {
                        name: ix.scans[i].clone(),
                        foot: ix.feet[i].clone(),
                        shape: ix.shape_of[i],
                        pose: pose.as_ref().map(|_| ix.pose_of[i]),
                        texture: ix.texture_of[i],
                        registration: i,
                        centre: s.centre.to_array(),
                        footedness: s.entry.footedness,
                        pose_labels: s.entry.pose.clone(),
                        pose_vector: s.entry.pose_vector,
                    }
                })
                .collect(),
            registration_convention: Convention::RowVector.name().into(),
        };
        crate::io::write_text(
            &out.join("codes.json"),
            &(serde_json::to_string_pretty(&index).expect("serialises") + "\n"),
        )?;
        let codes = Codes { index, shape, pose, texture, registration };
        crate::model::latents::Latents::from_codes(&codes).write(&out.join("latents.json"))?;
        crate::io::write_text(&out.join("log.csv"), &log_csv(&self.log))?;
        super::write_curves(out, &self.log)?;
        Ok(())
    }
}
