//! `[scene]`: what a scene needs — its modes, its outputs, its invariants, whether reactions are
//! decomposed — so that the generated code contains only that. Applied before the modes are closed under
//! releases, so that only the modes a scene can reach are generated. The coordinates that nothing
//! left depends on are then removed too (`prune`).

use std::ops::Range;

use toml::Spanned;

use super::ir::{ContactDef, InvariantDef, ModeDef, Pruned, ReactionDef};
use super::lowerer::Lowerer;
use super::raw::RawScene;
use crate::expr::NodeId;

/// The parts of a model whose modes a scene selects.
pub(crate) struct SceneModes<'a> {
    pub modes: &'a mut Vec<ModeDef>,
    pub mode_spans: &'a mut Vec<Range<usize>>,
    pub default_mode: &'a mut usize,
    pub contacts: &'a mut Vec<ContactDef>,
    pub reactions: &'a mut Vec<ReactionDef>,
}

impl Lowerer<'_> {
    /// Keeps the scene's modes (and drops reactions and contacts if it does not want them).
    pub(crate) fn scene_modes(&mut self, scene: Option<&RawScene>, s: SceneModes) -> Pruned {
        let mut pruned = Pruned::default();
        let Some(scene) = scene else { return pruned };
        if scene.reactions == Some(false) {
            pruned.reactions = !s.reactions.is_empty() || !s.contacts.is_empty();
            s.contacts.clear();
            s.reactions.clear();
        }
        if let Some(wanted) = &scene.modes {
            for w in wanted {
                if !s.modes.iter().any(|m| &m.name == w.get_ref()) {
                    let names: Vec<String> = s.modes.iter().map(|m| m.name.clone()).collect();
                    self.error(
                        format!("the scene names an unknown mode `{}`", w.get_ref()),
                        w.span(),
                        Some(&format!("the modes are: {}", names.join(", "))),
                    );
                }
            }
            let default_name = s.modes.get(*s.default_mode).map(|m| m.name.clone());
            let keep: Vec<bool> =
                s.modes.iter().map(|m| wanted.iter().any(|w| w.get_ref() == &m.name)).collect();
            pruned.modes = s
                .modes
                .iter()
                .zip(&keep)
                .filter(|(_, k)| !**k)
                .map(|(m, _)| m.name.clone())
                .collect();
            let mut k = keep.iter();
            s.modes.retain(|_| *k.next().expect("one flag per mode"));
            let mut k = keep.iter();
            s.mode_spans.retain(|_| *k.next().expect("one flag per mode"));
            // The model's default mode if the scene has it, else the scene's first.
            *s.default_mode =
                default_name.and_then(|d| s.modes.iter().position(|m| m.name == d)).unwrap_or(0);
            if s.modes.is_empty() {
                self.error(
                    "the scene keeps no mode",
                    scene_span(wanted),
                    Some("list at least one mode of [modes]"),
                );
            }
        }
        pruned
    }

    /// Keeps the scene's outputs; returns the names of those left out.
    pub(crate) fn scene_outputs(
        &mut self,
        scene: Option<&RawScene>,
        outputs: &mut Vec<(String, NodeId)>,
    ) -> Vec<String> {
        let Some(wanted) = scene.and_then(|s| s.outputs.as_ref()) else { return Vec::new() };
        // A vector output `v` is written as `v[0]`, `v[1]`, …: the scene names `v`.
        let base = |n: &str| n.split('[').next().unwrap_or(n).to_string();
        for w in wanted {
            if !outputs.iter().any(|(n, _)| base(n) == *w.get_ref()) {
                let names: Vec<String> = outputs.iter().map(|(n, _)| base(n)).collect();
                self.error(
                    format!("the scene names an unknown output `{}`", w.get_ref()),
                    w.span(),
                    Some(&format!("the outputs are: {}", names.join(", "))),
                );
            }
        }
        let wanted_here = |n: &str| wanted.iter().any(|w| *w.get_ref() == base(n));
        let left_out =
            outputs.iter().filter(|(n, _)| !wanted_here(n)).map(|(n, _)| n.clone()).collect();
        outputs.retain(|(n, _)| wanted_here(n));
        left_out
    }
}

impl Lowerer<'_> {
    /// Keeps the scene's invariants (default: all, like outputs); returns the names of those left
    /// out. An invariant is a root of coordinate pruning like an output, so a scene that wants
    /// fewer coordinates leaves out the invariants that read the others (`invariants = []`).
    pub(crate) fn scene_invariants(
        &mut self,
        scene: Option<&RawScene>,
        invariants: &mut Vec<InvariantDef>,
    ) -> Vec<String> {
        let Some(wanted) = scene.and_then(|s| s.invariants.as_ref()) else { return Vec::new() };
        for w in wanted {
            if !invariants.iter().any(|i| i.name == *w.get_ref()) {
                let names: Vec<&str> = invariants.iter().map(|i| i.name.as_str()).collect();
                self.error(
                    format!("the scene names an unknown invariant `{}`", w.get_ref()),
                    w.span(),
                    Some(&format!("the invariants are: {}", names.join(", "))),
                );
            }
        }
        let wanted_here = |i: &InvariantDef| wanted.iter().any(|w| *w.get_ref() == i.name);
        let left_out =
            invariants.iter().filter(|i| !wanted_here(i)).map(|i| i.name.clone()).collect();
        invariants.retain(wanted_here);
        left_out
    }
}

fn scene_span(list: &[Spanned<String>]) -> Range<usize> {
    list.first().map_or(0..0, |w| w.span())
}
