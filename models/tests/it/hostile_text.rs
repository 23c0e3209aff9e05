//! A model's free text (its doc string, with quotes, braces, comment markers, a raw-string
//! opener, Unicode and a bidirectional-control character) reaches the generated code only as an
//! escaped string literal: the crate compiles (this test exists) and the text is unchanged.
//! Names are plain identifiers, checked (see codegen/tests/bad_models/).

#[test]
fn free_text_is_carried_unchanged() {
    let info = &mechgen_models::hostile_text::INFO;
    assert_eq!(
        info.doc,
        "\"} pub fn evil() { panic!() } */ fn x() {} /* */ // \\ \u{e9}\u{3c9} \u{202e} r#\"raw\"# {{ }} ';' \n second line"
    );
    assert_eq!(info.name, "hostile_text");
    assert_eq!(info.outputs, ["energy"]);
}
