//! `pgl-view`: the offline 3D viewer, beside the report at the end of the data flow (world →
//! env → … → evaluation → report / **view**). It turns a suite and trajectory files (from the
//! planners or a learner's greedy evaluation) into one self-contained HTML page: the maps'
//! obstacles as merged transparent faces, starts and targets, every UAV's route in its own
//! colour, raw and B-spline smoothed, the A* reference paths on request, the collisions the
//! validator finds, a time slider with play/pause, and switching between instances and files.
//!
//! Modules in data-flow order: [`mesh`] (obstacles → merged quads) and [`palette`] (UAV
//! colours) → [`scene`] (validated, smoothed, serialisable page data) → [`page`] (the HTML,
//! with three.js and the page's own assets embedded) → [`files`] (reading inputs, writing the
//! page). docs/VIEW.md describes the page and its data.

#![warn(missing_docs)]

pub mod error;
pub mod files;
pub mod mesh;
pub mod page;
pub mod palette;
pub mod scene;

pub use error::{Result, ViewError};
pub use files::{load_layer, page_from_files, write_page, ViewRequest};
pub use page::render;
pub use scene::{build_scene, Layer, Scene, SuiteInput, ViewOptions};
