//! Property tests: no input makes the spec pipeline (parse, validate, analyse, design the
//! controller, render) panic.

use std::path::Path;

use proptest::prelude::*;

/// Runs everything `rotorgen check` runs on `text`, rendering whatever comes out.
fn pipeline(text: &str) {
    let path = Path::new("fuzz.toml");
    match synth::load_str_designed(path, text.to_string()) {
        Ok(spec) => {
            let _ = codegen::diagnostics::render(&spec.path, &spec.text, &spec.warnings);
            let control = &spec.design;
            if let Ok(analysis) = synth::analyse(&spec.airframe) {
                let _ = codegen::check_report::text(
                    &spec,
                    &analysis,
                    control,
                    spec.acceptance.as_ref(),
                );
                let json = codegen::check_report::json(
                    &spec,
                    &analysis,
                    control,
                    spec.acceptance.as_ref(),
                    &[],
                );
                assert!(
                    serde_json::from_str::<serde_json::Value>(&json).is_ok(),
                    "{json}"
                );
            }
        }
        Err(err) => {
            let rendered = codegen::diagnostics::render_spec_error(&err);
            assert!(rendered.contains("fuzz.toml"), "{rendered}");
        }
    }
}

fn examples() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut texts: Vec<(std::path::PathBuf, String)> = std::fs::read_dir(dir)
        .expect("specs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let t = std::fs::read_to_string(&p).expect("read");
            (p, t)
        })
        .collect();
    texts.sort();
    texts.into_iter().map(|(_, t)| t).collect()
}

fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|i| i.to_string()),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e308".to_string()),
        Just("1e-320".to_string()),
        Just("0x7fffffffffffffff".to_string()),
        Just("\"ccw\"".to_string()),
        Just("\"cw\"".to_string()),
        Just("\"alternating\"".to_string()),
        Just("true".to_string()),
        Just("1979-05-27T07:32:00Z".to_string()),
        "[a-z_ ]{0,12}".prop_map(|s| format!("{s:?}")),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(("[a-z_]{1,8}", inner), 0..4).prop_map(|kv| {
                let body: Vec<String> = kv.into_iter().map(|(k, v)| format!("{k} = {v}")).collect();
                format!("{{ {} }}", body.join(", "))
            }),
        ]
    })
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "name",
            "description",
            "mass",
            "inertia",
            "gravity",
            "drag",
            "ct",
            "cm",
            "omega_min",
            "omega_max",
            "time_constant",
            "count",
            "radius",
            "first_angle_deg",
            "spin",
            "z",
            "position",
            "axis",
        ])
        .prop_map(str::to_string),
        "[a-z_]{1,10}",
    ]
}

fn header() -> impl Strategy<Value = String> {
    prop::sample::select(vec![
        "[body]",
        "[rotor_defaults]",
        "[layout]",
        "[[rotor]]",
        "[[rotor]]",
        "[body.extra]",
        "[misc]",
        "[[body]]",
    ])
    .prop_map(str::to_string)
}

/// A TOML-shaped document: headers and `key = value` lines in random order.
fn document() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        3 => (key(), value()).prop_map(|(k, v)| format!("{k} = {v}")),
        1 => header(),
    ];
    (
        prop::option::of("[a-z][a-z0-9_]{0,8}"),
        prop::collection::vec(line, 0..30),
    )
        .prop_map(|(name, lines)| {
            let mut text = name
                .map(|n| format!("name = \"{n}\"\n"))
                .unwrap_or_default();
            text.push_str(&lines.join("\n"));
            text
        })
}

#[derive(Debug, Clone)]
enum Edit {
    Delete { at: usize, len: usize },
    Insert { at: usize, text: String },
    ReplaceNumber { nth: usize, with: String },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(at, len)| Edit::Delete { at, len }),
        (
            any::<usize>(),
            prop_oneof![
                value(),
                header(),
                "[\\x00-\\x7f]{1,6}",
                Just("\n".to_string())
            ]
        )
            .prop_map(|(at, text)| Edit::Insert { at, text }),
        (any::<usize>(), value()).prop_map(|(nth, with)| Edit::ReplaceNumber { nth, with }),
    ]
}

fn apply(text: &str, edit: &Edit) -> String {
    let boundary = |at: usize| {
        let mut at = at % (text.len() + 1);
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        at
    };
    match edit {
        Edit::Delete { at, len } => {
            let start = boundary(*at);
            let end = boundary((start + len).min(text.len()));
            format!("{}{}", &text[..start], &text[end.max(start)..])
        }
        Edit::Insert { at, text: ins } => {
            let at = boundary(*at);
            format!("{}{ins}{}", &text[..at], &text[at..])
        }
        Edit::ReplaceNumber { nth, with } => {
            // Numbers are the tokens after "= " that start with a digit or a sign.
            let spots: Vec<usize> = text
                .match_indices("= ")
                .map(|(i, _)| i + 2)
                .filter(|&i| text[i..].starts_with(|c: char| c.is_ascii_digit() || c == '-'))
                .collect();
            if spots.is_empty() {
                return text.to_string();
            }
            let start = spots[nth % spots.len()];
            let len = text[start..]
                .find(|c: char| c.is_whitespace() || c == ',' || c == ']')
                .unwrap_or(text.len() - start);
            format!("{}{with}{}", &text[..start], &text[start + len..])
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        pipeline(&text);
    }

    #[test]
    fn random_toml_documents_never_panic(text in document()) {
        pipeline(&text);
    }

    #[test]
    fn mutated_examples_never_panic(
        which in any::<prop::sample::Index>(),
        edits in prop::collection::vec(edit(), 1..5),
    ) {
        let examples = examples();
        let mut text = which.get(&examples).clone();
        for e in &edits {
            text = apply(&text, e);
        }
        pipeline(&text);
    }
}
