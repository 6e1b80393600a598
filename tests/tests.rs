//! Integration tests: the real binary on real files, one test binary.

mod common;
mod course_cli;
mod model_cli;
mod pipeline_cli;
