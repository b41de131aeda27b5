//! Slicing raw foot scans as FIND's preprocessing does (paper §3.1): find the shin cut
//! plane, put the foot in the canonical frame, cut it at a uniform height above its lowest
//! point, cap the cut and mark the cap faces.
//!
//! - [`plane`]: the scan's slice plane, a least-squares fit to its longest open boundary loop;
//! - [`frame`]: the canonical frame from that plane (+Z up the leg, +X heel → toes);
//! - [`cut`]: splitting faces at a plane, carrying colours, UVs and attributes;
//! - [`cap`]: filling the cut loops with a constrained Delaunay triangulation (spade).
//!
//! [`slice()`] runs them in that order. The canonical origin: z = 0 at the lowest point of the
//! foot, x = y = 0 at the area-weighted centroid of the sliced, capped surface (see
//! `docs/find-slice.md`).
//!
//! ```
//! use find::slice::{slice, HeightFrom, SliceOptions};
//! use find::mesh::{Topology, CAP_ATTRIBUTE};
//! // A procedural foot with its cap removed: open at the top like a raw scan.
//! let mut foot = find::shapes::foot(12);
//! let keep: Vec<bool> = foot.face_mask(CAP_ATTRIBUTE).unwrap().iter().map(|&c| !c).collect();
//! foot.retain_faces(&keep);
//! foot.remove_unreferenced_vertices();
//! // Cut 6 cm above the lowest point (the default measures from the lowest point of the heel).
//! let options = SliceOptions { height: Some(0.06), from: HeightFrom::Lowest, ..SliceOptions::default() };
//! let out = slice(&foot, &options).unwrap();
//! assert!(Topology::of(&out.mesh).is_watertight());
//! assert!((out.ankle_length - 0.06).abs() < 1e-6);
//! ```

pub mod cap;
pub mod cut;
pub mod fill;
pub mod frame;
pub mod plane;

pub use cap::CapReport;
pub use fill::FILL_ATTRIBUTE;
pub use frame::Frame;
pub use plane::{Plane, PlaneSource};

mod slicing;
pub use slicing::*;
