//! The network's architecture as a config, stored as JSON beside the weights.
//!
//! Two presets: [`ModelConfig::paper`] is the paper's text (γ with N = 10 linear
//! frequencies and the raw input, four trunk layers, tanh), and
//! [`ModelConfig::official`] is the official code and its demo network (Gaussian Fourier
//! features σ = 10 with 256 frequencies and the raw input, five ReLU trunk layers; see
//! `../shared/reference/find-code.md` §1). Both heads are, in either, `head_layers` hidden
//! layers of `width` and a linear layer to 3, then displacement = `displacement_scale`·tanh
//! (bounded to ±0.1 m) and colour = 0.5·(1 + tanh) (bounded to `[0, 1]`).
//!
//! ```json
//! {"encoding": {"kind": "gaussian_fourier", "features": 256, "sigma": 10.0, "include_input": true},
//!  "activation": "relu", "trunk_layers": 5, "width": 256, "head_layers": 3,
//!  "shape_code": 100, "pose_code": 100, "texture_code": 100, "displacement_scale": 0.1}
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How a point x ∈ ℝ³ is encoded before the trunk.
///
/// Both encodings are `[x (if include_input), sin(2π·xB), cos(2π·xB)]` for a 3×M
/// matrix B; they differ in B.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Encoding {
    /// The paper's γ_N(x) = {x, sin(2πx), cos(2πx), …, sin(2Nπx), cos(2Nπx)}, per
    /// coordinate: B has column 3(k−1)+j equal to k·e_j for k = 1…N, j = 0…2, so M = 3N
    /// and the sines are ordered frequency-major (sin 2πx₀, sin 2πx₁, sin 2πx₂, sin 4πx₀, …).
    Positional {
        /// N, the number of frequencies.
        frequencies: usize,
        /// Whether the raw x comes first.
        include_input: bool,
    },
    /// Gaussian Fourier features: B is a fixed 3×`features` matrix (drawn once from
    /// N(0, σ²)), stored with the weights as `encoding.b`.
    GaussianFourier {
        /// M, the number of columns of B.
        features: usize,
        /// The standard deviation B was drawn with (informative only: B is stored).
        sigma: f64,
        /// Whether the raw x comes first.
        include_input: bool,
    },
    /// No encoding: the trunk sees x itself.
    None,
}

impl Encoding {
    /// The encoded width: 3 (if the input is included) + 2M.
    pub fn output_dim(&self) -> usize {
        match *self {
            Encoding::Positional { frequencies, include_input } => {
                3 * include_input as usize + 6 * frequencies
            }
            Encoding::GaussianFourier { features, include_input, .. } => {
                3 * include_input as usize + 2 * features
            }
            Encoding::None => 3,
        }
    }
}

/// The activation of the trunk and of the heads' hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// max(0, x), as in the official code.
    Relu,
    /// tanh, as in the paper's text.
    Tanh,
}

/// The architecture of a FIND network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The point encoding.
    pub encoding: Encoding,
    /// The activation after every trunk layer and every hidden head layer.
    pub activation: Activation,
    /// Linear layers in the trunk, each followed by the activation; the last gives g.
    pub trunk_layers: usize,
    /// Width of every hidden layer (and of g).
    pub width: usize,
    /// Hidden layers in each head (each followed by the activation), before the final
    /// linear layer to 3.
    pub head_layers: usize,
    /// Length of the shape code (input to the displacement head).
    pub shape_code: usize,
    /// Length of the pose code (input to the displacement head); 0 for a T-pose-only model.
    pub pose_code: usize,
    /// Length of the texture code (input to the colour head).
    pub texture_code: usize,
    /// Displacement = this · tanh(raw), in metres.
    pub displacement_scale: f64,
}

/// What a training run changes in a preset ([`ModelConfig::with_changes`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ModelChanges {
    /// Every hidden layer's width.
    pub width: Option<usize>,
    /// The positional encoding's frequency count (the `paper` preset only).
    pub frequencies: Option<usize>,
    /// The length of all three codes.
    pub code_size: Option<usize>,
    /// No pose code (`--tpose-only`, `--no-pose-code`).
    pub no_pose: bool,
}

/// The most layers in the trunk or a head.
pub const MAX_LAYERS: usize = 64;
/// The widest layer, code or Fourier feature count.
pub const MAX_WIDTH: usize = 4096;
/// The most positional-encoding frequencies (2⁶⁴π overflows f32 long before).
pub const MAX_FREQUENCIES: usize = 64;
/// The largest displacement scale, metres: a displacement is a foot's deformation of its
/// template (the official model's is 0.1 m; `1e30` made a mesh 5e29 m across).
pub const MAX_DISPLACEMENT_SCALE: f64 = 1.0;

impl ModelConfig {
    /// The paper's architecture: γ with N = 10 frequencies and x, 4 trunk layers of 256,
    /// heads of 3 hidden layers, tanh, codes of 100.
    pub fn paper() -> Self {
        ModelConfig {
            encoding: Encoding::Positional { frequencies: 10, include_input: true },
            activation: Activation::Tanh,
            trunk_layers: 4,
            width: 256,
            head_layers: 3,
            shape_code: 100,
            pose_code: 100,
            texture_code: 100,
            displacement_scale: 0.1,
        }
    }

    /// The official code's variant (and the demo `model.onnx`): Gaussian Fourier features
    /// (256, σ = 10) with x, 5 ReLU trunk layers of 256, heads of 3 hidden layers, codes of 100.
    pub fn official() -> Self {
        ModelConfig {
            encoding: Encoding::GaussianFourier { features: 256, sigma: 10.0, include_input: true },
            activation: Activation::Relu,
            trunk_layers: 5,
            ..Self::paper()
        }
    }

    /// This architecture with a training run's changes (find-train's `--width`,
    /// `--frequencies`, `--code-size`, `--tpose-only` or `--no-pose-code`), checked: a change that does not fit the
    /// preset, or sizes that make no network, are usage errors naming the flag.
    pub fn with_changes(mut self, changes: &ModelChanges) -> Result<Self> {
        if let Some(w) = changes.width {
            self.width = w;
        }
        if let Some(n) = changes.frequencies {
            match &mut self.encoding {
                Encoding::Positional { frequencies, .. } => *frequencies = n,
                _ => return Err(Error::usage("--frequencies is for the paper preset's positional encoding")),
            }
        }
        if let Some(c) = changes.code_size {
            self.shape_code = c;
            self.pose_code = c;
            self.texture_code = c;
        }
        if changes.no_pose {
            self.pose_code = 0;
        }
        self.validate().map_err(Error::into_usage)?;
        Ok(self)
    }

    /// Checks that the sizes make a network.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::invalid_argument(format!("model config: {m}")));
        match self.encoding {
            Encoding::Positional { frequencies: 0, .. } => {
                return bad("the positional encoding needs at least 1 frequency")
            }
            Encoding::GaussianFourier { features: 0, .. } => {
                return bad("Gaussian Fourier features need at least 1 column")
            }
            _ => {}
        }
        match self.encoding {
            Encoding::Positional { frequencies, .. } if frequencies > MAX_FREQUENCIES => {
                return bad(&format!("the positional encoding takes at most {MAX_FREQUENCIES} frequencies"))
            }
            Encoding::GaussianFourier { features, .. } if features > MAX_WIDTH => {
                return bad(&format!("Gaussian Fourier features take at most {MAX_WIDTH} columns"))
            }
            Encoding::GaussianFourier { sigma, .. } if !(sigma.is_finite() && sigma > 0.0) => {
                return bad("the Gaussian Fourier features' sigma must be positive and finite")
            }
            _ => {}
        }
        if self.trunk_layers == 0 {
            return bad("trunk_layers must be at least 1");
        }
        if self.width == 0 {
            return bad("width must be at least 1");
        }
        // A tampered config must not make a network of terabytes: far past any FIND model.
        let sizes = [
            ("trunk_layers", self.trunk_layers, MAX_LAYERS),
            ("head_layers", self.head_layers, MAX_LAYERS),
            ("width", self.width, MAX_WIDTH),
            ("shape_code", self.shape_code, MAX_WIDTH),
            ("pose_code", self.pose_code, MAX_WIDTH),
            ("texture_code", self.texture_code, MAX_WIDTH),
        ];
        if let Some((name, v, most)) = sizes.into_iter().find(|&(_, v, most)| v > most) {
            return bad(&format!("{name} is {v}; at most {most}"));
        }
        if !(self.displacement_scale > 0.0 && self.displacement_scale <= MAX_DISPLACEMENT_SCALE) {
            return bad(&format!(
                "displacement_scale must be positive and at most {MAX_DISPLACEMENT_SCALE} m (a foot's \
                 deformation), not {}",
                self.displacement_scale
            ));
        }
        Ok(())
    }

    /// Input width of the displacement head: width + shape + pose.
    pub fn displacement_input(&self) -> usize {
        self.width + self.shape_code + self.pose_code
    }

    /// Input width of the colour head: width + texture.
    pub fn colour_input(&self) -> usize {
        self.width + self.texture_code
    }

    /// Parses and validates a JSON config.
    pub fn from_json(text: &str) -> Result<Self> {
        let c: ModelConfig = serde_json::from_str(text).map_err(|e| {
            Error::parse(format!("model config: {e}")).with_fix("see docs/find-model.md for the fields")
        })?;
        c.validate()?;
        Ok(c)
    }

    /// The config as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a config always serialises")
    }

    /// Reads a JSON config file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
        Self::from_json(&text).map_err(|e| e.with_path(path))
    }

    /// Writes the config as JSON.
    pub fn write(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_json() + "\n").map_err(|e| Error::io(e).with_path(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_and_have_the_right_widths() {
        for c in [ModelConfig::paper(), ModelConfig::official()] {
            assert_eq!(ModelConfig::from_json(&c.to_json()).unwrap(), c);
        }
        assert_eq!(ModelConfig::official().encoding.output_dim(), 515);
        assert_eq!(ModelConfig::paper().encoding.output_dim(), 63);
        assert_eq!(ModelConfig::official().displacement_input(), 456);
        assert_eq!(ModelConfig::official().colour_input(), 356);
    }

    #[test]
    fn bad_configs_are_refused() {
        let mut c = ModelConfig::paper();
        c.trunk_layers = 0;
        assert!(c.validate().is_err());
        assert!(ModelConfig::from_json("{\"width\": 3}").is_err());
        // Tampered sizes and scales (a folder's model.json is read on every load).
        let official = ModelConfig::official().to_json();
        for (from, to) in [
            ("\"displacement_scale\": 0.1", "\"displacement_scale\": 1e30"),
            ("\"displacement_scale\": 0.1", "\"displacement_scale\": -0.1"),
            ("\"width\": 256", "\"width\": 1000000000"),
            ("\"shape_code\": 100", "\"shape_code\": 100000"),
            ("\"trunk_layers\": 5", "\"trunk_layers\": 100000"),
            ("\"sigma\": 10.0", "\"sigma\": 0.0"),
        ] {
            assert!(official.contains(from), "{from} in {official}");
            let e = ModelConfig::from_json(&official.replace(from, to)).unwrap_err();
            let field = from.split('"').nth(1).unwrap();
            assert!(e.message().contains(field), "{to}: {}", e.message());
        }
        let mut c = ModelConfig::official();
        c.displacement_scale = MAX_DISPLACEMENT_SCALE;
        c.validate().unwrap();
    }

    #[test]
    fn a_run_changes_a_preset_or_says_which_flag_does_not_fit() {
        let changes =
            ModelChanges { width: Some(64), frequencies: Some(6), code_size: Some(8), no_pose: true };
        let c = ModelConfig::paper().with_changes(&changes).unwrap();
        assert_eq!((c.width, c.shape_code, c.pose_code, c.texture_code), (64, 8, 0, 8));
        assert_eq!(c.encoding, Encoding::Positional { frequencies: 6, include_input: true });
        assert_eq!(
            ModelConfig::official().with_changes(&ModelChanges::default()).unwrap(),
            ModelConfig::official()
        );
        let e = ModelConfig::official()
            .with_changes(&ModelChanges { frequencies: Some(6), ..ModelChanges::default() })
            .unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Usage);
        assert!(e.message().contains("--frequencies"), "{e}");
        let e =
            ModelConfig::paper().with_changes(&ModelChanges { width: Some(0), ..ModelChanges::default() });
        assert_eq!(e.unwrap_err().kind(), crate::ErrorKind::Usage);
    }
}
