//! The static description `INFO: ModelInfo` of a generated model: names, dimensions and the
//! structure of its modes, reactions, contacts, events and invariants, for the runtime and for
//! tools.

use proc_macro2::TokenStream;
use quote::quote;

use super::literals::{idx, lit};
use crate::derive::ModeRows;
use crate::model::ModelDef;

/// `pub static INFO: ModelInfo = ...;`. Names and the model's description reach it only as
/// string literals.
pub(crate) fn model_info(model: &ModelDef, modes: &[ModeRows]) -> TokenStream {
    let name = &model.name;
    let doc = &model.doc;
    let coords = &model.coordinates;
    let vels = &model.velocities;
    let outputs: Vec<&String> = model.outputs.iter().map(|(n, _)| n).collect();
    let fixed = &model.fixed;
    let param_infos = model.params.iter().map(|(p, v)| {
        let v = lit(*v);
        quote!(ParamInfo { name: #p, default: #v })
    });
    let constraint_infos = constraint_infos(model);
    let mode_infos = mode_infos(model, modes);
    let reaction_infos = reaction_infos(model);
    let contact_infos = model.contacts.iter().map(|c| {
        let cname = &c.name;
        let cs = c.constraints.iter().map(|&x| idx(x));
        let has = c.gap.is_some();
        let e = lit(c.restitution);
        let closes = c.closes.iter().map(|&x| idx(x));
        let capture = match c.capture_velocity {
            Some(v) => {
                let v = lit(v);
                quote!(Some(#v))
            }
            None => quote!(None),
        };
        quote!(ContactInfo {
            name: #cname,
            constraints: &[#(#cs),*],
            has_gap: #has,
            restitution: #e,
            closes: &[#(#closes),*],
            capture_velocity: #capture,
        })
    });
    let event_infos = model.events.iter().map(|e| {
        let ename = &e.name;
        let stop = e.stop;
        quote!(EventInfo { name: #ename, stop: #stop })
    });
    let invariant_infos = model.invariants.iter().map(|i| {
        let iname = &i.name;
        let tolerance = lit(i.tolerance);
        let absolute = i.absolute;
        quote!(InvariantInfo { name: #iname, tolerance: #tolerance, absolute: #absolute })
    });
    let max_columns =
        idx(modes.iter().map(|m| m.h.first().map_or(0, |r| r.len())).max().unwrap_or(0));
    let mass_diagonal = model.mass_is_diagonal();
    let default_mode = idx(model.default_mode);
    let default_auto = model.default_auto;
    quote! {
        pub static INFO: ModelInfo = ModelInfo {
            name: #name,
            doc: #doc,
            coordinates: &[#(#coords),*],
            velocities: &[#(#vels),*],
            parameters: &[#(#param_infos),*],
            constraints: &[#(#constraint_infos),*],
            modes: &[#(#mode_infos),*],
            default_mode: #default_mode,
            default_mode_auto: #default_auto,
            outputs: &[#(#outputs),*],
            fixed_coordinates: &[#(#fixed),*],
            reactions: &[#(#reaction_infos),*],
            contacts: &[#(#contact_infos),*],
            events: &[#(#event_infos),*],
            invariants: &[#(#invariant_infos),*],
            max_reaction_columns: #max_columns,
            mass_diagonal: #mass_diagonal,
        };
    }
}

fn constraint_infos(model: &ModelDef) -> Vec<TokenStream> {
    model
        .constraints
        .iter()
        .map(|c| {
            let cname = &c.name;
            let kind = if c.position {
                quote!(ConstraintKind::Position)
            } else {
                quote!(ConstraintKind::Velocity)
            };
            let rows = idx(c.rows.len());
            quote!(ConstraintInfo { name: #cname, kind: #kind, rows: #rows })
        })
        .collect()
}

/// A mode's constraints and reactions come from the model; its row and column counts from the
/// derived rows.
fn mode_infos(model: &ModelDef, modes: &[ModeRows]) -> Vec<TokenStream> {
    model
        .modes
        .iter()
        .zip(modes)
        .map(|(m, r)| {
            let mname = &m.name;
            let cs = m.constraints.iter().map(|&c| idx(c));
            let rows = idx(r.b.len());
            let prows = idx(r.phi.len());
            let reactions = m.reactions.iter().map(|&x| idx(x));
            let columns = idx(r.h.first().map_or(0, |row| row.len()));
            let conditions = r.conditions.iter().map(|c| idx(c.0));
            let releases = m.releases.iter().map(|&(c, t)| {
                let (c, t) = (idx(c), idx(t));
                quote!((#c, #t))
            });
            let closures = m.closures.iter().map(|&(c, t)| {
                let (c, t) = (idx(c), idx(t));
                quote!((#c, #t))
            });
            let implicit = m.implicit;
            let kernel = r.kernel.is_some();
            let blocks = r.solved_blocks().iter().map(|b| {
                let (rows, cols) =
                    (b.rows.iter().map(|&i| idx(i)), b.columns.iter().map(|&j| idx(j)));
                let starts = b.row_starts.iter().map(|&s| idx(s));
                let row_cols = b.row_columns.iter().map(|&j| idx(j));
                let bandwidth = idx(b.bandwidth);
                quote!(::mechgen_runtime::RowBlock {
                    rows: &[#(#rows),*],
                    columns: &[#(#cols),*],
                    row_starts: &[#(#starts),*],
                    row_columns: &[#(#row_cols),*],
                    bandwidth: #bandwidth,
                })
            });
            quote!(ModeInfo {
                name: #mname,
                constraints: &[#(#cs),*],
                rows: #rows,
                position_rows: #prows,
                reactions: &[#(#reactions),*],
                reaction_columns: #columns,
                conditions: &[#(#conditions),*],
                releases: &[#(#releases),*],
                closures: &[#(#closures),*],
                implicit: #implicit,
                kernel: #kernel,
                blocks: &[#(#blocks),*],
            })
        })
        .collect()
}

fn reaction_infos(model: &ModelDef) -> Vec<TokenStream> {
    model
        .reactions
        .iter()
        .map(|r| {
            let rname = &r.name;
            let contact = idx(r.contact);
            let kind = if r.direction.is_some() { quote!(ReactionKind::Direction) } else { quote!(ReactionKind::Free) };
            let columns = idx(r.columns());
            let cs = r.constraints.iter().map(|&c| idx(c));
            let has = r.condition.is_some();
            quote!(ReactionInfo { name: #rname, contact: #contact, kind: #kind, columns: #columns, constraints: &[#(#cs),*], has_condition: #has })
        })
        .collect()
}
