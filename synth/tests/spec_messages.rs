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

#[test]
fn aero_resolves_per_rotor_with_the_rotor_tables_override() {
    let first = "position = [0.22627, 0.22627, -0.05]\n";
    assert!(COAX.contains(first));
    let text = COAX.replacen(first, &format!("{first}rotor_drag = 2.5e-4\n"), 1)
        + "\n[aero]\nrotor_drag = 1.0e-4\ninduced_inflow = 3e-4\nparasitic_drag = [0.01, 0.02, 0.03]\n";
    let (airframe, _) = synth::spec::parse(&text).expect("valid");
    assert_eq!(airframe.rotor_drag(0), 2.5e-4);
    for i in 1..airframe.rotor_count() {
        assert_eq!(airframe.rotor_drag(i), 1.0e-4, "rotor {}", i + 1);
    }
    assert_eq!(airframe.aero.induced_inflow, 3e-4);
    assert_eq!(airframe.aero.parasitic_drag.z, 0.03);
    // Without [aero] nothing changes.
    let (plain, _) = synth::spec::parse(COAX).expect("valid");
    assert!(plain.aero.is_none() && plain.rotor_drag(0) == 0.0);
}

#[test]
fn a_bad_rotor_drag_in_a_rotor_table_is_reported_at_that_table() {
    let first = "position = [0.22627, 0.22627, -0.05]\n";
    let text = COAX.replacen(first, &format!("{first}rotor_drag = -1\n"), 1);
    let e = errors(&text);
    assert_eq!(e.len(), 1, "{e:#?}");
    assert_eq!(e[0].field, "rotor[1].rotor_drag");
    assert!(e[0].message.contains("rotor drag"), "{}", e[0].message);
}
