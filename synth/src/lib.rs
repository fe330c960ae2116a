//! rotorgen's host-side synthesis: the airframe spec, its validation, and the maths built on it
//! (effectiveness matrix, analysis, and the clarabel reference solutions).
//!
//! Everything here runs on the development machine in f64. Nothing here is compiled for the vehicle.

pub mod allocation;
pub mod analysis;
pub mod control;
pub mod convex;
pub mod effectiveness;
pub mod linearize;
pub mod model;
pub mod numerics;
pub mod pipeline;
pub mod sim;
pub mod spec;
pub mod validate;
pub mod verify;

pub use analysis::{Analysis, analyse};
pub use effectiveness::effectiveness;
pub use pipeline::{DesignedSpec, design, load, load_designed, load_str, load_str_designed};
pub use spec::{Airframe, LoadedSpec, SpecError};
