//! The expansion of `model!`, on `proc_macro2` tokens, so that unit tests run it outside a
//! compiler: the generator's public API ([`mechgen_codegen::generate`]) on the file or text,
//! its module as tokens, or its diagnostics as `compile_error!`s.

use std::path::Path;

use mechgen_codegen::FileErrors;
use proc_macro2::{Span, TokenStream, TokenTree};
use quote::{quote, quote_spanned};

/// The name a model's text given inline has in its diagnostics (`<model! text>:3:9`).
pub(crate) const TEXT_NAME: &str = "<model! text>";

/// What to say when the first argument is not one string literal.
const USAGE: &str = "model! takes a string literal: the path of a model file relative to \
                     CARGO_MANIFEST_DIR, or a model's text (a literal of several lines); then, \
                     optionally, `module = name` and `piece_ops = N`";

/// The macro's arguments: the literal, then options as `key = value`, comma-separated.
struct Args {
    lit: syn::LitStr,
    /// The name of the module (default: the model's `[model] name`).
    module: Option<syn::Ident>,
    /// [`mechgen_codegen::Config::piece_ops`] (default: the build script's).
    piece_ops: Option<usize>,
}

impl syn::parse::Parse for Args {
    fn parse(input: syn::parse::ParseStream) -> syn::Result<Args> {
        let lit: syn::LitStr = input.parse().map_err(|e| syn::Error::new(e.span(), USAGE))?;
        let mut args = Args { lit, module: None, piece_ops: None };
        while !input.is_empty() {
            input.parse::<syn::Token![,]>()?;
            if input.is_empty() {
                break;
            }
            let key: syn::Ident = input.parse()?;
            input.parse::<syn::Token![=]>()?;
            let twice =
                || syn::Error::new(key.span(), format!("the option `{key}` is given twice"));
            match key.to_string().as_str() {
                "module" if args.module.is_some() => return Err(twice()),
                // An identifier, not a keyword (`syn::Ident` refuses those).
                "module" => args.module = Some(input.parse()?),
                "piece_ops" if args.piece_ops.is_some() => return Err(twice()),
                "piece_ops" => {
                    let n: syn::LitInt = input.parse()?;
                    match n.base10_parse::<usize>() {
                        Ok(ops) if ops > 0 => args.piece_ops = Some(ops),
                        _ => {
                            let message = "piece_ops is a whole number of operations, at least 1";
                            return Err(syn::Error::new(n.span(), message));
                        }
                    }
                }
                _ => {
                    return Err(syn::Error::new(
                        key.span(),
                        format!(
                            "model! has no option `{key}`; its options are `module = name` \
                                 and `piece_ops = N`"
                        ),
                    ))
                }
            }
        }
        Ok(args)
    }
}

/// The expansion of `model!(input)`, a path resolved against `manifest_dir`.
pub(crate) fn model(input: TokenStream, manifest_dir: Option<&Path>) -> TokenStream {
    let Args { lit, module: module_name, piece_ops } = match syn::parse2(input) {
        Ok(args) => args,
        Err(e) => return e.to_compile_error(),
    };
    let span = lit.span();
    let value = lit.value();
    // The model's text, its name in messages, and the file to track.
    let (source, name, tracked) = if value.contains('\n') {
        (value, TEXT_NAME.to_string(), None)
    } else {
        let Some(dir) = manifest_dir else {
            return compile_error(
                span,
                "model!: CARGO_MANIFEST_DIR is not set; the path is relative to it (build with cargo)",
            );
        };
        let path = dir.join(&value);
        let Some(absolute) = path.to_str().map(str::to_string) else {
            return compile_error(
                span,
                &format!("model!: the path {} is not UTF-8", path.display()),
            );
        };
        match mechgen_codegen::source_file::read(&path, &value) {
            // Named by its absolute path, as the build script names it: a scene file's model
            // file is found relative to it.
            Ok(source) => (source, absolute.clone(), Some(absolute)),
            Err(e) => {
                let hint = "the path is relative to the directory of the crate's Cargo.toml";
                return compile_error(span, &format!("{}\n  = hint: {hint}", e.message(&value)));
            }
        }
    };
    let piece_ops = piece_ops.unwrap_or(mechgen_codegen::PIECE_OPS);
    let generated = match generate(&name, &source, piece_ops) {
        Ok(g) => g,
        Err(errors) => return diagnostics(span, &errors, manifest_dir),
    };
    let module: TokenStream = match generated.source.parse() {
        Ok(module) => match &module_name {
            Some(ident) => renamed(module, ident),
            None => module,
        },
        Err(e) => {
            return compile_error(
                span,
                &format!("model!: the generated module does not parse ({e}); a bug of mechgen"),
            );
        }
    };
    // `rustc` rebuilds the using crate when a file it included changes: the stable way to
    // track a proc-macro's input. A scene file's model file is an input too.
    let scene_model = tracked.as_deref().and_then(|path| {
        let model = mechgen_codegen::scene_model_file(path, &source)?;
        model.to_str().map(str::to_string)
    });
    let track = tracked
        .iter()
        .chain(&scene_model)
        .map(|path| quote_spanned!(span=> const _: &[u8] = include_bytes!(#path);));
    quote!(#(#track)* #module)
}

/// [`mechgen_codegen::generate`], which runs on a thread of its own (for its stack) and builds
/// its tokens there with `proc_macro2`. The compiler's token API works only on the thread the
/// compiler called the macro on, so while the generator runs `proc_macro2` is told to use its
/// own implementation (`fallback::force`); what comes back is text. This thread is blocked
/// meanwhile, so nothing of the macro's own tokens is made in that mode.
fn generate(
    name: &str,
    source: &str,
    piece_ops: usize,
) -> Result<mechgen_codegen::Generated, FileErrors> {
    struct Unforce;
    impl Drop for Unforce {
        fn drop(&mut self) {
            proc_macro2::fallback::unforce();
        }
    }
    proc_macro2::fallback::force();
    let _unforce = Unforce;
    Ok(mechgen_codegen::load_verified(name, source)?.emit_with_pieces(piece_ops))
}

/// The generated `pub mod <model name> { ... }` as `pub mod <ident> { ... }`. The module's
/// items never name the module itself, so its name is the one token after `mod` at the top.
fn renamed(module: TokenStream, ident: &syn::Ident) -> TokenStream {
    let mut after_mod = false;
    module
        .into_iter()
        .map(|tree| {
            let tree = match tree {
                TokenTree::Ident(_) if after_mod => TokenTree::Ident(ident.clone()),
                other => other,
            };
            after_mod = matches!(&tree, TokenTree::Ident(i) if i == "mod");
            tree
        })
        .collect()
}

/// One `compile_error!` per diagnostic of `errors`, each the message `mechgen check` prints for
/// it (`file:line:col`, the line, a caret, the hint), all on the macro's literal. A file is
/// named relative to `manifest_dir`, as the macro's argument names it.
fn diagnostics(span: Span, errors: &FileErrors, manifest_dir: Option<&Path>) -> TokenStream {
    let path = Path::new(&errors.path);
    let path = manifest_dir.and_then(|dir| path.strip_prefix(dir).ok()).unwrap_or(path);
    let errors = FileErrors { path: path.display().to_string(), ..errors.clone() };
    errors.diagnostics.iter().map(|d| compile_error(span, errors.located(d).trim_end())).collect()
}

fn compile_error(span: Span, message: &str) -> TokenStream {
    quote_spanned!(span=> ::core::compile_error! { #message })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn workspace() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
    }

    fn lit(s: &str) -> TokenStream {
        let lit = syn::LitStr::new(s, Span::call_site());
        quote!(#lit)
    }

    /// The items of an expansion but its leading `include_bytes!` constants, and how many.
    fn without_tracking(tokens: TokenStream) -> (String, usize) {
        let file: syn::File = syn::parse2(tokens).expect("the expansion is items");
        let tracks = |item: &syn::Item| matches!(item, syn::Item::Const(c) if quote!(#c).to_string().contains("include_bytes"));
        let n = file.items.iter().take_while(|i| tracks(i)).count();
        let items = &file.items[n..];
        (quote!(#(#items)*).to_string(), n)
    }

    /// The items of a generated source, as [`without_tracking`] gives an expansion's: through
    /// `syn::File`, which keeps the tokens (not their spacing).
    fn items_of(source: &str) -> String {
        let items = syn::parse_file(source).expect("the generated source parses").items;
        quote!(#(#items)*).to_string()
    }

    /// Every model file of `models/` expands to the build script's module for it, token for
    /// token: `Config::compile` (what `models/build.rs` runs) writes the files into a scratch
    /// directory, and each is compared with the macro's expansion of the same path.
    #[test]
    fn every_model_expands_to_the_build_scripts_module() {
        let out = std::env::temp_dir().join(format!("mechgen-macros-{}", std::process::id()));
        let built =
            mechgen_codegen::Config::new().out_dir(&out).compile(workspace().join("models"));
        let built = built.expect("models/ compiles");
        assert!(built.len() >= 20, "{} models", built.len());
        // `compile` takes the folder's files sorted by name, as here.
        let mut files: Vec<PathBuf> = std::fs::read_dir(workspace().join("models"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .filter(|p| p.file_name().is_some_and(|n| n != "Cargo.toml"))
            .collect();
        files.sort();
        assert_eq!(files.len(), built.len());
        for (g, file) in built.iter().zip(&files) {
            let written = std::fs::read_to_string(out.join(format!("{}.rs", g.name))).unwrap();
            let relative = format!("models/{}", file.file_name().unwrap().to_str().unwrap());
            let expanded = model(lit(&relative), Some(&workspace()));
            let (items, tracked) = without_tracking(expanded);
            // The file, and a scene file's model file.
            let source = std::fs::read_to_string(file).unwrap();
            let scene = mechgen_codegen::scene_model_file(file.to_str().unwrap(), &source);
            assert_eq!(tracked, 1 + usize::from(scene.is_some()), "{}", g.name);
            assert_eq!(
                items,
                items_of(&written),
                "{}: the macro's module differs from the build script's",
                g.name
            );
        }
        std::fs::remove_dir_all(&out).unwrap();
    }

    /// A model text gives the module of the same text in a file, with nothing to track.
    #[test]
    fn a_model_text_expands_to_its_module() {
        let text = std::fs::read_to_string(workspace().join("models/pendulum.toml")).unwrap();
        let expanded = model(lit(&text), None).to_string();
        let generated: TokenStream =
            mechgen_codegen::generate(TEXT_NAME, &text).unwrap().source.parse().unwrap();
        assert_eq!(expanded, generated.to_string());
        assert!(!expanded.contains("include_bytes"));
    }

    /// `module = name` renames the module and nothing else; `piece_ops = N` emits what the
    /// build script's `Config::piece_ops(N)` emits.
    #[test]
    fn options_name_the_module_and_its_pieces() {
        let path = workspace().join("models/pendulum.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let input = |options: TokenStream| {
            let lit = lit("models/pendulum.toml");
            model(quote!(#lit, #options), Some(&workspace()))
        };
        let (plain, _) = without_tracking(input(quote!()));
        let (renamed, _) = without_tracking(input(quote!(module = renamed_module,)));
        assert!(plain.contains("pub mod pendulum {"), "{plain}");
        assert_eq!(renamed, plain.replacen("pub mod pendulum {", "pub mod renamed_module {", 1));
        assert_eq!(renamed.matches("renamed_module").count(), 1);
        let (pieces, _) = without_tracking(input(quote!(piece_ops = 3, module = renamed_module)));
        let verified = mechgen_codegen::load_verified(path.to_str().unwrap(), &text).unwrap();
        let expected = items_of(&verified.emit_with_pieces(3).source);
        assert_ne!(expected, plain, "piece_ops = 3 makes pieces of the pendulum");
        assert_eq!(pieces, expected.replacen("pub mod pendulum {", "pub mod renamed_module {", 1));
        // Wrong options, each located on what is wrong.
        for (options, message) in [
            (quote!(modul = x), "no option `modul`"),
            (quote!(module = x, module = y), "`module` is given twice"),
            (quote!(module = self), "expected identifier"),
            (quote!(piece_ops = 0), "at least 1"),
            (quote!(piece_ops = -1), "at least 1"),
            (quote!(piece_ops = 2.5), "expected integer literal"),
            (quote!(module x), "expected `=`"),
        ] {
            let out = input(options.clone()).to_string();
            assert!(out.contains("compile_error") && out.contains(message), "{options}: {out}");
            assert!(!out.contains("pub mod"), "{options}: {out}");
        }
    }

    /// Every diagnostic is a `compile_error!` of its own, located inside the text.
    #[test]
    fn diagnostics_become_located_compile_errors() {
        let text = "[model]\nname = \"bad\"\n[coordinates]\nx = \"v\"\n[velocities]\nu = [\"v\"]\n\
                    [dynamics]\nmass = \"diag(1)\"\nforce = [\"x ^ 2 + y\"]\n";
        let out = model(lit(text), None).to_string();
        assert!(out.contains("compile_error"), "{out}");
        assert!(out.contains("<model! text>:9:"), "{out}");
        assert!(out.contains('^'), "{out}");
        let count = out.matches("compile_error").count();
        assert!(count >= 1, "{out}");
        // A missing file names the path and how it is resolved.
        let out = model(lit("models/no_such_model.toml"), Some(&workspace())).to_string();
        assert!(out.contains("no_such_model.toml") && out.contains("Cargo.toml"), "{out}");
        // A model file's errors name it as the argument does, relative to the manifest.
        let dir = std::env::temp_dir().join(format!("mechgen-macros-bad-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("models")).unwrap();
        std::fs::write(dir.join("models/bad.toml"), text).unwrap();
        let out = model(lit("models/bad.toml"), Some(&dir)).to_string();
        assert!(out.contains("--> models/bad.toml:9:"), "{out}");
        assert!(!out.contains(dir.to_str().unwrap()), "{out}");
        std::fs::remove_dir_all(&dir).unwrap();
        // Not a string literal.
        let out = model(quote!(pendulum), Some(&workspace())).to_string();
        assert!(out.contains("a string literal"), "{out}");
    }
}
