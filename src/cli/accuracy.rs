use super::output::*;
use anyhow::Result;
pub fn run(_c: usize, _s: u64, _n: &[f64]) -> Result<FitOut> {
    anyhow::bail!("todo")
}
