//! Everything that touches the disk: loading vehicles, tires and weights, writing
//! results atomically, and the Parquet store. The core modules never see a path.

mod atomic;
pub mod cache;
mod geojson_out;
mod inputs;
pub mod parquet;
pub mod records;
pub mod run;
pub mod spec;
pub mod stages;
mod venue;

pub use atomic::write_atomic;
pub use geojson_out::{radius_color, write_fit_geojson};
pub use inputs::{load_vehicle, load_weights, InputError};
pub use parquet::{
    read_weights_parquet, write_segments_parquet, write_surface_parquet, write_weights_parquet,
};
pub use venue::{
    add_venue, load_course, load_trace, read_venue, trace_format, venue_names, LoadedCourse,
    NewVenue, TraceOptions, VenueFile,
};
