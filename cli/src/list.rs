//! `mechgen list`: one line per compiled model.

use mechgen_runtime::CompiledModel;
use std::fmt::Write as _;

/// `mechgen list`: `name  nq=.. n=..  modes: A(rows) B(rows)  default A`, names aligned.
pub fn list(models: &[CompiledModel]) -> String {
    let width = models.iter().map(|m| m.info.name.len()).max().unwrap_or(0);
    let mut s = String::new();
    for m in models.iter().map(|m| m.info) {
        let modes = |implicit: bool| -> Vec<String> {
            m.modes
                .iter()
                .filter(|md| md.implicit == implicit)
                .map(|md| format!("{}({})", md.name, md.rows))
                .collect()
        };
        let default = m.modes.get(m.default_mode).map_or("?", |md| md.name);
        let after = modes(true);
        let after = if after.is_empty() {
            String::new()
        } else {
            format!("  after releases and closures: {}", after.join(" "))
        };
        let _ = writeln!(
            s,
            "{:<width$}  nq={} n={}  modes: {}  default {}{after}",
            m.name,
            m.coordinates.len(),
            m.velocities.len(),
            modes(false).join(" "),
            default
        );
    }
    s
}
