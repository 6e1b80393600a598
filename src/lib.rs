//! # ackertrack
//!
//! Course-weighted design of trapezoidal (Ackermann) steering linkages for
//! ultra-high-mileage vehicles, after "Optimization of Steering Geometry for
//! Ultra-High-Mileage Vehicles" (equation numbers in the docs refer to it).
//!
//! The core — [`course`], [`fit`], [`linkage`], [`tire`], [`mileage`], [`weights`],
//! [`vehicle`], [`design`] — is pure:
//! values in, values out. [`pipeline`] is the only module that touches the disk.
//!
//! ```
//! use ackertrack::linkage::{optimize, area_total, Chassis, Constraints, DesignSpace, Precision, Sweep};
//! let chassis = Chassis::new(0.6255, 1.6).unwrap();
//! let sweep = Sweep::default();
//! let area = |l: &ackertrack::linkage::Linkage| area_total(&chassis, l, &sweep);
//! let best = optimize(&chassis, DesignSpace::for_chassis(&chassis), Constraints::default(),
//!                     Precision::default(), &area).unwrap();
//! assert!(best.linkage.r3_m() < chassis.track_m());
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is used on purpose throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod course;
pub mod design;
pub mod fit;
pub mod linkage;
pub mod mileage;
pub mod pipeline;
pub mod report;
pub mod rng;
pub mod synthetic;
pub mod tire;
pub mod vehicle;
pub mod weights;
