//! Integration tests: the library against independent implementations (numpy, trimesh,
//! pymeshlab in the test venv) and the binaries driven as a user would.

mod util;

// Mesh core on real and procedural meshes.
mod mesh_core;

// Registration of a template to scans (library and find-register).
mod register;

// find-measure against find-synth's ground truth, trimesh sections and files, bad input.
mod measure;

// The binaries: exit codes, pipes, errors, atomic outputs.
mod cli;

// Mesh and array I/O: round trips, numpy/trimesh/pymeshlab cross-checks, the FIND template.
mod io;

// Loop and midpoint subdivision against pymeshlab, and what they carry across.
mod subdivide;

// Point-to-surface and Hausdorff distances against pymeshlab.
mod distance;

// find-slice: cut, frame, cap against trimesh; frame recovery; bad input.
mod slice;

// Real-scan conventions (find::foot) end to end: every find-synth scanner kind through
// find-slice, find-measure and find-fit against the truth; the real retail scans.
mod scans;

// Quadric edge-collapse decimation against pymeshlab on procedural meshes and the FIND template.
mod decimate;

// find-render: outputs, camera files, the cap mask, bad input.
mod render;

// The FIND network (candle) against the official demo network run by onnxruntime.
mod model;

// find-train: dataset, stages, identity sharing, contrastive, resume, NaN stop, sampling, bad input.
mod train;
// The training losses: cot Laplacian vs numpy (PyTorch3D), chamfer vs scipy, texture sampling.
mod loss;
// find-synth: realism against the FIND template, plausibility, reproducibility, layout, bad input.
mod synth;
// find-fit: the official network fitted to feet it can represent, placed anywhere; bad input.
mod fit;

// find-eval: against scipy and trimesh, analytic answers, keypoint sources, pairs, bad input.
mod eval;

// find-parts: the parts pipeline on the official network, labels, find-fit --parts, bad input.
mod parts;

// The PCA baseline: find-train pca, sample, find-fit scan, against numpy and find-eval.
mod pca;

// A malformed-input corpus through every tool; mutation fuzzing of the parsers.
mod robustness;

// Names from files (annotations, mtllib, map_Kd) never reach outside their folders.
mod security;

// Inputs that are not what they claim: COLMAP names out of the masks' folder, a FIFO or
// device named as an MTL or texture, /dev/zero as a mesh, count flags past their bound.
mod inputs;

// Output targets: devices, FIFOs and links written into; --force only over a tool's own
// folder; no output over an input or another output; permissions.
mod targets;

// The scale-out recipe: the Slurm job-array script run without Slurm.
mod scale;

// The Python package findfoot against the tools, trimesh and pymeshlab; its errors.
mod package;

// The browser viewer (find-view, the page in web/) in headless Chromium against the CLI.
mod web;
