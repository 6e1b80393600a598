//! Everything that touches the disk: loading vehicles, tires and weights, writing
//! results atomically, and the Parquet store. The core modules never see a path.

mod atomic;
mod inputs;
mod parquet;

pub use atomic::write_atomic;
pub use inputs::{load_vehicle, load_weights, InputError};
pub use parquet::{read_weights_parquet, write_surface_parquet};
