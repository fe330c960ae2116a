//! How spec problems are told: one typo is one error (its echoes counted, not listed), and an
//! array left open is pointed at where it opens, not only where the parser noticed.

const BASE: &str = include_str!("../../specs/hexa_x.toml");
const COAX: &str = include_str!("../../specs/coax_x8.toml");

fn errors(text: &str) -> Vec<synth::spec::Diagnostic> {
    match synth::spec::parse(text) {
        Ok(_) => Vec::new(),
        Err(d) => d.into_iter().filter(|d| d.is_error()).collect(),
    }
}

#[test]
fn a_misspelt_field_is_one_error_that_counts_what_it_caused() {
    let e = errors(&BASE.replace("omega_max = 1000.0", "omega_mx = 1000.0"));
    assert_eq!(e.len(), 1, "{e:#?}");
    assert_eq!(e[0].field, "rotor_defaults.omega_mx");
    assert!(
        e[0].message.contains("did you mean `omega_max`"),
        "{}",
        e[0].message
    );
    assert!(
        e[0].message.contains("1 error that follows from it"),
        "{}",
        e[0].message
    );
}

#[test]
fn a_misspelt_section_is_one_error_too() {
    for (from, to, field) in [
        ("[rotor_defaults]", "[rotor_default]", "rotor_default"),
        ("[layout]", "[layuot]", "layuot"),
        ("[body]", "[bdy]", "bdy"),
    ] {
        let e = errors(&BASE.replace(from, to));
        assert_eq!(e.len(), 1, "{to}: {e:#?}");
        assert_eq!(e[0].field, field);
        assert!(
            e[0].message.contains("that follow"),
            "{to}: {}",
            e[0].message
        );
    }
}

#[test]
fn a_misspelt_defaults_section_hides_the_echoes_of_every_rotor_table() {
    // coax_x8 declares its rotors as [[rotor]] tables that take their parameters from
    // [rotor_defaults]: misspelt, each table would report five missing parameters.
    assert!(COAX.contains("[rotor_defaults]"));
    let e = errors(&COAX.replace("[rotor_defaults]", "[rotor_defualts]"));
    assert_eq!(e.len(), 1, "{e:#?}");
}

#[test]
fn an_unrelated_missing_field_is_still_reported() {
    // A typo elsewhere must not hide a real omission.
    let text = BASE
        .replace("omega_max = 1000.0", "omega_mx = 1000.0")
        .replace("time_constant = 0.03\n", "");
    let e = errors(&text);
    assert!(
        e.iter().any(|d| d.field == "rotor_defaults.time_constant"),
        "{e:#?}"
    );
}

#[test]
fn an_array_left_open_is_pointed_at_where_it_opens() {
    let text = BASE.replace(
        "inertia = [0.03, 0.03, 0.05]",
        "inertia = [0.03, 0.03, 0.05",
    );
    let e = errors(&text);
    let opened = BASE.find("inertia = [0.03").expect("inertia") + "inertia = ".len();
    assert!(
        e.iter()
            .any(|d| d.span.start == opened && d.message.contains("never closed")),
        "{e:#?}"
    );
}
