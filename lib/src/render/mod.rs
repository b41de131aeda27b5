//! Rendering: perspective cameras and view sets, a hard z-buffer rasterizer (silhouette,
//! depth, normals, face ids, RGB, per-vertex attribute maps) and the differentiable soft
//! silhouette of SoftRas / PyTorch3D with analytic gradients, as FIND fits and evaluates with.
//!
//! Conventions are PyTorch3D's (FIND inherits them): see [`camera`]. Faces of a mask (the
//! `cap` on the slice plane) can be left out: they are not drawn and do not occlude.
//!
//! ```
//! use find::render::{camera::{arc_views, FIND_DISTANCE}, raster::rasterize_mesh};
//! use glam::DVec3;
//! let foot = find::shapes::foot(8);
//! let cams = arc_views(3, 64, FIND_DISTANCE, DVec3::new(0.0, 0.0, 0.05));
//! let frags = rasterize_mesh(&foot, &cams[1], Some("cap")).unwrap();
//! assert!(frags.covered() > 300);
//! ```

pub mod camera;
pub mod chart;
pub mod colmap;
pub mod png;
pub mod preview;
pub mod raster;
pub mod soft;
pub mod text;
pub mod view;

pub use camera::{Camera, View};
pub use preview::{preview, preview_sheet};
pub use raster::{rasterize, rasterize_mesh, Fragments, Light};
pub use soft::{soft_silhouette, AttributeGrads, BlendOptions, SoftOptions, SoftRasterizer, SoftSilhouette};
pub use view::{drawn_points, render_view, Encoded, Image, MaskMode, Mode, ViewOptions};
